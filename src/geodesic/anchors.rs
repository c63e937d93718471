//! Anchor marches: the geodesic distances that many overlapping balls need, computed
//! once. A farthest point sampling of the mesh gives anchors (with their geodesic
//! Voronoi cells); each anchor near one of the balls is marched once, truncated at the
//! farthest any ball containing part of its cell can reach. A ball then reads, from
//! the marches of the anchors whose cells meet it, the distance from every anchor cell
//! to every ball vertex — without a march of its own per node.
//!
//! Why: 400 balls of radius `0.08 D` overlap about 16 times over, so marching nodes per
//! ball repeats each anchor's march for every ball that contains it. Marching each
//! anchor once, to radius `2 r + rho` (`rho` the anchors' covering radius: a vertex `j`
//! of a ball around `p` has its anchor within `rho`, so every vertex `i` of that ball
//! is within `2 r + rho` of it), costs about 4x less on SCAPE at the same node density.
//! Distances are the surface's own (the marches are not restricted to the ball).

use rayon::prelude::*;

use super::local::LocalGeodesics;
use super::sampling::{farthest_point_sampling, Fps, FpsOptions};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// A slot value for anchors that were not marched.
const NOT_MARCHED: u32 = u32::MAX;

/// The anchors of a mesh and the truncated marches of those near given balls.
#[derive(Clone, Debug)]
pub struct AnchorMarches {
    /// The anchors (`fps.samples`), each vertex's nearest anchor (`fps.owner`) and the
    /// covering radius.
    pub fps: Fps,
    /// The truncation radius of every march.
    pub reach: f64,
    /// Per anchor: its row in `offsets`, or [`NOT_MARCHED`].
    slot: Vec<u32>,
    offsets: Vec<usize>,
    /// (vertex, distance) of each march, in acceptance order.
    entries: Vec<(u32, f32)>,
}

impl AnchorMarches {
    /// `anchors` anchors by farthest point sampling (seed 0), and the marches of those
    /// whose cells meet a ball of `radius` around one of `centres`. Parallel over
    /// anchors; the same result whatever the thread count.
    pub fn new(mesh: &Mesh, anchors: usize, centres: &[u32], radius: f64) -> Result<AnchorMarches> {
        let n = mesh.vertex_count();
        if anchors == 0 || anchors > n {
            return Err(Error::InvalidArgument(format!(
                "{anchors} anchors for a mesh of {n} vertices"
            )));
        }
        check_radius(radius)?;
        let fps = farthest_point_sampling(
            mesh,
            mesh.local_geodesics(),
            &FpsOptions {
                samples: anchors,
                seed: 0,
                fields: false,
            },
        )?;
        let needed = needed(mesh, &fps, centres, radius)?;
        march_set(mesh, fps, &needed, radius)
    }

    /// These marches if they serve balls of `radius` around `centres`, else marches of
    /// the same anchors that serve both the old balls and the new.
    pub fn extended(
        self: &std::sync::Arc<Self>,
        mesh: &Mesh,
        centres: &[u32],
        radius: f64,
    ) -> Result<std::sync::Arc<AnchorMarches>> {
        check_radius(radius)?;
        let mut want = needed(mesh, &self.fps, centres, radius)?;
        if want.iter().all(|&a| self.slot[a as usize] != NOT_MARCHED) {
            return Ok(self.clone());
        }
        want.extend((0..self.slot.len() as u32).filter(|&a| self.slot[a as usize] != NOT_MARCHED));
        want.sort_unstable();
        want.dedup();
        Ok(std::sync::Arc::new(march_set(
            mesh,
            self.fps.clone(),
            &want,
            radius,
        )?))
    }

