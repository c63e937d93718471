//! Content identities: a 64-bit FNV-1a hash of what a model is (its codebook, network,
//! fine-tuned encoder and parameters as [`crate::model::Model::to_file`] writes them),
//! carried by the features it makes so that matching can refuse features of two
//! different models of the same width ([`crate::matching::check_same_source`]).

/// 64-bit FNV-1a over a byte stream.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fnv64(u64);

impl Fnv64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    pub(crate) fn new() -> Fnv64 {
        Fnv64(Fnv64::OFFSET)
    }

    pub(crate) fn update(&mut self, bytes: &[u8]) {
        let mut h = self.0;
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(Fnv64::PRIME);
        }
        self.0 = h;
    }

    /// The hash, never 0 (0 means "no identity" where identities are carried).
    pub(crate) fn finish(&self) -> u64 {
        self.0.max(1)
    }
}

/// A model's identity as a field of [`crate::model::Model`]: its content hash,
/// computed when the model is made. It compares equal to every other identity, so a
/// model's `PartialEq` stays what it was, equality of content (of which the hash is a
/// function).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Identity(pub(crate) u64);

impl PartialEq for Identity {
    fn eq(&self, _: &Identity) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv_1a_reference_values() {
        // The published FNV-1a 64 test vectors.
        let h = |s: &[u8]| {
            let mut f = Fnv64::new();
            f.update(s);
            f.0
        };
        assert_eq!(h(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(h(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(h(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
