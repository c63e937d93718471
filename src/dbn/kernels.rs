//! The dense kernels of RBM training and inference: faer's GEMM on one thread per fixed
//! output block (the blocks, not the threads, decide the arithmetic, so results are
//! the same bits whatever the thread count), and a vectorizable logistic function.

pub(crate) use crate::linalg::gemm;

const LOG2E: f32 = std::f32::consts::LOG2_E;
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;
/// 1.5 * 2^23: adding it rounds an `f32` of magnitude below 2^22 to an integer.
const ROUND: f32 = 12_582_912.0;

/// `e^x` in `f32` (Cephes' `expf` polynomial, relative error about 1e-7), clamped to
/// `[-87, 88]`; plain arithmetic, so the compiler vectorizes loops over it, unlike
/// the libm call behind `f32::exp`.
#[inline(always)]
pub(crate) fn exp(x: f32) -> f32 {
    let x = x.clamp(-87.0, 88.0);
    let s = x * LOG2E + ROUND;
    let n = s - ROUND;
    let k = (s.to_bits() as i32).wrapping_sub(ROUND.to_bits() as i32);
    let r = x - n * LN2_HI - n * LN2_LO;
    let mut p = 1.987_569_1e-4f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 0.5;
    let y = p * r * r + r + 1.0;
    y * f32::from_bits(((k + 127) as u32) << 23)
}

/// The logistic function `1 / (1 + e^-x)`.
#[inline(always)]
pub(crate) fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_and_sigmoid_are_accurate() {
        let mut worst = 0.0f64;
        let mut x = -80.0f64;
        while x < 80.0 {
            let got = exp(x as f32) as f64;
            let want = (x as f32 as f64).exp();
            worst = worst.max(((got - want) / want).abs());
            let s = sigmoid(x as f32) as f64;
            let ws = 1.0 / (1.0 + (-(x as f32 as f64)).exp());
            assert!(
                (s - ws).abs() <= 3e-7 * ws.max(1e-30) + 1e-30,
                "{x}: {s} vs {ws}"
            );
            x += 0.0137;
        }
        assert!(worst < 3e-7, "{worst}");
        assert_eq!(sigmoid(1000.0), 1.0);
        assert!(sigmoid(-1000.0) < 1e-37);
        assert!(sigmoid(f32::NAN).is_nan());
    }
}