    /// The march of anchor `a` (an index into `fps.samples`): (vertex, distance) of
    /// every vertex within `reach`, nearest first (up to the `f32` rounding of the
    /// distances), and where it starts in [`AnchorMarches::entries`]; `None` if it was
    /// not marched.
    pub fn march_of(&self, a: u32) -> Option<(&[(u32, f32)], usize)> {
        let row = *self.slot.get(a as usize)?;
        if row == NOT_MARCHED {
            return None;
        }
        let (start, end) = (self.offsets[row as usize], self.offsets[row as usize + 1]);
        Some((&self.entries[start..end], start))
    }

    /// Every march's values, one march after another.
    pub fn entries(&self) -> &[(u32, f32)] {
        &self.entries
    }

    /// How many anchors were marched, and the values they hold in all.
    pub fn marched(&self) -> (usize, usize) {
        (self.offsets.len() - 1, self.entries.len())
    }
}

fn check_radius(radius: f64) -> Result<()> {
    if radius.is_finite() && radius >= 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidArgument(format!(
            "ball radius {radius} is not finite and non-negative"
        )))
    }
}

/// The anchors (ascending) whose cells meet a ball of `radius` around one of
/// `centres`: they lie within `radius + rho` of its centre.
fn needed(mesh: &Mesh, fps: &Fps, centres: &[u32], radius: f64) -> Result<Vec<u32>> {
    let mut hit = vec![false; fps.samples.len()];
    if !centres.is_empty() {
        let geo = mesh.local_geodesics();
        let mut ws = geo.workspace();
        let sources: Vec<(u32, f64)> = centres.iter().map(|&c| (c, 0.0)).collect();
        geo.march(&mut ws, &sources, radius + fps.covering_radius)?;
        for &v in ws.accepted() {
            hit[fps.owner[v as usize] as usize] = true;
        }
    }
    Ok((0..hit.len() as u32).filter(|&a| hit[a as usize]).collect())
}

/// The marches of anchors `set` (ascending) for balls of `radius`.
fn march_set(mesh: &Mesh, fps: Fps, set: &[u32], radius: f64) -> Result<AnchorMarches> {
    // Each march holds at most every vertex (the exact sum, `nodes_per_ball = None`,
    // marches every vertex): refuse what cannot be had before any march, as a status.
    let n = mesh.vertex_count();
    let bound = (set.len() as u128) * (n as u128) * std::mem::size_of::<(u32, f32)>() as u128;
    if !crate::error::can_allocate(bound) {
        return Err(Error::TooLarge(format!(
            "the marches of {} anchors over a mesh of {n} vertices may hold {:.1} GB, which \
             cannot be allocated; use fewer anchors per ball",
            set.len(),
            bound as f64 / 1e9
        )));
    }
    let geo = mesh.local_geodesics();
    let mut slot = vec![NOT_MARCHED; fps.samples.len()];
    for (row, &a) in set.iter().enumerate() {
        slot[a as usize] = row as u32;
    }
    // A little slack over 2 r + rho: first-order marches from two ends disagree by
    // a fraction of an edge.
    let reach = (2.0 * radius + fps.covering_radius) * 1.02 + mesh.mean_edge_length();
    let marches: Vec<Vec<(u32, f32)>> = set
        .par_iter()
        .map_init(
            || geo.workspace(),
            |ws, &a| march(geo, ws, fps.samples[a as usize], reach),
        )
        .collect::<Result<_>>()?;
    let mut offsets = Vec::with_capacity(set.len() + 1);
    offsets.push(0);
    let mut entries = Vec::with_capacity(marches.iter().map(Vec::len).sum());
    for m in marches {
        entries.extend_from_slice(&m);
        offsets.push(entries.len());
    }
    Ok(AnchorMarches {
        fps,
        reach,
        slot,
        offsets,
        entries,
    })
}

fn march(
    geo: &LocalGeodesics,
    ws: &mut super::local::Workspace,
    source: u32,
    reach: f64,
) -> Result<Vec<(u32, f32)>> {
    geo.march(ws, &[(source, 0.0)], reach)?;
    Ok(ws
        .accepted()
        .iter()
        .map(|&v| (v, ws.distance(v) as f32))
        .collect())
}
