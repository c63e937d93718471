//! The fast pointwise step of [`super::dense`]: each vertex of `A` to its nearest
//! vertex of `B` in a functional map's spectral embedding, found by descent on `B`'s
//! mesh graph instead of a search over every vertex. A vertex starts at the image of
//! its nearest ZoomOut sample (in edge hops on `A`; that image comes from the sampled
//! round's exhaustive search among `B`'s samples) and moves to the neighbour nearest
//! in the embedding while one is nearer. The embedding distance varies smoothly over
//! `B`, so from a start near the answer the descent ends there; it costs a few
//! neighbourhoods per vertex instead of all of `B` (the exhaustive search is an
//! `n_A x n_B x k` product: 31 GFLOP on a SCAPE pair at `k = 100`).

use faer::Mat;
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
