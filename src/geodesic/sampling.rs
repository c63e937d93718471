//! Farthest point sampling by geodesic distance (the feature points of method.md §2),
//! and the geodesic diameter `D` that every radius and error is measured in.
//!
//! # Determinism
//!
//! The start is fixed by the seed: the vertex `splitmix64(seed) mod n` is drawn, and the
//! first sample is the vertex farthest from it (a first sweep of the diameter's double
//! sweep, so the sampling starts at an extremity as pyFM's non-random start does, and
//! sample 1 is then the far end of the double sweep). Each next sample is the vertex
//! farthest from the chosen ones, ties to the lowest index, never a chosen vertex. The
//! selection is serial; only the full fields, which do not feed back into it, are
//! computed in parallel. So the result is the same for every thread count.
//!
//! # Cost
//!
//! Sample `k` re-marches only where it is closer than the current distance to the
//! chosen set (its new Voronoi cell, plus a one-ring rim), so the selection costs a few
//! full marches in all; a sample's full field (when asked for) is a separate full march,
//! in parallel over samples.
//!
//! Values near cell borders come from a march that stops at the border, so the
//! sampling's distance-to-the-set can exceed the exact minimum over full fields by a
//! first-order discretization amount; the full fields are plain full marches.

use rayon::prelude::*;

use super::local::LocalGeodesics;
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// What [`farthest_point_sampling`] computes.
#[derive(Clone, Debug, PartialEq)]
pub struct FpsOptions {
    /// Number of samples, `1..=n`. The paper's default is 400.
    pub samples: usize,
    /// Fixes the start (see the module notes).
    pub seed: u64,
    /// Keep each sample's full distance field (`samples x n` `f32`, 84 MB for 400
    /// samples on 52k vertices). Needed by the AGD estimate and improves `D`.
    pub fields: bool,
}

impl Default for FpsOptions {
    fn default() -> Self {
        FpsOptions {
            samples: 400,
            seed: 0,
            fields: true,
        }
    }
}

/// The result of farthest point sampling.
#[derive(Clone, Debug, PartialEq)]
pub struct Fps {
    /// The samples (working vertex ids), in the order chosen.
    pub samples: Vec<u32>,
    /// Per vertex, the geodesic distance to the nearest sample.
    pub min_distance: Vec<f64>,
    /// Per vertex, the index into `samples` of its nearest sample (its geodesic Voronoi
    /// cell; ties go to the earlier sample).
    pub owner: Vec<u32>,
    /// Per sample, its Voronoi cell's area: the sum of the lumped vertex areas of the
    /// vertices it owns. Sums to the mesh's area.
    pub cell_areas: Vec<f64>,
    /// `max min_distance`: every vertex is within this of a sample.
    pub covering_radius: f64,
    /// With [`FpsOptions::fields`]: row `k` is the full field of `samples[k]`,
    /// `samples.len() x n` row-major, `f32` (geodesic values need ~1e-3 relative
    /// accuracy at best from a first-order scheme; f32 halves the memory).
    pub fields: Option<Vec<f32>>,
    /// A lower bound on the geodesic diameter: the double sweep's value (the field of
    /// sample 0 at sample 1's vertex) and, with fields, the largest value in any field.
    pub diameter: f64,
}

