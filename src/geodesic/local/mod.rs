//! Fast marching on triangle meshes: accurate geodesic fields from vertices, truncated
//! at a radius when only a neighbourhood is wanted, geodesic balls, and the distances
//! between all pairs of vertices of a ball (the costly part of LGA-BoF).
//!
//! # The scheme
//!
//! Kimmel & Sethian's first-order update (PNAS 1998): a vertex `C` of a triangle whose
//! other corners `A`, `B` are accepted takes the value at `C` of the plane wave that has
//! the values `d_A`, `d_B` at `A`, `B`, when that wave's characteristic through `C`
//! crosses the edge `AB` (upwind condition); otherwise, and always along edges, the
//! Dijkstra update `d_A + |AC|`. The update is written in the triangle's Gram matrix
//! (`|CA|^2`, `|CB|^2`, `CA.CB`), so a triangle unfolded into a plane is handled exactly
//! like a real one.
//!
//! **Obtuse corners are unfolded** (Kimmel & Sethian's fix): at a corner `C` whose
//! angle exceeds 90 degrees, the triangles beyond the opposite edge are unfolded into
//! `C`'s plane, up to [`MAX_UNFOLD`] of them, until a vertex `D` lands in the sector
//! where both `ACD` and `DCB` are acute; the two virtual triangles replace `ACB`. Where
//! the unfolding stops first (boundary, non-manifold edge, too many steps) the real
//! triangle is kept, and its update is accepted only when it does not undercut the
//! values it came from (so the march stays monotone); otherwise `C` gets the Dijkstra
//! edge updates there. All of this is precomputed once per mesh in [`LocalGeodesics`]
//! as per-vertex "push lists": what to update when a vertex is accepted.
//!
//! No update undercuts the accepted values it came from (the upwind test requires
//! `T >= d_A, d_B`), so the march is monotone and a march truncated at a radius accepts
//! exactly the vertices of the untruncated one that lie within it, with the same values.
//!
//! # Cost
//!
//! One march visits each reached vertex once, with about 6 edge and 12 stencil entries;
//! a reusable [`Workspace`] makes a truncated march cost what it reaches, not `O(n)`
//! (generation stamps, no clearing). In-ball all-pairs distances ([`LocalGeodesics::ball_pairwise`])
//! copy the ball's stencils into a small local mesh first (flat arrays in local ids,
//! the two stencils of a triangle paired so one test serves both, determinant and
//! `|SO|^2` precomputed), so the `m` marches of an `m`-vertex ball run in cache on
//! `m`-sized arrays, with an indexed 4-ary heap (decrease-key: one pop per vertex).
//! Same values, bit for bit, as a lazy-deletion march on the same keys.
//!
//! The in-ball all-pairs cost is inherent to its definition (the distances restricted to
//! the ball, method.md section 3): `m` marches of `m` vertices per ball, 134 M vertex
//! acceptances for the 400 balls of r = 0.08 D on a 12.5k-vertex SCAPE shape, about
//! 150 ns each on one core. `max_nodes` (`k` marches of `m`) is the lever for speed.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::mesh::Mesh;

mod ball;
mod pairwise;
mod stencil;

pub use ball::Ball;
pub use ball::BallDistances;
pub use ball::BallFields;
pub use pairwise::BallWorkspace;
use pairwise::*;
use stencil::*;

/// How many triangles the obtuse-corner unfolding may cross before it gives up (and the
/// corner keeps its real, guarded, triangle update). Kimmel & Sethian show a short strip
/// suffices for meshes without extreme angles; SCAPE and TOSCA need at most a few.
pub const MAX_UNFOLD: usize = 8;

/// A heap entry: the distance rounded to `f32` in the high half, the vertex in the low
/// half, so one integer compare orders the heap (non-negative floats order like their
/// bits; rounding is monotone, and ties go to the lower vertex id, so the march is
/// deterministic). The exact `f64` value stays in the distance array: with lazy
/// deletion the first entry popped for a vertex is its smallest, i.e. its current value.
type Entry = Reverse<u64>;

