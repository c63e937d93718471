//! Validation and clean-up of the caller's arrays: what is refused, what is dropped,
//! and the numbering maps between the caller's mesh and the working mesh.

use rayon::prelude::*;

use super::geometry::{cross, is_zero_area, norm, sub, Vec3};
use super::report::{TriangleStatus, VertexStatus};
use super::topology::{group_by_key, UnionFind};
use crate::error::{Error, Result};

/// The outcome of cleaning: the working mesh in its own numbering, plus the maps.
pub(crate) struct Cleaned {
    pub(crate) positions: Vec<Vec3>,
    pub(crate) triangles: Vec<[u32; 3]>,
    /// Working vertex -> caller's vertex (increasing, so relative order is kept).
    pub(crate) to_input: Vec<u32>,
    /// Caller's vertex -> working vertex, `u32::MAX` where left out.
    pub(crate) from_input: Vec<u32>,
    pub(crate) vertex_status: Vec<VertexStatus>,
    pub(crate) triangle_status: Vec<TriangleStatus>,
    pub(crate) components: usize,
}

pub(crate) const LEFT_OUT: u32 = u32::MAX;

/// The largest coordinate magnitude accepted. Areas are products of two lengths and the
/// geometry squares them (`|e1 x e2|^2`, fourth powers of lengths): from 1e30 these stay
/// below 1e122, far inside `f64`; at 1e100 they overflow and a mesh's area is infinite.
pub const MAX_COORDINATE: f64 = 1e30;

/// The smallest extent accepted for what the triangles span (the largest side of their
/// bounding box). At 1e-30 fourth powers of lengths are 1e-120, far above `f64`'s
/// smallest normal (2.2e-308); at 1e-100 they underflow to 0 and every triangle would
/// read as zero area. Triangles far smaller than the mesh that holds them are still
/// judged by [`super::ZERO_AREA_RELATIVE`].
pub const MIN_EXTENT: f64 = 1e-30;

