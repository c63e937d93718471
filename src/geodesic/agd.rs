//! The modified average geodesic distance of method.md §1:
//! `AGD(x) = mean_y g(x, y) / mean_{x,y} g(x, y)`, area-weighted means, so that the
//! area-weighted mean of AGD over the shape is exactly 1 (the paper's change from Hilaga
//! et al., who divided by the extremum). Being a ratio of distances it is invariant
//! under scaling as well as under isometries.
//!
//! # Estimate
//!
//! `mean_y g(x, y)` is an integral over `y`; it is estimated by the quadrature whose
//! nodes are the farthest point samples and whose weights are their geodesic Voronoi
//! cell areas: `sum_s A_s g(s, x) / sum_s A_s`, with `g(s, x)` from the sample's full
//! field (a march from `s`; geodesic distance is symmetric). The normalizer is then the
//! lumped-mass-weighted mean of that over the vertices. With 400 well-spread samples
//! the estimate is within a fraction of a percent of the exact all-pairs value; the
//! test on a small mesh reports the number. [`modified_agd_exact`] is the all-pairs
//! reference (one march per vertex, `O(n^2)`), for small meshes and tests.

use rayon::prelude::*;

use super::local::LocalGeodesics;
use super::sampling::Fps;
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// Per-vertex modified AGD and the normalizer it was divided by.
#[derive(Clone, Debug, PartialEq)]
pub struct Agd {
    /// `AGD(x)` per working vertex; area-weighted mean 1.
    pub values: Vec<f64>,
    /// `mean_{x,y} g(x, y)` (area-weighted), in the mesh's units.
    pub mean_distance: f64,
}

fn normalize(raw: Vec<f64>, mass: &[f64]) -> Result<Agd> {
    let area: f64 = mass.iter().sum();
    let mean = raw.iter().zip(mass).map(|(r, m)| r * m).sum::<f64>() / area;
    if !(mean.is_finite() && mean > 0.0) {
        return Err(Error::Numerical(format!(
            "the mean geodesic distance is {mean}: a degenerate mesh"
        )));
    }
    Ok(Agd {
        values: raw.into_iter().map(|r| r / mean).collect(),
        mean_distance: mean,
    })
}

/// The estimate from farthest point samples with fields (see the module notes).
pub fn modified_agd(mesh: &Mesh, fps: &Fps) -> Result<Agd> {
    let n = mesh.vertex_count();
    let fields = fps.fields.as_ref().ok_or_else(|| {
        Error::InvalidArgument(
            "the AGD estimate needs the samples' fields (FpsOptions::fields)".into(),
        )
    })?;
    if fields.len() != fps.samples.len() * n || fps.cell_areas.len() != fps.samples.len() {
        return Err(Error::InvalidArgument(
            "the sampling was made on another mesh".into(),
        ));
    }
    let weight: f64 = fps.cell_areas.iter().sum();
    // Parallel over vertex blocks, each summing over samples in their fixed order, so
    // the result does not depend on the thread count.
    const BLOCK: usize = 4096;
    let mut raw = vec![0.0; n];
    raw.par_chunks_mut(BLOCK).enumerate().for_each(|(b, out)| {
        let lo = b * BLOCK;
        let len = out.len();
        for (row, &a) in fields.chunks_exact(n).zip(&fps.cell_areas) {
            for (o, &d) in out.iter_mut().zip(&row[lo..lo + len]) {
                *o += a * d as f64;
            }
        }
        for o in out.iter_mut() {
            *o /= weight;
        }
    });
    normalize(raw, &mesh.operators().mass)
}

/// The exact (all-pairs, on this mesh's fast marching) modified AGD: one full march
/// from every vertex, weighted by the lumped vertex areas. A march from `x` and one from
/// `y` give slightly different `g(x, y)` (first-order scheme), so the all-pairs matrix
/// is symmetrized, `(g_x(y) + g_y(x)) / 2`, as the estimate's samples-to-vertex fields
/// are its columns. `O(n^2)` time, `O(n)` memory per thread: for small meshes and for
/// measuring [`modified_agd`]'s error. Deterministic for any thread count.
pub fn modified_agd_exact(mesh: &Mesh, geo: &LocalGeodesics) -> Result<Agd> {
    let n = mesh.vertex_count();
    if geo.vertex_count() != n {
        return Err(Error::InvalidArgument(
            "the geodesic structure was built from another mesh".into(),
        ));
    }
    let mass = &mesh.operators().mass;
    let area: f64 = mass.iter().sum();
    // Fixed chunks of sources, each with its row sums and a column-sum vector; the
    // chunks are combined in order.
    const CHUNK: usize = 64;
    let parts: Vec<(Vec<f64>, Vec<f64>)> = (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map_init(
            || (geo.workspace(), vec![0.0; n]),
            |(ws, buf), c| {
                let (lo, hi) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
                let mut rows = Vec::with_capacity(hi - lo);
                let mut cols = vec![0.0; n];
                for s in lo..hi {
                    geo.distances_into(ws, &[s as u32], buf)
                        .expect("vertex in range");
                    rows.push(buf.iter().zip(mass).map(|(d, m)| d * m).sum::<f64>() / area);
                    let w = mass[s] / area;
                    for (c, d) in cols.iter_mut().zip(buf.iter()) {
                        *c += w * d;
                    }
                }
                (rows, cols)
            },
        )
        .collect();
    let mut raw: Vec<f64> = parts.iter().flat_map(|p| p.0.iter().copied()).collect();
    let mut cols = vec![0.0; n];
    for (_, c) in &parts {
        for (a, b) in cols.iter_mut().zip(c) {
            *a += b;
        }
    }
    for (r, c) in raw.iter_mut().zip(&cols) {
        *r = 0.5 * (*r + c);
    }
    normalize(raw, mass)
}
