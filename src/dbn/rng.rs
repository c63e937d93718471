//! The counter-based generator behind every random choice of DBN training: a draw is
//! a pure function of `(seed, purpose, layer, epoch, batch, element)`, so it does not
//! depend on which thread asks for it, in which order, or how the work is blocked.
//! The function is splitmix64 (Steele, Lea & Flood 2014) evaluated at a position: the
//! key is the mixed seed and stream parts, the position `i` the element's index.

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;

#[inline(always)]
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Purposes, so that streams of different uses never coincide.
pub(crate) const INIT: u64 = 1;
pub(crate) const SHUFFLE: u64 = 2;
pub(crate) const SAMPLE: u64 = 3;
pub(crate) const HOLDOUT: u64 = 4;
/// Fine-tuning: the head's initial weights, each step's pair and points.
pub(crate) const HEAD: u64 = 5;
pub(crate) const TUNE: u64 = 6;

/// One stream of draws, addressed by position.
#[derive(Clone, Copy, Debug)]
pub struct Stream {
    key: u64,
}

impl Stream {
    /// The stream of `seed` and `parts` (purpose, layer, epoch, batch, ...).
    pub fn new(seed: u64, parts: &[u64]) -> Stream {
        let mut key = mix(seed.wrapping_add(GOLDEN));
        for &p in parts {
            key = mix(key ^ mix(p.wrapping_add(GOLDEN).wrapping_mul(GOLDEN | 1)));
        }
        Stream { key }
    }

    /// 64 random bits at position `i`.
    #[inline(always)]
    pub fn bits(&self, i: u64) -> u64 {
        mix(self
            .key
            .wrapping_add(i.wrapping_add(1).wrapping_mul(GOLDEN)))
    }

    /// A uniform value in `[0, 1)` with 24 random bits (exact in `f32`).
    #[inline(always)]
    pub fn uniform(&self, i: u64) -> f32 {
        (self.bits(i) >> 40) as f32 * (1.0 / 16_777_216.0)
    }

    /// A uniform value in `(0, 1]` with 53 random bits.
    fn uniform_open0(&self, i: u64) -> f64 {
        ((self.bits(i) >> 11) + 1) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// A standard normal value (Box–Muller on positions `2i`, `2i + 1`).
    pub fn normal(&self, i: u64) -> f64 {
        let u1 = self.uniform_open0(2 * i);
        let u2 = self.uniform_open0(2 * i + 1);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// A uniform integer in `0..n` (`n >= 1`), by the multiply-high method.
    pub fn below(&self, i: u64, n: usize) -> usize {
        ((self.bits(i) as u128 * n as u128) >> 64) as usize
    }

    /// Shuffles `v` in place (Fisher–Yates), drawing from positions `0..v.len()`.
    pub fn shuffle<T>(&self, v: &mut [T]) {
        for i in (1..v.len()).rev() {
            let j = self.below(i as u64, i + 1);
            v.swap(i, j);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_uniform_enough_and_streams_differ() {
        let s = Stream::new(7, &[SAMPLE, 0, 1, 2]);
        let n = 100_000u64;
        let mean: f64 = (0..n).map(|i| s.uniform(i) as f64).sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        let m2: f64 = (0..n).map(|i| s.normal(i).powi(2)).sum::<f64>() / n as f64;
        assert!((m2 - 1.0).abs() < 0.02, "{m2}");
        let t = Stream::new(7, &[SAMPLE, 0, 1, 3]);
        assert_ne!(s.bits(0), t.bits(0));
        assert_eq!(s.bits(5), Stream::new(7, &[SAMPLE, 0, 1, 2]).bits(5));
        let mut v: Vec<usize> = (0..50).collect();
        s.shuffle(&mut v);
        let mut sorted = v.clone();
        sorted.sort();
        assert_eq!(sorted, (0..50).collect::<Vec<_>>());
        assert_ne!(v, sorted);
    }
}