/// The 64-bit finalizer of splitmix64 (Steele, Lea & Flood 2014): a well-mixed draw
/// from any seed, 0 included.
pub fn splitmix64(seed: u64) -> u64 {
    let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The vertex the seed draws: `splitmix64(seed) mod n`.
pub fn seeded_vertex(seed: u64, n: usize) -> u32 {
    (splitmix64(seed) % n as u64) as u32
}

/// Argmax of `values`, ties to the lowest index, skipping `excluded` vertices.
fn farthest(values: &[f64], excluded: Option<&[bool]>) -> Option<u32> {
    let mut best: Option<(u32, f64)> = None;
    for (v, &d) in values.iter().enumerate() {
        if excluded.is_some_and(|e| e[v]) {
            continue;
        }
        if best.is_none_or(|(_, b)| d > b) {
            best = Some((v as u32, d));
        }
    }
    best.map(|b| b.0)
}

/// Farthest point sampling of `mesh` (`geo` must be built from it).
pub fn farthest_point_sampling(
    mesh: &Mesh,
    geo: &LocalGeodesics,
    opts: &FpsOptions,
) -> Result<Fps> {
    let n = mesh.vertex_count();
    if geo.vertex_count() != n {
        return Err(Error::InvalidArgument(
            "the geodesic structure was built from another mesh".into(),
        ));
    }
    if opts.samples == 0 || opts.samples > n {
        return Err(Error::InvalidArgument(format!(
            "cannot take {} samples from {n} vertices (need 1..={n})",
            opts.samples
        )));
    }
    let mut ws = geo.workspace();
    let start = seeded_vertex(opts.seed, n);
    geo.march(&mut ws, &[(start, 0.0)], f64::INFINITY)?;
    let first = (0..n as u32)
        .fold((start, 0.0), |(bv, bd), v| {
            let d = ws.distance(v);
            if d > bd {
                (v, d)
            } else {
                (bv, bd)
            }
        })
        .0;

    let mut min_distance = vec![f64::INFINITY; n];
    let mut owner = vec![0u32; n];
    let mut chosen = vec![false; n];
    let mut samples = Vec::with_capacity(opts.samples);
    let mut next = first;
    let mut sweep = 0.0;
    for k in 0..opts.samples {
        samples.push(next);
        chosen[next as usize] = true;
        geo.march_pruned(&mut ws, next, &mut min_distance, &mut owner, k as u32);
        if k == 0 {
            sweep = min_distance.iter().cloned().fold(0.0, f64::max);
        }
        if k + 1 < opts.samples {
            next = farthest(&min_distance, Some(&chosen)).expect("fewer samples than vertices");
        }
    }
    let mass = &mesh.operators().mass;
    let mut cell_areas = vec![0.0; samples.len()];
    for v in 0..n {
        cell_areas[owner[v] as usize] += mass[v];
    }
    let covering_radius = min_distance.iter().cloned().fold(0.0, f64::max);

    let mut diameter = sweep;
    let fields = if opts.fields {
        let mut f = vec![0f32; samples.len() * n];
        let maxima: Vec<f64> = f
            .par_chunks_mut(n)
            .zip(samples.par_iter())
            .map_init(
                || (geo.workspace(), vec![0.0; n]),
                |(ws, buf), (row, &s)| {
                    geo.distances_into(ws, &[s], buf)
                        .expect("sample is a vertex");
                    let mut m = 0.0f64;
                    for (r, &d) in row.iter_mut().zip(buf.iter()) {
                        *r = d as f32;
                        m = m.max(d);
                    }
                    m
                },
            )
            .collect();
        diameter = maxima.into_iter().fold(diameter, f64::max);
        Some(f)
    } else {
        None
    };
    Ok(Fps {
        samples,
        min_distance,
        owner,
        cell_areas,
        covering_radius,
        fields,
        diameter,
    })
}

/// A geodesic diameter estimate and the pair of vertices that realizes it.
#[derive(Clone, Debug, PartialEq)]
pub struct Diameter {
    /// The estimate: the geodesic distance between `endpoints`.
    pub value: f64,
    /// The two vertices (working ids) that realize it.
    pub endpoints: [u32; 2],
}

/// Repeated sweeps: from the seeded vertex go to the farthest vertex `a`, from `a` to
/// its farthest `b`, and keep sweeping from the new end while the value grows (at most
/// `max_sweeps` marches after the first, 2 = the classic double sweep). Always a lower
/// bound on the true (discrete) diameter; exact on a sphere or a convex-ish blob up to
/// discretization, and within a few percent on the shapes tested (see the tests).
pub fn geodesic_diameter(geo: &LocalGeodesics, seed: u64, max_sweeps: usize) -> Result<Diameter> {
    let n = geo.vertex_count();
    if max_sweeps == 0 {
        return Err(Error::InvalidArgument(
            "max_sweeps must be at least 1".into(),
        ));
    }
    let mut ws = geo.workspace();
    let mut field = vec![0.0; n];
    let mut from = seeded_vertex(seed, n);
    geo.distances_into(&mut ws, &[from], &mut field)?;
    let mut best = Diameter {
        value: 0.0,
        endpoints: [from, from],
    };
    for _ in 0..max_sweeps {
        let to = farthest(&field, None).expect("non-empty mesh");
        from = to;
        geo.distances_into(&mut ws, &[from], &mut field)?;
        let far = farthest(&field, None).expect("non-empty mesh");
        if field[far as usize] <= best.value {
            break;
        }
        best = Diameter {
            value: field[far as usize],
            endpoints: [from, far],
        };
    }
    Ok(best)
}
