//! The geodesic products of a mesh, computed once and cached on it (thread safe): the
//! prefactored heat solver, the fast-marching structure, and the farthest point
//! sampling with its distance fields, from which the diameter and the AGD come.
//!
//! # Which distance where
//!
//! - [`Mesh::geodesic_distance`] and the sampling's fields: the heat method
//!   ([`super::heat`]), blocked over many sources (6x faster than potpourri3d at 400
//!   sources on SCAPE, mean error about 1.3% against exact polyhedral geodesics).
//! - The farthest point *selection*, geodesic balls and in-ball distances: fast marching
//!   ([`super::local`]), which is exact along edges, cheap when truncated, and never
//!   needs a factorization.
//!
//! The mesh keeps one connected component (its cleaning policy), so every distance is
//! finite on it; vertices of dropped components have no distance (NaN at the C
//! boundary).

use std::sync::{Arc, Mutex, OnceLock};

use super::agd::{modified_agd, Agd};
use super::anchors::AnchorMarches;
use super::heat::{HeatParams, HeatSolver};
use super::local::LocalGeodesics;
use super::sampling::{farthest_point_sampling, Fps, FpsOptions};
use crate::error::{try_zeroed, Error, Result};
use crate::mesh::Mesh;
use crate::progress::{Progress, Tracker};

/// Samples per progress report and cancellation check while the fields are solved
/// (four blocks of [`super::heat::LANES`]).
const FIELD_CHUNK: usize = 4 * super::heat::LANES;

/// The default number of samples: the paper's 400, or every vertex of a smaller mesh.
pub const DEFAULT_SAMPLES: usize = 400;

/// A cached product with the `(samples, seed)` it was made for.
type Keyed<T> = Option<((usize, u64), Arc<T>)>;

/// A mesh's geodesic products (its slot of [`Mesh::cache`]).
#[derive(Default)]
struct GeodesicCache {
    heat: Mutex<Option<Arc<HeatSolver>>>,
    local: OnceLock<LocalGeodesics>,
    /// The most recent sampling, keyed by `(samples, seed)`.
    sampling: Mutex<Keyed<Fps>>,
    agd: Mutex<Keyed<Agd>>,
    /// The latest anchor marches, keyed by `(anchors, radius bits)`.
    anchors: Mutex<Keyed<AnchorMarches>>,
}

impl Mesh {
    /// This mesh's [`GeodesicCache`] (a slot of [`Mesh::cache`]).
    fn geodesic_cache(&self) -> &GeodesicCache {
        self.cache()
    }

    /// The heat-method solver with the default time step, factored on first use.
    pub fn heat_solver(&self) -> Result<Arc<HeatSolver>> {
        // No cache lock is held while computing (here and below): the computation runs
        // on the rayon pool, whose worker may meanwhile steal another call's job that
        // asks this cache, and a lock held further down its own stack would deadlock
        // it. Two threads that miss at once both compute (the same bits); the first
        // stored is kept.
        if let Some(s) = lock(&self.geodesic_cache().heat).as_ref() {
            return Ok(s.clone());
        }
        let solver = Arc::new(HeatSolver::new(self, &HeatParams::default())?);
        let mut slot = lock(&self.geodesic_cache().heat);
        Ok(slot.get_or_insert(solver).clone())
    }

    /// The fast-marching structure (stencils, unfolded obtuse corners), built on first use.
    pub fn local_geodesics(&self) -> &LocalGeodesics {
        self.geodesic_cache()
            .local
            .get_or_init(|| LocalGeodesics::new(self))
    }

    /// Heat-method distance from every working vertex to the nearest of `sources`
    /// (working indices).
    pub fn geodesic_distance(&self, sources: &[u32]) -> Result<Vec<f64>> {
        self.heat_solver()?.distance(sources)
    }

    /// `min(400, vertex count)`: the sample count the diameter and the AGD use.
    pub fn default_sample_count(&self) -> usize {
        DEFAULT_SAMPLES.min(self.vertex_count())
    }

    /// The farthest point samples alone (working ids): those of the cached sampling when
    /// it is the one asked for, else fast marching only, with no fields and nothing
    /// cached.
    pub fn farthest_points(&self, samples: usize, seed: u64) -> Result<Vec<u32>> {
        if let Some((k, fps)) = lock(&self.geodesic_cache().sampling).as_ref() {
            if *k == (samples, seed) {
                return Ok(fps.samples.clone());
            }
        }
        let opts = FpsOptions {
            samples,
            seed,
            fields: false,
        };
        Ok(farthest_point_sampling(self, self.local_geodesics(), &opts)?.samples)
    }

