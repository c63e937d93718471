//! The fast searches of [`super::dense`].
//!
//! - [`nearest_f32`]: each row of one matrix to its nearest row of another, an
//!   exhaustive search done as blocked single-precision products
//!   (`|t|^2 - 2 q.t` per pair) with a per-row argmin: the ZoomOut rounds' pointwise
//!   maps among the samples (2000 x 2000 x k, 40 rounds by default).
//! - [`descend`]: each vertex of `A` to its nearest vertex of `B` in a functional
//!   map's spectral embedding, found by descent on `B`'s mesh graph instead of a search
//!   over every vertex. A vertex starts at the image of its nearest ZoomOut sample (in
//!   edge hops on `A`; that image comes from the exhaustive search among `B`'s
//!   samples) and moves to the neighbour nearest in the embedding while one is nearer.
//!   The embedding distance varies smoothly over `B`, so from a start near the answer
//!   the descent ends there; it costs a few neighbourhoods per vertex instead of all of
//!   `B` (the exhaustive search is an `n_A x n_B x k` product: 31 GFLOP on a SCAPE pair
//!   at `k = 100`).

use faer::{Accum, Mat, MatRef};
use rayon::prelude::*;

use super::zoomout::Basis;
use crate::Mesh;

/// What the descent needs of the two meshes.
pub(crate) struct Graphs {
    /// Per vertex of `A`, the index (into the ZoomOut samples) of its nearest sample in
    /// edge hops (ties to the sample reached first in a breadth-first sweep).
    pub parent: Vec<u32>,
    /// `B`'s vertex neighbours, compressed rows.
    pub offsets: Vec<usize>,
    pub neighbours: Vec<u32>,
}

impl Graphs {
    /// The graphs of the working meshes, with `points` (working ids of `A`) the samples.
    pub(crate) fn new(mesh_a: &Mesh, mesh_b: &Mesh, points: &[u32]) -> Graphs {
        let adjacency = |mesh: &Mesh| -> (Vec<usize>, Vec<u32>) {
            let n = mesh.vertex_count();
            let mut degree = vec![0usize; n + 1];
            for e in mesh.edges() {
                degree[e[0] as usize + 1] += 1;
                degree[e[1] as usize + 1] += 1;
            }
            for i in 0..n {
                degree[i + 1] += degree[i];
            }
            let mut fill = degree.clone();
            let mut neighbours = vec![0u32; degree[n]];
            for e in mesh.edges() {
                for (x, y) in [(e[0], e[1]), (e[1], e[0])] {
                    neighbours[fill[x as usize]] = y;
                    fill[x as usize] += 1;
                }
            }
            (degree, neighbours)
        };
        let (ao, an) = adjacency(mesh_a);
        let na = mesh_a.vertex_count();
        let mut parent = vec![u32::MAX; na];
        let mut queue = std::collections::VecDeque::new();
        for (i, &p) in points.iter().enumerate() {
            if parent[p as usize] == u32::MAX {
                parent[p as usize] = i as u32;
                queue.push_back(p);
            }
        }
        while let Some(v) = queue.pop_front() {
            for &w in &an[ao[v as usize]..ao[v as usize + 1]] {
                if parent[w as usize] == u32::MAX {
                    parent[w as usize] = parent[v as usize];
                    queue.push_back(w);
                }
            }
        }
        // A vertex no sample reaches (the working mesh is one component, so none).
        for p in parent.iter_mut() {
            if *p == u32::MAX {
                *p = 0;
            }
        }
        let (offsets, neighbours) = adjacency(mesh_b);
        Graphs {
            parent,
            offsets,
            neighbours,
        }
    }
}