#[inline]
fn entry(d: f64, v: u32) -> Entry {
    Reverse(((d as f32).to_bits() as u64) << 32 | v as u64)
}

#[inline]
fn entry_vertex(e: Entry) -> u32 {
    e.0 as u32
}

/// Geodesic machinery of one mesh, built once: the edge lists and the fast-marching
/// stencils (obtuse corners unfolded). Immutable, `Send + Sync`; each thread brings its
/// own [`Workspace`].
#[derive(Clone, Debug)]
pub struct LocalGeodesics {
    n: usize,
    /// Per vertex: (neighbour, edge length).
    neighbours: Csr<(u32, f64)>,
    /// Per vertex: the stencils to evaluate when it is accepted.
    stencils: Csr<Stencil>,
    /// Lumped vertex areas, for the node weights of balls.
    mass: Vec<f64>,
    /// Obtuse corners met / of them unfolded, for reports.
    obtuse_corners: usize,
    unfolded_corners: usize,
}

/// Per-thread scratch of a march. Create one per thread with
/// [`LocalGeodesics::workspace`] and reuse it: a march clears nothing, it bumps a
/// generation counter, so its cost is what it reaches.
#[derive(Clone, Debug)]
pub struct Workspace {
    dist: Vec<f64>,
    /// `seen[v] == gen`: `dist[v]` is a tentative or final value of this march.
    seen: Vec<u32>,
    /// `done[v] == gen`: `v` was accepted in this march.
    done: Vec<u32>,
    gen: u32,
    heap: BinaryHeap<Entry>,
    /// Accepted vertices of the last march, in acceptance (non-decreasing distance) order.
    accepted: Vec<u32>,
}

impl Workspace {
    fn new(n: usize) -> Workspace {
        Workspace {
            dist: vec![f64::INFINITY; n],
            seen: vec![0; n],
            done: vec![0; n],
            gen: 0,
            heap: BinaryHeap::new(),
            accepted: Vec::new(),
        }
    }

    fn begin(&mut self) {
        self.gen = self.gen.wrapping_add(1);
        if self.gen == 0 {
            // After 2^32 marches: one real clear, so stale stamps cannot match.
            self.seen.fill(0);
            self.done.fill(0);
            self.gen = 1;
        }
        self.heap.clear();
        self.accepted.clear();
    }

    /// The vertices the last march accepted, in acceptance order: nearest first up to
    /// the `f32` rounding of the heap's keys.
    pub fn accepted(&self) -> &[u32] {
        &self.accepted
    }

    /// The last march's distance at `v`: `INFINITY` where it did not reach.
    pub fn distance(&self, v: u32) -> f64 {
        if self.done[v as usize] == self.gen {
            self.dist[v as usize]
        } else {
            f64::INFINITY
        }
    }

    #[inline]
    fn relax(&mut self, v: u32, d: f64) {
        let i = v as usize;
        if self.seen[i] != self.gen || d < self.dist[i] {
            self.seen[i] = self.gen;
            self.dist[i] = d;
            self.heap.push(entry(d, v));
        }
    }
}

const UNSEEN: u32 = u32::MAX;
const DONE: u32 = u32::MAX - 1;

impl LocalGeodesics {
    /// The mesh's vertex count.
    pub fn vertex_count(&self) -> usize {
        self.n
    }

    /// (obtuse corners, of which unfolded): how much of the mesh needed the fix.
    pub fn obtuse_corner_counts(&self) -> (usize, usize) {
        (self.obtuse_corners, self.unfolded_corners)
    }

    /// A fresh workspace for this mesh (`O(n)` once; reuse it).
    pub fn workspace(&self) -> Workspace {
        Workspace::new(self.n)
    }

    fn check_vertex(&self, v: u32) -> Result<()> {
        if (v as usize) < self.n {
            Ok(())
        } else {
            Err(Error::InvalidArgument(format!(
                "vertex {v} is out of range (the mesh has {} vertices)",
                self.n
            )))
        }
    }