/// Refuses what cannot be repaired: empty input, non-finite coordinates, indices out of
/// range, more vertices than a `u32` index can name.
pub(crate) fn validate(positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<()> {
    let n = positions.len();
    if n == 0 {
        return Err(Error::InvalidMesh("the mesh has no vertices".into()));
    }
    if triangles.is_empty() {
        return Err(Error::InvalidMesh("the mesh has no triangles".into()));
    }
    if n > u32::MAX as usize {
        return Err(Error::TooLarge(format!(
            "{n} vertices: triangle indices are 32-bit, so at most {} vertices can be used",
            u32::MAX
        )));
    }
    let mut bad = positions
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.iter().all(|x| x.is_finite()));
    if let Some((first, p)) = bad.next() {
        let count = 1 + bad.count();
        return Err(Error::InvalidMesh(format!(
            "vertex {first} has a non-finite coordinate ({}, {}, {}); {count} vertex(es) in all",
            p[0], p[1], p[2]
        )));
    }
    let mut too_far = positions
        .iter()
        .enumerate()
        .filter(|(_, p)| p.iter().any(|x| x.abs() > MAX_COORDINATE));
    if let Some((first, p)) = too_far.next() {
        let count = 1 + too_far.count();
        return Err(Error::InvalidMesh(format!(
            "vertex {first} is ({:e}, {:e}, {:e}), outside the accepted coordinate range \
             (magnitude at most {MAX_COORDINATE:e}; rescale the mesh); {count} vertex(es) in all",
            p[0], p[1], p[2]
        )));
    }
    let mut out_of_range = triangles
        .iter()
        .enumerate()
        .filter(|(_, t)| t.iter().any(|&i| i as usize >= n));
    if let Some((first, t)) = out_of_range.next() {
        let count = 1 + out_of_range.count();
        return Err(Error::InvalidMesh(format!(
            "triangle {first} is ({}, {}, {}) but vertex indices must be below {n}; \
             {count} triangle(s) in all",
            t[0], t[1], t[2]
        )));
    }
    // The extent of what the triangles use (an unreferenced vertex far away must not hide
    // a mesh that is too small).
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for &i in triangles.iter().flatten() {
        let p = positions[i as usize];
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let extent = (0..3).map(|a| hi[a] - lo[a]).fold(0.0, f64::max);
    if extent < MIN_EXTENT {
        return Err(Error::InvalidMesh(format!(
            "the triangles span at most {extent:e} along any axis, outside the accepted \
             coordinate range (an extent of at least {MIN_EXTENT:e}; rescale the mesh)"
        )));
    }
    Ok(())
}

/// Drops degenerate and duplicate triangles, keeps the largest component (by area; ties
/// by vertex count, then by lowest vertex index), and renumbers the vertices kept.
pub(crate) fn clean(positions: &[Vec3], triangles: &[[u32; 3]]) -> Result<Cleaned> {
    let n = positions.len();
    let (mut triangle_status, area): (Vec<TriangleStatus>, Vec<f64>) = triangles
        .par_iter()
        .map(|&[a, b, c]| {
            if a == b || b == c || a == c {
                return (TriangleStatus::RepeatedIndex, 0.0);
            }
            let (pa, pb, pc) = (
                positions[a as usize],
                positions[b as usize],
                positions[c as usize],
            );
            if is_zero_area(pa, pb, pc) {
                return (TriangleStatus::ZeroArea, 0.0);
            }
            (
                TriangleStatus::Kept,
                0.5 * norm(cross(sub(pb, pa), sub(pc, pa))),
            )
        })
        .unzip();
    mark_duplicates(n, triangles, &mut triangle_status);

    // Triangles that passed the per-triangle checks; components are decided below.
    let valid_mask: Vec<bool> = triangle_status
        .iter()
        .map(|&s| s == TriangleStatus::Kept)
        .collect();
    let valid = |t: usize| valid_mask[t];
    if !valid_mask.iter().any(|&v| v) {
        let count = |s| triangle_status.iter().filter(|&&x| x == s).count();
        return Err(Error::InvalidMesh(format!(
            "no usable triangle: of {} triangle(s), {} repeat an index, {} have zero area, \
             {} are duplicates",
            triangles.len(),
            count(TriangleStatus::RepeatedIndex),
            count(TriangleStatus::ZeroArea),
            count(TriangleStatus::Duplicate)
        )));
    }

    let mut uf = UnionFind::new(n);
    let mut referenced = vec![false; n];
    for (t, tri) in triangles.iter().enumerate() {
        if valid(t) {
            uf.union(tri[0], tri[1]);
            uf.union(tri[1], tri[2]);
            for &v in tri {
                referenced[v as usize] = true;
            }
        }
    }
    // Per component root: area, vertex count, lowest vertex (visited in increasing order).
    let mut stats: Vec<(f64, usize, u32)> = vec![(0.0, 0, u32::MAX); n];
    for v in 0..n as u32 {
        if referenced[v as usize] {
            let s = &mut stats[uf.find(v) as usize];
            s.1 += 1;
            s.2 = s.2.min(v);
        }
    }
    for (t, tri) in triangles.iter().enumerate() {
        if valid(t) {
            stats[uf.find(tri[0]) as usize].0 += area[t];
        }
    }
    let components = stats.iter().filter(|s| s.1 > 0).count();
    let keep_root = (0..n)
        .filter(|&r| stats[r].1 > 0)
        .max_by(|&a, &b| {
            let (x, y) = (stats[a], stats[b]);
            x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(y.2.cmp(&x.2))
        })
        .expect("at least one component") as u32;

    let mut vertex_status = vec![VertexStatus::Unreferenced; n];
    let mut from_input = vec![LEFT_OUT; n];
    let mut to_input = Vec::new();
    let mut kept_positions = Vec::new();
    for v in 0..n {
        if referenced[v] {
            if uf.find(v as u32) == keep_root {
                vertex_status[v] = VertexStatus::Kept;
                from_input[v] = to_input.len() as u32;
                to_input.push(v as u32);
                kept_positions.push(positions[v]);
            } else {
                vertex_status[v] = VertexStatus::OtherComponent;
            }
        }
    }
    let mut kept_triangles = Vec::new();
    for (t, tri) in triangles.iter().enumerate() {
        if valid(t) {
            if uf.find(tri[0]) == keep_root {
                kept_triangles.push(tri.map(|v| from_input[v as usize]));
            } else {
                triangle_status[t] = TriangleStatus::OtherComponent;
            }
        }
    }
    Ok(Cleaned {
        positions: kept_positions,
        triangles: kept_triangles,
        to_input,
        from_input,
        vertex_status,
        triangle_status,
        components,
    })
}

/// Marks every triangle whose vertex set repeats an earlier (lower-index) triangle's.
/// Only triangles still `Kept` take part.
fn mark_duplicates(n: usize, triangles: &[[u32; 3]], status: &mut [TriangleStatus]) {
    let keys: Vec<[u32; 3]> = triangles
        .par_iter()
        .map(|t| {
            let mut k = *t;
            k.sort_unstable();
            k
        })
        .collect();
    // Grouped by lowest vertex, then sorted within each group: equal keys become
    // adjacent, in increasing triangle index.
    let (_, order) = group_by_key(triangles.len(), n, |t| keys[t][0]);
    let mut sorted: Vec<([u32; 3], u32)> = order.iter().map(|&t| (keys[t as usize], t)).collect();
    sorted
        .par_chunk_by_mut(|a, b| a.0[0] == b.0[0])
        .for_each(|group| group.sort_unstable());
    // Within each run of equal keys the first triangle still kept stays; the later kept
    // ones are duplicates of it.
    let mut run_key = None;
    let mut run_has_kept = false;
    for &(key, t) in &sorted {
        if run_key != Some(key) {
            run_key = Some(key);
            run_has_kept = false;
        }
        let t = t as usize;
        if status[t] == TriangleStatus::Kept {
            if run_has_kept {
                status[t] = TriangleStatus::Duplicate;
            }
            run_has_kept = true;
        }
    }
}