/// Per vertex of `A`, the vertex of `B` the descent ends at under `c` (`k x k`) and its
/// squared embedding distance, each vertex starting at `sample_images[parent]`.
pub(crate) fn descend(
    a: &Basis,
    b: &Basis,
    c: &Mat<f64>,
    graphs: &Graphs,
    sample_images: &[u32],
) -> Vec<(u32, f64)> {
    let k = c.nrows();
    let all_b: Vec<u32> = (0..b.n() as u32).collect();
    let pb = b.rows(&all_b, k);
    let mut e = Mat::<f64>::zeros(b.n(), k);
    crate::linalg::gemm(
        e.as_mut(),
        faer::Accum::Replace,
        pb.as_ref(),
        c.transpose(),
        1.0,
    );
    // Row-major copies, so each distance streams through one row.
    let er: Vec<f64> = (0..b.n())
        .flat_map(|i| (0..k).map(move |j| (i, j)))
        .map(|(i, j)| e[(i, j)])
        .collect();
    (0..a.n())
        .into_par_iter()
        .map(|x| {
            let q = &a.eigenvectors[x * a.width..x * a.width + k];
            let dist = |y: u32| -> f64 {
                er[y as usize * k..(y as usize + 1) * k]
                    .iter()
                    .zip(q)
                    .map(|(u, v)| (u - v) * (u - v))
                    .sum()
            };
            let mut y = sample_images[graphs.parent[x] as usize];
            let mut dy = dist(y);
            for _ in 0..b.n() {
                let mut best = (dy, y);
                for &z in
                    &graphs.neighbours[graphs.offsets[y as usize]..graphs.offsets[y as usize + 1]]
                {
                    let dz = dist(z);
                    if dz < best.0 || (dz == best.0 && z < best.1 && dz < dy) {
                        best = (dz, z);
                    }
                }
                if best.1 == y {
                    break;
                }
                (dy, y) = best;
            }
            (y, dy)
        })
        .collect()
}

/// Query rows per product of [`nearest_f32`] (fixed, so the result does not depend on
/// the thread count): a `t x 64` block of single-precision dot products, 512 KiB for
/// 2000 targets.
const QUERY_BLOCK: usize = 64;