    /// Marches from `sources` (vertex, initial distance) and accepts every vertex whose
    /// distance is at most `radius` (`f64::INFINITY`: the whole mesh). Results stay in
    /// `ws` ([`Workspace::accepted`], [`Workspace::distance`]) until its next march.
    pub fn march(&self, ws: &mut Workspace, sources: &[(u32, f64)], radius: f64) -> Result<()> {
        if sources.is_empty() {
            return Err(Error::InvalidArgument("no source vertex".into()));
        }
        if radius.is_nan() || radius < 0.0 {
            return Err(Error::InvalidArgument(format!(
                "radius {radius} is not a non-negative number"
            )));
        }
        for &(v, d) in sources {
            self.check_vertex(v)?;
            if !(d.is_finite() && d >= 0.0) {
                return Err(Error::InvalidArgument(format!(
                    "initial distance {d} at source {v} is not finite and non-negative"
                )));
            }
        }
        if ws.dist.len() != self.n {
            *ws = self.workspace();
        }
        ws.begin();
        for &(v, d) in sources {
            ws.relax(v, d);
        }
        self.run(ws, radius, |_, _| true);
        Ok(())
    }

    /// The core loop. `admit(v, d)` may refuse a tentative value (pruned marches).
    #[inline]
    fn run(&self, ws: &mut Workspace, radius: f64, mut admit: impl FnMut(u32, f64) -> bool) {
        while let Some(e) = ws.heap.pop() {
            let v = entry_vertex(e);
            let i = v as usize;
            if ws.done[i] == ws.gen {
                continue; // stale entry
            }
            let d = ws.dist[i];
            if d > radius {
                // Keys are rounded: stop only once every key left exceeds the radius.
                if (d as f32) > (radius as f32) {
                    break;
                }
                continue;
            }
            ws.done[i] = ws.gen;
            ws.accepted.push(v);
            for &(c, len) in self.neighbours.row(i) {
                if ws.done[c as usize] != ws.gen {
                    let nd = d + len;
                    if admit(c, nd) {
                        ws.relax(c, nd);
                    }
                }
            }
            for s in self.stencils.row(i) {
                let (c, o) = (s.target as usize, s.other as usize);
                if ws.done[c] == ws.gen || ws.done[o] != ws.gen {
                    continue;
                }
                let nd = plane_wave(d, ws.dist[o], s.g_ss, s.g_oo, s.g_so);
                if nd.is_finite() && admit(s.target, nd) {
                    ws.relax(s.target, nd);
                }
            }
        }
    }

    /// Full field from `sources` (all at distance 0) into `out` (length `n`).
    pub fn distances_into(
        &self,
        ws: &mut Workspace,
        sources: &[u32],
        out: &mut [f64],
    ) -> Result<()> {
        if out.len() != self.n {
            return Err(Error::InvalidArgument(format!(
                "output holds {} values, the mesh has {} vertices",
                out.len(),
                self.n
            )));
        }
        let src: Vec<(u32, f64)> = sources.iter().map(|&v| (v, 0.0)).collect();
        self.march(ws, &src, f64::INFINITY)?;
        for (v, o) in out.iter_mut().enumerate() {
            *o = ws.distance(v as u32);
        }
        Ok(())
    }

    /// Full field from `sources` (all at distance 0), allocating a workspace.
    pub fn distances(&self, sources: &[u32]) -> Result<Vec<f64>> {
        let mut out = vec![0.0; self.n];
        self.distances_into(&mut self.workspace(), sources, &mut out)?;
        Ok(out)
    }

    /// FPS's pruned march: from `source`, only where it beats `min_dist`; where it does,
    /// `min_dist` and `owner` (set to `id`) are updated. Costs the size of the new
    /// Voronoi cell, not `n`.
    pub(crate) fn march_pruned(
        &self,
        ws: &mut Workspace,
        source: u32,
        min_dist: &mut [f64],
        owner: &mut [u32],
        id: u32,
    ) {
        ws.begin();
        ws.relax(source, 0.0);
        self.run(ws, f64::INFINITY, |c, d| d < min_dist[c as usize]);
        for &v in &ws.accepted {
            let d = ws.dist[v as usize];
            if d < min_dist[v as usize] {
                min_dist[v as usize] = d;
                owner[v as usize] = id;
            }
        }
    }
}
