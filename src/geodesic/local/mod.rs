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

/// How many triangles the obtuse-corner unfolding may cross before it gives up (and the
/// corner keeps its real, guarded, triangle update). Kimmel & Sethian show a short strip
/// suffices for meshes without extreme angles; SCAPE and TOSCA need at most a few.
pub const MAX_UNFOLD: usize = 8;

/// One entry of a vertex's push list: when the owning vertex `s` is accepted and
/// `other` is already accepted, `target` may take the plane-wave value of the
/// (possibly unfolded) triangle `target, s, other`. The Gram entries are the squared
/// lengths and the dot product of the vectors from `target` to `s` and to `other`.
#[derive(Clone, Copy, Debug)]
struct Stencil {
    target: u32,
    other: u32,
    g_ss: f64,
    g_oo: f64,
    g_so: f64,
}

/// Compressed per-vertex lists.
#[derive(Clone, Debug)]
struct Csr<T> {
    offsets: Vec<u32>,
    items: Vec<T>,
}

impl<T> Default for Csr<T> {
    fn default() -> Self {
        Csr {
            offsets: Vec::new(),
            items: Vec::new(),
        }
    }
}

impl<T> Csr<T> {
    fn row(&self, v: usize) -> &[T] {
        &self.items[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
    fn from_pairs(n: usize, mut pairs: Vec<(u32, T)>) -> Csr<T> {
        // Stable by owner: the order within a list follows the triangle order, so
        // everything downstream is deterministic.
        pairs.sort_by_key(|p| p.0);
        let mut offsets = vec![0u32; n + 1];
        for p in &pairs {
            offsets[p.0 as usize + 1] += 1;
        }
        for v in 0..n {
            offsets[v + 1] += offsets[v];
        }
        Csr {
            offsets,
            items: pairs.into_iter().map(|p| p.1).collect(),
        }
    }
}

/// The plane-wave (Kimmel–Sethian) value at `C` from accepted values `d_s`, `d_o` at two
/// corners, in the Gram form; `INFINITY` when the characteristic through `C` does not
/// come through the opposite edge, or when the value would undercut `d_s` or `d_o`.
#[inline]
fn plane_wave(d_s: f64, d_o: f64, g_ss: f64, g_oo: f64, g_so: f64) -> f64 {
    // With E = [CS CO] and G = E^T E, the wave's gradient is n = E G^-1 (d - T 1) and
    // |n| = 1 gives a T 1^T adj(G) 1 ... quadratic (det G times the unit-norm condition).
    let det = g_ss * g_oo - g_so * g_so;
    let qa = g_ss + g_oo - 2.0 * g_so; // |SO|^2
    let qb = d_s * (g_oo - g_so) + d_o * (g_ss - g_so);
    let qc = g_oo * d_s * d_s - 2.0 * g_so * d_s * d_o + g_ss * d_o * d_o - det;
    let disc = qb * qb - qa * qc;
    if disc < 0.0 || qa <= 0.0 {
        return f64::INFINITY;
    }
    let t = (qb + disc.sqrt()) / qa;
    let (us, uo) = (t - d_s, t - d_o);
    // Upwind: -n = E adj(G) (T 1 - d) / det must lie in the cone of CS and CO.
    if us < 0.0 || uo < 0.0 || g_oo * us - g_so * uo < 0.0 || g_ss * uo - g_so * us < 0.0 {
        return f64::INFINITY;
    }
    t
}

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

/// A geodesic ball: the vertices within `radius` of `centre`, nearest first, with
/// their fast-marching distances from the centre.
#[derive(Clone, Debug, PartialEq)]
pub struct Ball {
    pub centre: u32,
    pub radius: f64,
    pub vertices: Vec<u32>,
    pub distances: Vec<f64>,
}

/// A ball with the geodesic distances between all pairs of its nodes: all its vertices,
/// or a well-spread subsample of them (see [`LocalGeodesics::ball_pairwise`]).
#[derive(Clone, Debug, PartialEq)]
pub struct BallDistances {
    pub ball: Ball,
    /// The nodes, as indices into `ball.vertices`: `0..m` when every vertex is a node,
    /// else the in-ball farthest point samples, centre first.
    pub nodes: Vec<u32>,
    /// Per node, the area it stands for: its lumped vertex area when every vertex is a
    /// node, else the summed areas of the ball vertices nearest to it (its in-ball
    /// geodesic Voronoi cell), so the areas always sum to the ball's area — the weights
    /// of an area-weighted LGA-BoF.
    pub node_areas: Vec<f64>,
    /// `k x k` row-major, `k = nodes.len()`, in `nodes` order; symmetric with zero
    /// diagonal: entry `(a, b)` is `(d_ab + d_ba) / 2` of the marches from the two
    /// nodes, each restricted to the ball.
    pub pairwise: Vec<f64>,
}

/// The marches inside a ball from its nodes (all its vertices, or a well-spread
/// subsample; see [`LocalGeodesics::ball_fields`]).
#[derive(Clone, Debug, PartialEq)]
pub struct BallFields {
    pub ball: Ball,
    /// The nodes, as indices into `ball.vertices`: `0..m` when every vertex is a node,
    /// else the in-ball farthest point samples, centre first.
    pub nodes: Vec<u32>,
    /// Per ball vertex, the index into `nodes` of its nearest node (its in-ball geodesic
    /// Voronoi cell; itself when every vertex is a node).
    pub owner: Vec<u32>,
    /// `k x m` row-major, `k = nodes.len()`, `m = ball.vertices.len()`: row `a` is the
    /// in-ball distance from node `a` to every ball vertex (not symmetrized).
    pub rows: Vec<f64>,
}

/// Scratch of the in-ball all-pairs computation: the ball as a small local mesh, in
/// flat local-id arrays, and an indexed heap for its marches.
#[derive(Clone, Debug, Default)]
pub struct BallWorkspace {
    local_of: Vec<u32>,
    stamp: Vec<u32>,
    gen: u32,
    /// Per local vertex `i`: `[first edge, first stencil pair, first single stencil]`;
    /// entry `i + 1` ends them.
    offsets: Vec<[u32; 3]>,
    edges: Vec<LocalEdge>,
    /// The two stencils of a triangle `s, x, y` (target `x` other `y`, and back): at most
    /// one of them can fire (exactly one of `x`, `y` accepted), so one test serves both.
    pairs: Vec<[LocalStencil; 2]>,
    /// Stencils without a partner (unfolded obtuse corners, triangles cut by the ball).
    stencils: Vec<LocalStencil>,
    /// Scratch of `localize`: one vertex's stencils before pairing.
    scratch: Vec<LocalStencil>,
    /// Per local vertex: tentative or final distance and heap slot.
    nodes: Vec<LocalNode>,
    /// Indexed 4-ary min-heap of `entry` keys (distance bits high, vertex low); each
    /// vertex at most once, its key lowered in place.
    heap: Vec<u64>,
}

/// A local edge: neighbour and length.
#[derive(Clone, Copy, Debug)]
struct LocalEdge {
    to: u32,
    len: f64,
}

/// A local stencil, with the Gram determinant and `|SO|^2` precomputed (the same
/// arithmetic as [`plane_wave`], so the values are identical).
#[derive(Clone, Copy, Debug)]
struct LocalStencil {
    target: u32,
    other: u32,
    g_ss: f64,
    g_oo: f64,
    g_so: f64,
    det: f64,
    qa: f64,
}

/// `slot`: [`UNSEEN`], [`DONE`], or the vertex's index in the heap.
#[derive(Clone, Copy, Debug)]
struct LocalNode {
    dist: f64,
    slot: u32,
}

const UNSEEN: u32 = u32::MAX;
const DONE: u32 = u32::MAX - 1;

/// Children per node of the march heap: shallower than binary, same order.
const ARITY: usize = 4;

impl LocalGeodesics {
    /// Builds the edge lists and stencils of `mesh`; `O(triangles)`, a few ms at 50k
    /// vertices.
    pub fn new(mesh: &Mesh) -> LocalGeodesics {
        let n = mesh.vertex_count();
        let p = mesh.positions();
        let tris = mesh.triangles();
        let edges = mesh.edges();
        let lengths = mesh.edge_lengths();

        let mut nb = Vec::with_capacity(2 * edges.len());
        for (e, &[i, j]) in edges.iter().enumerate() {
            nb.push((i, (j, lengths[e])));
            nb.push((j, (i, lengths[e])));
        }
        let neighbours = Csr::from_pairs(n, nb);

        // Edge -> incident triangles, for the unfolding.
        let tri_edges = mesh.triangle_edges();
        let mut et = Vec::with_capacity(3 * tris.len());
        for (t, es) in tri_edges.iter().enumerate() {
            for &e in es {
                et.push((e, t as u32));
            }
        }
        let edge_tris = Csr::from_pairs(edges.len(), et);

        let mut st = Vec::with_capacity(6 * tris.len());
        let (mut obtuse, mut unfolded) = (0, 0);
        for (t, tri) in tris.iter().enumerate() {
            for k in 0..3 {
                let (c, a, b) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
                let pc = p[c as usize];
                let ea = sub(p[a as usize], pc);
                let eb = sub(p[b as usize], pc);
                let (gaa, gbb, gab) = (dot(ea, ea), dot(eb, eb), dot(ea, eb));
                let mut push = |s: u32, o: u32, g_ss: f64, g_oo: f64, g_so: f64| {
                    st.push((
                        s,
                        Stencil {
                            target: c,
                            other: o,
                            g_ss,
                            g_oo,
                            g_so,
                        },
                    ));
                };
                if gab < 0.0 {
                    obtuse += 1;
                    if let Some((d, pd)) = unfold(p, tris, tri_edges, &edge_tris, t, k) {
                        unfolded += 1;
                        // 2-D frame of C: A on the x axis.
                        let la = gaa.sqrt();
                        let pa = [la, 0.0];
                        let cos = gab / (la * gbb.sqrt());
                        let lb = gbb.sqrt();
                        let pb = [lb * cos, lb * (1.0 - cos * cos).max(0.0).sqrt()];
                        let gdd = dot2(pd, pd);
                        let (gad, gdb) = (dot2(pa, pd), dot2(pd, pb));
                        push(a, d, gaa, gdd, gad);
                        push(d, a, gdd, gaa, gad);
                        push(d, b, gdd, gbb, gdb);
                        push(b, d, gbb, gdd, gdb);
                        continue;
                    }
                }
                push(a, b, gaa, gbb, gab);
                push(b, a, gbb, gaa, gab);
            }
        }
        let stencils = Csr::from_pairs(n, st);
        LocalGeodesics {
            n,
            neighbours,
            stencils,
            mass: mesh.operators().mass.clone(),
            obtuse_corners: obtuse,
            unfolded_corners: unfolded,
        }
    }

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

    /// The geodesic ball of `radius` around `centre`.
    pub fn ball(&self, ws: &mut Workspace, centre: u32, radius: f64) -> Result<Ball> {
        self.march(ws, &[(centre, 0.0)], radius)?;
        // Acceptance order follows f32-rounded keys; sort by the exact values.
        let mut pairs: Vec<(f64, u32)> = ws
            .accepted
            .iter()
            .map(|&v| (ws.dist[v as usize], v))
            .collect();
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let (distances, vertices) = pairs.into_iter().unzip();
        Ok(Ball {
            centre,
            radius,
            vertices,
            distances,
        })
    }

    /// The marches from the nodes of `ball` to all its vertices: every vertex is a node
    /// when `max_nodes` is `None` or at least the ball's size, else `max_nodes` of them
    /// are chosen by farthest point sampling inside the ball (centre first, each next
    /// the ball vertex farthest from the chosen ones, ties to the nearer-to-the-centre
    /// vertex).
    ///
    /// One march from each node, restricted to the ball (only triangles and unfolded
    /// strips whose vertices all lie in the ball take part), run on a local copy of the
    /// ball's stencils; the in-ball sampling reuses those marches, so it costs nothing
    /// extra. A shortest path that leaves the ball is not seen: a value is then an upper
    /// bound (rare for radii small against the curvature radius). Cost: `k` marches of
    /// `m` vertices, `O(k m)` memory.
    pub fn ball_fields(
        &self,
        bws: &mut BallWorkspace,
        ball: &Ball,
        max_nodes: Option<usize>,
    ) -> BallFields {
        let m = ball.vertices.len();
        self.localize(bws, &ball.vertices);
        let k = max_nodes.map_or(m, |k| k.clamp(1, m));
        let mut rows = vec![0.0; k * m];
        let (nodes, owner) = if k == m {
            for i in 0..m {
                bws.march_local(i as u32, &mut rows[i * m..(i + 1) * m]);
            }
            ((0..m as u32).collect(), (0..m as u32).collect())
        } else {
            let mut nodes = Vec::with_capacity(k);
            let mut near = vec![f64::INFINITY; m];
            let mut owner = vec![0u32; m];
            let mut chosen = vec![false; m];
            let mut next = 0u32;
            for a in 0..k {
                nodes.push(next);
                chosen[next as usize] = true;
                let row = &mut rows[a * m..(a + 1) * m];
                bws.march_local(next, row);
                let mut best: Option<(u32, f64)> = None;
                for j in 0..m {
                    if row[j] < near[j] {
                        near[j] = row[j];
                        owner[j] = a as u32;
                    }
                    if !chosen[j] && best.is_none_or(|(_, b)| near[j] > b) {
                        best = Some((j as u32, near[j]));
                    }
                }
                if let Some((j, _)) = best {
                    next = j;
                }
            }
            (nodes, owner)
        };
        BallFields {
            ball: ball.clone(),
            nodes,
            owner,
            rows,
        }
    }

    /// Distances between the nodes of `ball` (see [`LocalGeodesics::ball_fields`] for
    /// the nodes and the marches), each node weighted by its in-ball Voronoi area.
    /// Marches from `a` and from `b` differ slightly (first-order scheme), so the result
    /// is symmetrized as `(d_ab + d_ba) / 2`; the diagonal is 0.
    pub fn ball_pairwise(
        &self,
        bws: &mut BallWorkspace,
        ball: &Ball,
        max_nodes: Option<usize>,
    ) -> BallDistances {
        self.pairwise_of(self.ball_fields(bws, ball, max_nodes))
    }

    fn pairwise_of(&self, fields: BallFields) -> BallDistances {
        let BallFields {
            ball,
            nodes,
            owner,
            rows,
        } = fields;
        let (k, m) = (nodes.len(), ball.vertices.len());
        let mut node_areas = vec![0.0; k];
        for (j, &o) in owner.iter().enumerate() {
            node_areas[o as usize] += self.mass[ball.vertices[j] as usize];
        }
        // The node columns of the rows (all of them, in place, when every vertex is a
        // node), then (d_ab + d_ba) / 2 in place, tile by tile.
        let mut pairwise = if k == m {
            rows
        } else {
            let mut p = Vec::with_capacity(k * k);
            for row in rows.chunks_exact(m) {
                p.extend(nodes.iter().map(|&b| row[b as usize]));
            }
            p
        };
        symmetrize(&mut pairwise, k);
        BallDistances {
            ball,
            nodes,
            node_areas,
            pairwise,
        }
    }

    /// Copies the stencils and edges among `vertices` into `bws`, in local ids.
    fn localize(&self, bws: &mut BallWorkspace, vertices: &[u32]) {
        if bws.local_of.len() != self.n {
            bws.local_of = vec![0; self.n];
            bws.stamp = vec![0; self.n];
            bws.gen = 0;
        }
        bws.gen = bws.gen.wrapping_add(1);
        if bws.gen == 0 {
            bws.stamp.fill(0);
            bws.gen = 1;
        }
        for (l, &v) in vertices.iter().enumerate() {
            bws.local_of[v as usize] = l as u32;
            bws.stamp[v as usize] = bws.gen;
        }
        let (stamp, local_of, gen) = (&bws.stamp, &bws.local_of, bws.gen);
        let inside = |v: u32| stamp[v as usize] == gen;
        let local = |v: u32| local_of[v as usize];
        bws.offsets.clear();
        bws.edges.clear();
        bws.pairs.clear();
        bws.stencils.clear();
        bws.offsets.push([0, 0, 0]);
        for &v in vertices {
            for &(c, len) in self.neighbours.row(v as usize) {
                if inside(c) {
                    bws.edges.push(LocalEdge { to: local(c), len });
                }
            }
            bws.scratch.clear();
            for s in self.stencils.row(v as usize) {
                let qa = s.g_ss + s.g_oo - 2.0 * s.g_so;
                // qa <= 0: plane_wave always refuses.
                if inside(s.target) && inside(s.other) && qa > 0.0 {
                    bws.scratch.push(LocalStencil {
                        target: local(s.target),
                        other: local(s.other),
                        g_ss: s.g_ss,
                        g_oo: s.g_oo,
                        g_so: s.g_so,
                        det: s.g_ss * s.g_oo - s.g_so * s.g_so,
                        qa,
                    });
                }
            }
            // Pair `(x, y)` with `(y, x)`. The march takes the minimum of all candidate
            // values, so the order of the stencils does not change any result.
            let key = |s: &LocalStencil| (s.target.min(s.other), s.target.max(s.other));
            bws.scratch
                .sort_unstable_by_key(|s| (key(s), s.target, s.g_ss.to_bits()));
            let mut j = 0;
            while j < bws.scratch.len() {
                let a = bws.scratch[j];
                match bws.scratch.get(j + 1) {
                    Some(&b) if key(&b) == key(&a) && b.target == a.other => {
                        bws.pairs.push([a, b]);
                        j += 2;
                    }
                    _ => {
                        bws.stencils.push(a);
                        j += 1;
                    }
                }
            }
            bws.offsets.push([
                bws.edges.len() as u32,
                bws.pairs.len() as u32,
                bws.stencils.len() as u32,
            ]);
        }
    }

    /// The balls of `radius` around `centres` with their in-ball marches
    /// ([`LocalGeodesics::ball_fields`] with `max_nodes`), in parallel over balls, each
    /// passed to `f` as it is made (so the marches need not all be held at once); `f`'s
    /// results come back in `centres` order, and are the same whatever the thread
    /// count. `f` gets the ball's index and a reusable scratch of its own thread.
    pub fn map_ball_fields<T, S, F>(
        &self,
        centres: &[u32],
        radius: f64,
        max_nodes: Option<usize>,
        f: F,
    ) -> Result<Vec<T>>
    where
        T: Send,
        S: Default,
        F: Fn(usize, BallFields, &mut S) -> T + Sync,
    {
        for &c in centres {
            self.check_vertex(c)?;
        }
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(Error::InvalidArgument(format!(
                "ball radius {radius} is not finite and non-negative"
            )));
        }
        if max_nodes == Some(0) {
            return Err(Error::InvalidArgument(
                "max_nodes must be at least 1".into(),
            ));
        }
        centres
            .par_iter()
            .enumerate()
            .map_init(
                || (self.workspace(), BallWorkspace::default(), S::default()),
                |(ws, bws, scratch), (k, &c)| {
                    let ball = self.ball(ws, c, radius)?;
                    Ok(f(k, self.ball_fields(bws, &ball, max_nodes), scratch))
                },
            )
            .collect()
    }

    /// The balls of `radius` around `centres` with their in-ball pairwise distances
    /// ([`LocalGeodesics::ball_pairwise`] with `max_nodes`), as
    /// [`LocalGeodesics::map_ball_fields`] does.
    pub fn map_balls<T, F>(
        &self,
        centres: &[u32],
        radius: f64,
        max_nodes: Option<usize>,
        f: F,
    ) -> Result<Vec<T>>
    where
        T: Send,
        F: Fn(usize, BallDistances) -> T + Sync,
    {
        self.map_ball_fields(centres, radius, max_nodes, |k, fields, _: &mut ()| {
            f(k, self.pairwise_of(fields))
        })
    }

    /// [`LocalGeodesics::map_balls`] keeping every ball: `sum k^2` doubles of memory.
    pub fn balls_pairwise(
        &self,
        centres: &[u32],
        radius: f64,
        max_nodes: Option<usize>,
    ) -> Result<Vec<BallDistances>> {
        self.map_balls(centres, radius, max_nodes, |_, b| b)
    }
}

impl BallWorkspace {
    /// A march on the local ball mesh from local vertex `s`, writing every local
    /// vertex's distance into `out` (all are reached: the ball is connected through
    /// its own edges, since each vertex got its value from in-ball neighbours).
    ///
    /// Same acceptance order as a lazy-deletion heap on the same keys (a vertex's
    /// live key is always its current value's), so the same values, at one heap pop
    /// per vertex.
    fn march_local(&mut self, s: u32, out: &mut [f64]) {
        let m = out.len();
        self.nodes.clear();
        self.nodes.resize(
            m,
            LocalNode {
                dist: f64::INFINITY,
                slot: UNSEEN,
            },
        );
        self.heap.clear();
        self.nodes[s as usize].dist = 0.0;
        self.nodes[s as usize].slot = 0;
        self.heap.push(entry(0.0, s).0);
        let mut left = m;
        let (nodes, heap) = (&mut self.nodes, &mut self.heap);
        let (offsets, edges, pairs, stencils) =
            (&self.offsets, &self.edges, &self.pairs, &self.stencils);
        while let Some(key) = heap_pop(nodes, heap) {
            let i = key as u32 as usize;
            let node = &mut nodes[i];
            let d = node.dist;
            node.slot = DONE;
            left -= 1;
            if left == 0 {
                break;
            }
            let [e0, p0, s0] = offsets[i];
            let [e1, p1, s1] = offsets[i + 1];
            for e in &edges[e0 as usize..e1 as usize] {
                let nd = d + e.len;
                let c = &nodes[e.to as usize];
                if c.slot != DONE && nd < c.dist {
                    heap_lower(nodes, heap, e.to, nd);
                }
            }
            for pair in &pairs[p0 as usize..p1 as usize] {
                let x = nodes[pair[0].target as usize];
                let y = nodes[pair[1].target as usize];
                let (x_done, y_done) = (x.slot == DONE, y.slot == DONE);
                if x_done == y_done {
                    continue;
                }
                // The one not accepted is the target, the other the stencil's other.
                let (st, c, o) = if y_done {
                    (&pair[0], x, y)
                } else {
                    (&pair[1], y, x)
                };
                let nd = plane_wave_pre(d, o.dist, st);
                if nd < c.dist {
                    heap_lower(nodes, heap, st.target, nd);
                }
            }
            for st in &stencils[s0 as usize..s1 as usize] {
                let c = nodes[st.target as usize];
                let o = nodes[st.other as usize];
                // One branch, not two: the flags are unpredictable.
                if (c.slot == DONE) | (o.slot != DONE) {
                    continue;
                }
                let nd = plane_wave_pre(d, o.dist, st);
                if nd < c.dist {
                    heap_lower(nodes, heap, st.target, nd);
                }
            }
        }
        for (o, n) in out.iter_mut().zip(&self.nodes) {
            *o = n.dist;
        }
    }
}

/// Sets `v`'s tentative distance to `d` (lower than its current one) and moves it
/// up the heap, inserting it first when unseen.
#[inline]
fn heap_lower(nodes: &mut [LocalNode], heap: &mut Vec<u64>, v: u32, d: f64) {
    let key = entry(d, v).0;
    let node = &mut nodes[v as usize];
    node.dist = d;
    let mut pos = if node.slot == UNSEEN {
        heap.push(key);
        heap.len() - 1
    } else {
        node.slot as usize
    };
    while pos > 0 {
        let parent = (pos - 1) / ARITY;
        let pk = heap[parent];
        if pk <= key {
            break;
        }
        heap[pos] = pk;
        nodes[pk as u32 as usize].slot = pos as u32;
        pos = parent;
    }
    heap[pos] = key;
    nodes[v as usize].slot = pos as u32;
}

/// Removes and returns the smallest key.
#[inline]
fn heap_pop(nodes: &mut [LocalNode], heap: &mut Vec<u64>) -> Option<u64> {
    let top = *heap.first()?;
    let last = heap.pop()?;
    let len = heap.len();
    if len > 0 {
        let mut pos = 0;
        loop {
            let l = ARITY * pos + 1;
            if l >= len {
                break;
            }
            let kids = &heap[l..(l + ARITY).min(len)];
            let (mut c, mut ck) = (l, kids[0]);
            for (j, &k) in kids.iter().enumerate().skip(1) {
                if k < ck {
                    (c, ck) = (l + j, k);
                }
            }
            if ck >= last {
                break;
            }
            heap[pos] = ck;
            nodes[ck as u32 as usize].slot = pos as u32;
            pos = c;
        }
        heap[pos] = last;
        nodes[last as u32 as usize].slot = pos as u32;
    }
    Some(top)
}

/// `p` (`k x k`, row-major) to `(p_ab + p_ba) / 2` in both entries, zero diagonal, in
/// tiles so that the column side stays in cache.
fn symmetrize(p: &mut [f64], k: usize) {
    const TILE: usize = 32;
    for a0 in (0..k).step_by(TILE) {
        for b0 in (a0..k).step_by(TILE) {
            for a in a0..(a0 + TILE).min(k) {
                for b in b0.max(a + 1)..(b0 + TILE).min(k) {
                    let d = 0.5 * (p[a * k + b] + p[b * k + a]);
                    p[a * k + b] = d;
                    p[b * k + a] = d;
                }
            }
        }
    }
    for a in 0..k {
        p[a * k + a] = 0.0;
    }
}

/// [`plane_wave`] with the stencil's determinant and `|SO|^2 > 0` precomputed.
#[inline]
fn plane_wave_pre(d_s: f64, d_o: f64, st: &LocalStencil) -> f64 {
    let (g_ss, g_oo, g_so) = (st.g_ss, st.g_oo, st.g_so);
    let qb = d_s * (g_oo - g_so) + d_o * (g_ss - g_so);
    let qc = g_oo * d_s * d_s - 2.0 * g_so * d_s * d_o + g_ss * d_o * d_o - st.det;
    let disc = qb * qb - st.qa * qc;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    let t = (qb + disc.sqrt()) / st.qa;
    let (us, uo) = (t - d_s, t - d_o);
    if us < 0.0 || uo < 0.0 || g_oo * us - g_so * uo < 0.0 || g_ss * uo - g_so * us < 0.0 {
        return f64::INFINITY;
    }
    t
}

/// Unfolds the triangles beyond the edge opposite the obtuse corner `k` of triangle `t`
/// into the corner's plane (corner at the origin, the next corner on the +x axis) until
/// a vertex lands where it splits the corner into two acute angles. Returns that vertex
/// and its unfolded 2-D position.
fn unfold(
    p: &[[f64; 3]],
    tris: &[[u32; 3]],
    tri_edges: &[[u32; 3]],
    edge_tris: &Csr<u32>,
    t: usize,
    k: usize,
) -> Option<(u32, [f64; 2])> {
    let tri = tris[t];
    let (c, a, b) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
    let pc = p[c as usize];
    let ea = sub(p[a as usize], pc);
    let eb = sub(p[b as usize], pc);
    let la = norm(ea);
    let lb = norm(eb);
    let cos = dot(ea, eb) / (la * lb);
    let pa = [la, 0.0];
    let pb = [lb * cos, lb * (1.0 - cos * cos).max(0.0).sqrt()];
    // The window: the edge (P, Q) the sector crosses, P on A's side; `opp` is the
    // vertex of the current triangle off the window.
    let (mut vp, mut vq, mut xp, mut xq) = (a, b, pa, pb);
    let (mut cur, mut opp) = (t, c);
    for _ in 0..MAX_UNFOLD {
        let corner = tris[cur].iter().position(|&v| v == opp)?;
        let e = tri_edges[cur][corner] as usize;
        let across = edge_tris.row(e);
        if across.len() != 2 {
            return None; // boundary or non-manifold edge
        }
        let next = if across[0] as usize == cur {
            across[1]
        } else {
            across[0]
        } as usize;
        let r = *tris[next].iter().find(|&&v| v != vp && v != vq)?;
        if r == c || r == a || r == b {
            return None;
        }
        let lp = norm(sub(p[r as usize], p[vp as usize]));
        let lq = norm(sub(p[r as usize], p[vq as usize]));
        let u = [xq[0] - xp[0], xq[1] - xp[1]];
        let lpq = (u[0] * u[0] + u[1] * u[1]).sqrt();
        if lpq <= 0.0 {
            return None;
        }
        let u = [u[0] / lpq, u[1] / lpq];
        let mut nrm = [-u[1], u[0]];
        if nrm[0] * xp[0] + nrm[1] * xp[1] < 0.0 {
            nrm = [-nrm[0], -nrm[1]]; // away from C
        }
        let x = (lp * lp - lq * lq + lpq * lpq) / (2.0 * lpq);
        let h = (lp * lp - x * x).max(0.0).sqrt();
        let xr = [xp[0] + x * u[0] + h * nrm[0], xp[1] + x * u[1] + h * nrm[1]];
        let (on_a, on_b) = (dot2(xr, pa) >= 0.0, dot2(xr, pb) >= 0.0);
        match (on_a, on_b) {
            (true, true) => return Some((r, xr)),
            (true, false) => {
                // Beyond B's perpendicular: still on A's side of the acute sector.
                opp = vp;
                vp = r;
                xp = xr;
            }
            (false, true) => {
                opp = vq;
                vq = r;
                xq = xr;
            }
            (false, false) => return None,
        }
        cur = next;
    }
    None
}

#[inline]
fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
#[inline]
fn dot2(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lazy-deletion march of the first version, on the ball's stencils in global
    /// ids: the indexed-heap march must give the same values, bit for bit.
    fn reference_rows(geo: &LocalGeodesics, vertices: &[u32]) -> Vec<f64> {
        let m = vertices.len();
        let local: std::collections::HashMap<u32, u32> = vertices
            .iter()
            .enumerate()
            .map(|(l, &v)| (v, l as u32))
            .collect();
        let mut rows = vec![0.0; m * m];
        for s in 0..m {
            let mut dist = vec![f64::INFINITY; m];
            let mut done = vec![false; m];
            let mut heap = BinaryHeap::new();
            dist[s] = 0.0;
            heap.push(entry(0.0, s as u32));
            while let Some(e) = heap.pop() {
                let i = entry_vertex(e) as usize;
                if done[i] {
                    continue;
                }
                let d = dist[i];
                done[i] = true;
                for &(c, len) in geo.neighbours.row(vertices[i] as usize) {
                    if let Some(&c) = local.get(&c) {
                        let nd = d + len;
                        if !done[c as usize] && nd < dist[c as usize] {
                            dist[c as usize] = nd;
                            heap.push(entry(nd, c));
                        }
                    }
                }
                for st in geo.stencils.row(vertices[i] as usize) {
                    let (Some(&c), Some(&o)) = (local.get(&st.target), local.get(&st.other)) else {
                        continue;
                    };
                    if done[c as usize] || !done[o as usize] {
                        continue;
                    }
                    let nd = plane_wave(d, dist[o as usize], st.g_ss, st.g_oo, st.g_so);
                    if nd < dist[c as usize] {
                        dist[c as usize] = nd;
                        heap.push(entry(nd, c));
                    }
                }
            }
            rows[s * m..(s + 1) * m].copy_from_slice(&dist);
        }
        rows
    }

    #[test]
    fn indexed_heap_march_matches_the_lazy_one() {
        for (p, t) in [
            crate::shapes::icosphere(3),
            crate::shapes::torus(1.0, 0.4, 24, 12),
        ] {
            let mesh = Mesh::new(&p, &t).unwrap();
            let geo = LocalGeodesics::new(&mesh);
            let mut ws = geo.workspace();
            let mut bws = BallWorkspace::default();
            for centre in [0u32, 17, 101] {
                let ball = geo.ball(&mut ws, centre, 0.9).unwrap();
                let m = ball.vertices.len();
                let want = reference_rows(&geo, &ball.vertices);
                geo.localize(&mut bws, &ball.vertices);
                let mut got = vec![0.0; m * m];
                for s in 0..m {
                    bws.march_local(s as u32, &mut got[s * m..(s + 1) * m]);
                }
                assert!(m > 20);
                assert!(
                    got.iter()
                        .zip(&want)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "ball of {m} at {centre}"
                );
            }
        }
    }

    #[test]
    fn plane_wave_is_exact_for_a_plane_wave() {
        // C at origin, S = (1, 0), O = (0.3, 1); wave direction n = (cos a, sin a) with
        // the characteristic coming from the SO side.
        let (s, o) = ([1.0, 0.0], [0.3, 1.0]);
        let a: f64 = 0.2 + std::f64::consts::PI;
        let n = [a.cos(), a.sin()];
        let t0 = 5.0;
        let ds = t0 + n[0] * s[0] + n[1] * s[1];
        let d_o = t0 + n[0] * o[0] + n[1] * o[1];
        let t = plane_wave(ds, d_o, dot2(s, s), dot2(o, o), dot2(s, o));
        assert!((t - t0).abs() < 1e-12, "{t} vs {t0}");
    }
}