/// For each row of `queries` (`q x k`), the index of the nearest row of `targets`
/// (`t x k`, `t >= 1`) by squared Euclidean distance, ties to the lower index,
/// computed in single precision as `|t_j|^2 - 2 q.t_j` (the query's own norm does not
/// move the argmin) from one product per block of [`QUERY_BLOCK`] queries. Rounding
/// can swap two targets whose distances agree to about `1e-6` of the rows' squared
/// norms; the values must be finite. The same result on any thread count.
pub(crate) fn nearest_f32(queries: MatRef<'_, f32>, targets: MatRef<'_, f32>) -> Vec<u32> {
    let (q, t) = (queries.nrows(), targets.nrows());
    assert!(t > 0 && queries.ncols() == targets.ncols());
    let norms: Vec<f32> = (0..t)
        .map(|j| (0..targets.ncols()).map(|c| targets[(j, c)].powi(2)).sum())
        .collect();
    let blocks: Vec<usize> = (0..q).step_by(QUERY_BLOCK).collect();
    blocks
        .par_iter()
        .flat_map_iter(|&r0| {
            let r = QUERY_BLOCK.min(q - r0);
            // Column i: query r0 + i against every target, contiguous.
            let mut g = Mat::<f32>::zeros(t, r);
            crate::linalg::gemm(
                g.as_mut(),
                Accum::Replace,
                targets,
                queries.subrows(r0, r).transpose(),
                1.0,
            );
            let norms = &norms;
            (0..r)
                .map(move |i| argmin_shifted(norms, g.col_as_slice(i)))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// Lanes of [`argmin_shifted`]'s scan: independent running minima the compiler keeps
/// in vector registers.
const LANES: usize = 16;

/// The lowest index of the least `norms[j] - 2 dots[j]`.
fn argmin_shifted(norms: &[f32], dots: &[f32]) -> u32 {
    debug_assert_eq!(norms.len(), dots.len());
    let mut best = [f32::INFINITY; LANES];
    let mut at = [0u32; LANES];
    let whole = norms.len() / LANES * LANES;
    for (c, (n, d)) in norms[..whole]
        .chunks_exact(LANES)
        .zip(dots[..whole].chunks_exact(LANES))
        .enumerate()
    {
        for l in 0..LANES {
            let v = n[l] - 2.0 * d[l];
            // Strictly less: each lane keeps its first (lowest) index of a tie.
            if v < best[l] {
                best[l] = v;
                at[l] = (c * LANES + l) as u32;
            }
        }
    }
    let mut min = (f32::INFINITY, u32::MAX);
    for j in whole..norms.len() {
        let v = norms[j] - 2.0 * dots[j];
        if v < min.0 {
            min = (v, j as u32);
        }
    }
    // Across lanes (and the tail, whose indices are the highest): the least value,
    // then the lowest index.
    for l in 0..LANES {
        if best[l] < min.0 || (best[l] == min.0 && at[l] < min.1) {
            min = (best[l], at[l]);
        }
    }
    if min.1 == u32::MAX {
        // Every value infinite (no finite distance): the first target.
        0
    } else {
        min.1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The brute-force reference: the lowest index of the least `|q - t_j|^2`.
    fn brute(queries: &Mat<f32>, targets: &Mat<f32>) -> Vec<u32> {
        (0..queries.nrows())
            .map(|i| {
                let mut best = (f32::INFINITY, 0u32);
                for j in 0..targets.nrows() {
                    let d: f32 = (0..queries.ncols())
                        .map(|c| (queries[(i, c)] - targets[(j, c)]).powi(2))
                        .sum();
                    if d < best.0 {
                        best = (d, j as u32);
                    }
                }
                best.1
            })
            .collect()
    }

    /// A small deterministic generator (xorshift).
    fn values(seed: u64, count: usize) -> Vec<u32> {
        let mut x = seed;
        (0..count)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 32) as u32
            })
            .collect()
    }

    #[test]
    fn nearest_rows_in_f32_equal_the_brute_force_argmin() {
        // Small integers: every product and sum is exact in f32, so the GEMM form and
        // the direct distance agree to the bit and the argmins must be equal; 197
        // queries (blocks of 64 and a partial one) against 53 targets (lanes of 16
        // and a tail), values in -4..=4 in 6 dimensions, with many exact ties.
        let (q, t, k) = (197, 53, 6);
        let v = values(7, (q + t) * k);
        let int = |x: u32| (x % 9) as f32 - 4.0;
        let queries = Mat::from_fn(q, k, |i, c| int(v[i * k + c]));
        let targets = Mat::from_fn(t, k, |j, c| int(v[(q + j) * k + c]));
        let got = nearest_f32(queries.as_ref(), targets.as_ref());
        assert_eq!(got, brute(&queries, &targets));
        // Random reals: the same argmin wherever the two nearest are apart by more
        // than rounding.
        let (q, t, k) = (300, 2000, 40);
        let v = values(11, (q + t) * k);
        let real = |x: u32| x as f32 / u32::MAX as f32 - 0.5;
        let queries = Mat::from_fn(q, k, |i, c| real(v[i * k + c]));
        let targets = Mat::from_fn(t, k, |j, c| real(v[(q + j) * k + c]));
        let got = nearest_f32(queries.as_ref(), targets.as_ref());
        let want = brute(&queries, &targets);
        let differ = got.iter().zip(&want).filter(|(a, b)| a != b).count();
        assert!(differ <= 1, "{differ} of {q} argmins differ");
    }

    #[test]
    fn ties_go_to_the_lower_index() {
        // Targets 3, 20 and 37 (one per lane group, the last in the tail region of a
        // 40-row set) are copies of one row; the query equals it: the answer is 3.
        let k = 4;
        let row = [1.0f32, -2.0, 0.5, 3.0];
        let targets = Mat::from_fn(40, k, |j, c| {
            if j == 3 || j == 20 || j == 37 {
                row[c]
            } else {
                10.0 + j as f32 + c as f32
            }
        });
        let queries = Mat::from_fn(1, k, |_, c| row[c]);
        assert_eq!(nearest_f32(queries.as_ref(), targets.as_ref()), vec![3]);
        // Every target equal: the first.
        let same = Mat::from_fn(35, k, |_, c| row[c]);
        let qs = Mat::from_fn(2, k, |i, c| row[c] + i as f32);
        assert_eq!(nearest_f32(qs.as_ref(), same.as_ref()), vec![0, 0]);
        // Equidistant on both sides, in the tail and in a lane: the lower index.
        let line = Mat::from_fn(34, 1, |j, _| j as f32);
        let mid = Mat::from_fn(2, 1, |i, _| [16.5f32, 32.5][i]);
        assert_eq!(nearest_f32(mid.as_ref(), line.as_ref()), vec![16, 32]);
    }
}