    /// Farthest point sampling of `samples` points from `seed`, with every sample's
    /// heat-method distance field (`samples x n`, `f32`) and Voronoi cell areas; the
    /// latest `(samples, seed)` is cached. The diameter estimate in it is the largest
    /// distance in any field (a lower bound up to the heat method's error).
    pub fn sampling(&self, samples: usize, seed: u64, progress: &dyn Progress) -> Result<Arc<Fps>> {
        let key = (samples, seed);
        if let Some(hit) = cached(&self.geodesic_cache().sampling, key) {
            return Ok(hit);
        }
        let tracker = Tracker::new(progress);
        let fps = Arc::new(self.sample_with_fields(samples, seed, &tracker)?);
        tracker.finish("the farthest point sampling")?;
        Ok(store(&self.geodesic_cache().sampling, key, fps))
    }

    fn sample_with_fields(&self, samples: usize, seed: u64, tracker: &Tracker) -> Result<Fps> {
        let cancelled = || Error::Cancelled("the farthest point sampling was cancelled".into());
        if !tracker.report(0.0) {
            return Err(cancelled());
        }
        let opts = FpsOptions {
            samples,
            seed,
            fields: false,
        };
        let mut fps = farthest_point_sampling(self, self.local_geodesics(), &opts)?;
        if !tracker.report(0.1) {
            return Err(cancelled());
        }
        let heat = self.heat_solver()?;
        let n = self.vertex_count();
        let mut fields = try_zeroed::<f32>(samples * n, "the sample distance fields")?;
        let mut buffer = try_zeroed::<f64>(FIELD_CHUNK.min(samples) * n, "a field buffer")?;
        let mut diameter = fps.diameter;
        for (c, chunk) in fps.samples.chunks(FIELD_CHUNK).enumerate() {
            let buf = &mut buffer[..chunk.len() * n];
            heat.distances_from_each_into(chunk, buf)?;
            let rows = &mut fields[c * FIELD_CHUNK * n..][..chunk.len() * n];
            for (r, &d) in rows.iter_mut().zip(buf.iter()) {
                *r = d as f32;
                diameter = diameter.max(d);
            }
            let done = (c * FIELD_CHUNK + chunk.len()) as f64 / samples as f64;
            if !tracker.report(0.1 + 0.9 * done) {
                return Err(cancelled());
            }
        }
        fps.fields = Some(fields);
        fps.diameter = diameter;
        Ok(fps)
    }

    /// The geodesic diameter estimate of the default sampling (see [`Mesh::sampling`]).
    pub fn geodesic_diameter(&self, progress: &dyn Progress) -> Result<f64> {
        Ok(self
            .sampling(self.default_sample_count(), 0, progress)?
            .diameter)
    }

    /// The modified AGD (area-weighted mean 1) estimated from `samples` farthest point
    /// samples of `seed`; see [`super::agd`]. Cached for the latest `(samples, seed)`.
    pub fn agd(&self, samples: usize, seed: u64, progress: &dyn Progress) -> Result<Arc<Agd>> {
        let key = (samples, seed);
        if let Some(hit) = cached(&self.geodesic_cache().agd, key) {
            return Ok(hit);
        }
        let fps = self.sampling(samples, seed, progress)?;
        let agd = Arc::new(modified_agd(self, &fps)?);
        Ok(store(&self.geodesic_cache().agd, key, agd))
    }
}

impl Mesh {
    /// The marches of `anchors` anchors that serve balls of `radius` around `centres`
    /// (see [`super::anchors`]); the latest are cached and reused, or extended, by the
    /// next request with the same anchors and radius.
    pub fn anchor_marches(
        &self,
        anchors: usize,
        centres: &[u32],
        radius: f64,
    ) -> Result<Arc<AnchorMarches>> {
        let key = (anchors, radius.to_bits());
        // Computed without the lock held (see `heat_solver`).
        let previous = cached(&self.geodesic_cache().anchors, key);
        let marches = match previous {
            Some(cached) => cached.extended(self, centres, radius)?,
            None => Arc::new(AnchorMarches::new(self, anchors, centres, radius)?),
        };
        *lock(&self.geodesic_cache().anchors) = Some((key, marches.clone()));
        Ok(marches)
    }
}

/// The cached value of `key`, if that is what the slot holds (the lock held only to look).
fn cached<K: PartialEq, T>(slot: &Mutex<Option<(K, Arc<T>)>>, key: K) -> Option<Arc<T>> {
    match lock(slot).as_ref() {
        Some((k, v)) if *k == key => Some(v.clone()),
        _ => None,
    }
}

/// Stores `value` for `key` unless another thread stored that key meanwhile (then its
/// value, the same bits, is returned).
fn store<K: PartialEq, T>(slot: &Mutex<Option<(K, Arc<T>)>>, key: K, value: Arc<T>) -> Arc<T> {
    let mut slot = lock(slot);
    if let Some((k, v)) = slot.as_ref() {
        if *k == key {
            return v.clone();
        }
    }
    *slot = Some((key, value.clone()));
    value
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}
