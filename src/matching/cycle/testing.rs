//! The test fixtures of cycle consistency: rings of points with known maps between
//! them, turned or partly wrong.

use super::*;

pub(super) const N: usize = 24;

/// A ring of `N` points, distances along it (diameter pi).
pub(super) fn ring_distances() -> Vec<f64> {
    let step = 2.0 * std::f64::consts::PI / N as f64;
    (0..N * N)
        .map(|k| {
            let d = (k / N).abs_diff(k % N);
            d.min(N - d) as f64 * step
        })
        .collect()
}

pub(super) fn ring(features: &[f32], distances: &[f64]) -> PointSet<'static> {
    // Leaked: the tests' point sets live as long as the test.
    let features: &'static [f32] = Box::leak(features.to_vec().into_boxed_slice());
    let distances: &'static [f64] = Box::leak(distances.to_vec().into_boxed_slice());
    PointSet {
        distances,
        diameter: std::f64::consts::PI,
        ..PointSet::new(features, 1)
    }
}

pub(super) fn map(shift: usize) -> Vec<Match> {
    (0..N as u32)
        .map(|i| Match {
            source: i,
            target: (i + shift as u32) % N as u32,
            confidence: 1.0,
        })
        .collect()
}

/// Every ordered pair of `k` rings with two candidates, the right map (0) and the
/// map turned by half a ring (1), each pair's pick from `start`.
pub(super) fn collection(
    k: usize,
    start: impl Fn(usize, usize) -> usize,
) -> (Vec<PointSet<'static>>, Vec<(usize, usize, usize)>) {
    let d = ring_distances();
    let f = vec![0.0f32; N];
    let shapes = (0..k).map(|_| ring(&f, &d)).collect();
    let mut pairs = Vec::new();
    for x in 0..k {
        for y in 0..k {
            if x != y {
                pairs.push((x, y, start(x, y)));
            }
        }
    }
    (shapes, pairs)
}

pub(super) fn run(
    shapes: &[PointSet],
    pairs: &[(usize, usize, usize)],
    results: &[Vec<Match>],
    eligible: &[bool],
) -> Result<Picks> {
    let pcs: Vec<PairCandidates> = pairs
        .iter()
        .map(|&(from, to, pick)| PairCandidates {
            from,
            to,
            results,
            eligible,
            pick,
        })
        .collect();
    consistent_picks(shapes, &pcs, &CycleParams::default())
}

/// Shapes, ordered pairs, a map per pair.
pub(super) type Mapped = (Vec<PointSet<'static>>, Vec<(usize, usize)>, Vec<Vec<Match>>);

/// Every ordered pair of `k` rings mapped by `map(0)` (right), but for those that
/// `change` edits.
pub(super) fn right_maps(k: usize, change: impl Fn(usize, usize, &mut Vec<Match>)) -> Mapped {
    let (shapes, pairs) = collection(k, |_, _| 0);
    let ends: Vec<(usize, usize)> = pairs.iter().map(|p| (p.0, p.1)).collect();
    let maps = ends
        .iter()
        .map(|&(x, y)| {
            let mut m = map(0);
            change(x, y, &mut m);
            m
        })
        .collect();
    (shapes, ends, maps)
}

pub(super) fn target_of(m: &[Match], s: u32) -> Option<u32> {
    m.iter().find(|x| x.source == s).map(|x| x.target)
}
