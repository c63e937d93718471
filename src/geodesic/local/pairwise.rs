//! In-ball all-pairs distances: the ball's stencils copied into a small local mesh in
//! local ids, and `m` marches on it with an indexed 4-ary heap; the symmetrized result.

use super::*;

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
pub(super) struct LocalEdge {
    pub(super) to: u32,
    pub(super) len: f64,
}

/// A local stencil, with the Gram determinant and `|SO|^2` precomputed (the same
/// arithmetic as [`plane_wave`], so the values are identical).
#[derive(Clone, Copy, Debug)]
pub(super) struct LocalStencil {
    pub(super) target: u32,
    pub(super) other: u32,
    pub(super) g_ss: f64,
    pub(super) g_oo: f64,
    pub(super) g_so: f64,
    pub(super) det: f64,
    pub(super) qa: f64,
}

/// `slot`: [`UNSEEN`], [`DONE`], or the vertex's index in the heap.
#[derive(Clone, Copy, Debug)]
pub(super) struct LocalNode {
    pub(super) dist: f64,
    pub(super) slot: u32,
}

/// Children per node of the march heap: shallower than binary, same order.
pub(super) const ARITY: usize = 4;

impl LocalGeodesics {
    pub(super) fn pairwise_of(&self, fields: BallFields) -> BallDistances {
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
    pub(super) fn localize(&self, bws: &mut BallWorkspace, vertices: &[u32]) {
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
}

impl BallWorkspace {
    /// A march on the local ball mesh from local vertex `s`, writing every local
    /// vertex's distance into `out` (all are reached: the ball is connected through
    /// its own edges, since each vertex got its value from in-ball neighbours).
    ///
    /// Same acceptance order as a lazy-deletion heap on the same keys (a vertex's
    /// live key is always its current value's), so the same values, at one heap pop
    /// per vertex.
    pub(super) fn march_local(&mut self, s: u32, out: &mut [f64]) {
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
pub(super) fn heap_lower(nodes: &mut [LocalNode], heap: &mut Vec<u64>, v: u32, d: f64) {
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
pub(super) fn heap_pop(nodes: &mut [LocalNode], heap: &mut Vec<u64>) -> Option<u64> {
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
pub(super) fn symmetrize(p: &mut [f64], k: usize) {
    pub(super) const TILE: usize = 32;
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
}
