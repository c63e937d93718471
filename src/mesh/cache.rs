//! The mesh's slots for what the layers above it cache per shape (the operators, the
//! spectrum, the geodesic products), keyed by type, so that `mesh/` knows none of them:
//! each layer defines its cache type (`Default + Send + Sync`) and reaches it with
//! [`Mesh::cache`](super::Mesh::cache) from an `impl Mesh` block of its own module.
//!
//! A slot is created once, empty (`T::default()`), and never replaced; what a layer
//! keeps in it (a `OnceLock`, a `Mutex<Option<..>>`) decides how its contents are
//! computed and shared. Creating a slot holds no lock a caller could wait on for long:
//! only `T::default()` runs inside it, never the computation of what the slot caches.

use std::any::{Any, TypeId};
use std::sync::OnceLock;

/// At most this many cache types per mesh (three are used: operators, spectrum,
/// geodesics).
const SLOTS: usize = 8;

type Slot = OnceLock<(TypeId, Box<dyn Any + Send + Sync>)>;

/// Type-keyed, append-only cache slots.
#[derive(Default)]
pub(crate) struct Caches {
    slots: [Slot; SLOTS],
}

impl Caches {
    /// The slot of type `T`, created empty on first use; thread-safe, and the same slot
    /// for every caller: slots fill in order and a caller takes the first that holds a
    /// `T` or, reaching an empty one first, fills it (with a `T` or, losing the race to
    /// another caller, with that caller's type, and looks on).
    pub(crate) fn get<T: Default + Send + Sync + 'static>(&self) -> &T {
        let id = TypeId::of::<T>();
        for slot in &self.slots {
            let (tid, value) = slot.get_or_init(|| (id, Box::new(T::default())));
            if *tid == id {
                return value
                    .downcast_ref::<T>()
                    .expect("a cache slot holds the type it is keyed by");
            }
        }
        panic!("more than {SLOTS} cache types on a mesh");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    #[derive(Default)]
    struct A(Mutex<u32>);
    #[derive(Default)]
    struct B(OnceLock<String>);

    #[test]
    fn each_type_has_one_slot_shared_by_every_caller_and_thread() {
        let c = Caches::default();
        *c.get::<A>().0.lock().unwrap() = 7;
        c.get::<B>().0.set("b".into()).unwrap();
        assert_eq!(*c.get::<A>().0.lock().unwrap(), 7);
        assert_eq!(c.get::<B>().0.get().unwrap(), "b");
        let c = Caches::default();
        let seen: Vec<usize> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..8)
                .map(|i| {
                    let c = &c;
                    s.spawn(move || {
                        if i % 2 == 0 {
                            c.get::<A>() as *const A as usize
                        } else {
                            c.get::<B>() as *const B as usize
                        }
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        assert!(seen.iter().step_by(2).all(|&p| p == seen[0]));
        assert!(seen.iter().skip(1).step_by(2).all(|&p| p == seen[1]));
        assert_eq!(c.slots.iter().filter(|s| s.get().is_some()).count(), 2);
    }
}
