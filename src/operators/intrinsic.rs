//! The intrinsic Delaunay Laplacian of Sharp and Crane ("A Laplacian for Nonmanifold
//! Triangle Meshes", SGP 2020), the operator of the `robust-laplacian` package:
//!
//! 1. **Intrinsic lengths**: the mesh's edge lengths, **mollified** (every length
//!    raised by the least `delta` that gives each triangle the strict triangle
//!    inequality by `eps = MOLLIFY_FACTOR x` the mean edge length; `delta` is 0 on a
//!    mesh without near-degenerate triangles).
//! 2. **The tufted cover** (their §4): two copies of every triangle, one per side (the
//!    second with the opposite orientation); around each edge the faces are ordered
//!    by their angle about it and each wedge between two consecutive faces glues the
//!    side of one that faces it to the side of the next that faces it. Every edge of
//!    the cover then has exactly two sides (a boundary edge glues a face's two copies;
//!    a manifold edge gives two copies of the mesh; an edge of `k > 2` faces gives `k`
//!    edges of the cover), and the gluing traverses each edge both ways, so the cover
//!    is an oriented closed surface, whatever the input's orientation.
//! 3. **Delaunay flips** on the cover: an edge whose cotangent weight
//!    `(cot alpha + cot beta) / 2` (its two opposite angles, from the lengths by the law
//!    of cosines) is below `-DELAUNAY_EPS` is replaced by the other diagonal of its
//!    two triangles (laid out in the plane), until none is, within a bounded number of
//!    flips.
//! 4. **Operators**: the cotangent stiffness and the lumped (barycentric) mass of the
//!    cover's triangulation, halved (the cover counts every face twice), on the mesh's
//!    vertices: the cover has the mesh's vertex set, its edges join the same vertices
//!    or new pairs (weights of edges between one pair summed, a loop edge adds
//!    nothing).
//!
//! Everything here is serial, so the result is the same bits on any thread count.

use std::collections::VecDeque;

use crate::error::{Error, Result};
use crate::mesh::geometry::{cross, dot, norm, sub};
use crate::mesh::Mesh;

/// Mollification, relative to the mean edge length (`robust-laplacian`'s default
/// `mollify_factor`).
pub const MOLLIFY_FACTOR: f64 = 1e-5;

/// An edge is flipped when its cotangent weight is below `-DELAUNAY_EPS` (the
/// tolerance of geometry-central's `flipToDelaunay`, which `robust-laplacian` uses),
/// so the weights of the result are at least `-DELAUNAY_EPS`.
pub const DELAUNAY_EPS: f64 = 1e-6;

/// Flips allowed per edge of the cover before the flip loop gives up.
const FLIPS_PER_EDGE: usize = 100;

/// A triangulation glued along its edges: triangle `t` is halfedges `3t..3t + 3`,
/// halfedge `h` runs from `tail[h]` to the tail of the next one of its triangle, has
/// length `len[h]` and is glued to `twin[h]`, which runs the other way. `edge[h]`
/// names the edge (stable across flips, for the work queue).
#[derive(Clone, Debug)]
pub(crate) struct Triangulation {
    pub(crate) tail: Vec<u32>,
    pub(crate) twin: Vec<u32>,
    pub(crate) len: Vec<f64>,
    edge: Vec<u32>,
}

#[inline]
fn next(h: usize) -> usize {
    h - h % 3 + (h % 3 + 1) % 3
}

#[inline]
fn prev(h: usize) -> usize {
    h - h % 3 + (h % 3 + 2) % 3
}

/// The area of a triangle of sides `a`, `b`, `c` (Heron's formula in Kahan's stable
/// form: the sides sorted, the factors grouped so none cancels); 0 when the sides
/// break the triangle inequality.
pub(crate) fn area(a: f64, b: f64, c: f64) -> f64 {
    let mut s = [a, b, c];
    s.sort_by(|x, y| y.total_cmp(x));
    let [a, b, c] = s;
    let p = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
    0.25 * p.max(0.0).sqrt()
}

impl Triangulation {
    /// The cotangent of the corner opposite halfedge `h`, by the law of cosines.
    pub(crate) fn cot_opposite(&self, h: usize) -> f64 {
        let (a, b, c) = (self.len[h], self.len[next(h)], self.len[prev(h)]);
        (b * b + c * c - a * a) / (4.0 * area(a, b, c)).max(f64::MIN_POSITIVE)
    }

    /// The cotangent weight of `h`'s edge: half the sum of its two opposite cotangents.
    pub(crate) fn weight(&self, h: usize) -> f64 {
        0.5 * (self.cot_opposite(h) + self.cot_opposite(self.twin[h] as usize))
    }

    /// The area of triangle `t`.
    pub(crate) fn triangle_area(&self, t: usize) -> f64 {
        area(self.len[3 * t], self.len[3 * t + 1], self.len[3 * t + 2])
    }

    pub(crate) fn triangle_count(&self) -> usize {
        self.tail.len() / 3
    }

    /// The tufted cover of `mesh` with its mollified edge lengths (module doc, steps 1
    /// and 2).
    pub(crate) fn tufted_cover(mesh: &Mesh, mollify_factor: f64) -> Triangulation {
        let positions = mesh.positions();
        let triangles = mesh.triangles();
        let lengths = mollified_lengths(mesh, mollify_factor);
        let nh = 6 * triangles.len();
        let mut tail = vec![0u32; nh];
        let mut len = vec![0.0; nh];
        let mut edge = vec![u32::MAX; nh];
        // Face f's front copy is triangle 2f = (v0, v1, v2), its back copy 2f + 1 =
        // (v0, v2, v1). The edge opposite corner c lies on the front copy's halfedge
        // (c + 1) % 3 (v[c+1] -> v[c+2]) and the back copy's halfedge BACK[c]
        // (v[c+2] -> v[c+1]).
        const BACK: [usize; 3] = [1, 0, 2];
        for (f, (t, opposite)) in triangles.iter().zip(mesh.triangle_edges()).enumerate() {
            let back = [t[0], t[2], t[1]];
            for c in 0..3 {
                tail[6 * f + c] = t[c];
                tail[6 * f + 3 + c] = back[c];
                let l = lengths[opposite[c] as usize];
                len[6 * f + (c + 1) % 3] = l;
                len[6 * f + 3 + BACK[c]] = l;
            }
        }
        // The faces around each edge, as (face, corner opposite the edge).
        let edges = mesh.edges();
        let mut start = vec![0usize; edges.len() + 1];
        for opposite in mesh.triangle_edges() {
            for &e in opposite {
                start[e as usize + 1] += 1;
            }
        }
        for e in 0..edges.len() {
            start[e + 1] += start[e];
        }
        let mut fill = start[..edges.len()].to_vec();
        let mut around = vec![(0u32, 0u8); start[edges.len()]];
        for (f, opposite) in mesh.triangle_edges().iter().enumerate() {
            for (c, &e) in opposite.iter().enumerate() {
                around[fill[e as usize]] = (f as u32, c as u8);
                fill[e as usize] += 1;
            }
        }
        let mut twin = vec![u32::MAX; nh];
        let mut edge_count = 0u32;
        let mut order: Vec<(f64, u32, u8)> = Vec::new();
        for (e, &[u, v]) in edges.iter().enumerate() {
            let faces = &around[start[e]..start[e + 1]];
            order.clear();
            order.extend(faces.iter().map(|&(f, c)| (0.0, f, c)));
            if faces.len() > 2 {
                angles_about_edge(positions, triangles, [u, v], &mut order);
                order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            }
            // Per face: its copy's halfedge that runs u -> v and the one that runs v -> u.
            let sides = |&(_, f, c): &(f64, u32, u8)| {
                let (f, c) = (f as usize, c as usize);
                let front = 6 * f + (c + 1) % 3;
                let back = 6 * f + 3 + BACK[c];
                if tail[front] == u {
                    (front, back)
                } else {
                    (back, front)
                }
            };
            let k = order.len();
            for i in 0..k {
                // The wedge from face i to face i + 1 (counter-clockwise about u -> v):
                // face i's side that faces it runs u -> v, face i + 1's runs v -> u.
                let (forward, _) = sides(&order[i]);
                let (_, backward) = sides(&order[(i + 1) % k]);
                twin[forward] = backward as u32;
                twin[backward] = forward as u32;
                edge[forward] = edge_count;
                edge[backward] = edge_count;
                edge_count += 1;
            }
        }
        debug_assert!(twin.iter().all(|&t| t != u32::MAX));
        Triangulation {
            tail,
            twin,
            len,
            edge,
        }
    }

    /// Flips edges until every cotangent weight is at least `-DELAUNAY_EPS` (module
    /// doc, step 3); returns the number of flips. Each edge is looked at once, then
    /// again whenever a flip changes one of its triangles, in first-in first-out
    /// order. `Error::Numerical` if `FLIPS_PER_EDGE` flips per edge do not finish.
    pub(crate) fn flip_to_delaunay(&mut self) -> Result<usize> {
        let nh = self.tail.len();
        let edges = nh / 2;
        let mut half = vec![0u32; edges];
        for h in 0..nh {
            half[self.edge[h] as usize] = h as u32;
        }
        let mut queued = vec![true; edges];
        let mut queue: VecDeque<u32> = (0..edges as u32).collect();
        let limit = FLIPS_PER_EDGE * edges + 1000;
        let mut flips = 0usize;
        while let Some(e) = queue.pop_front() {
            queued[e as usize] = false;
            let h = half[e as usize] as usize;
            if self.weight(h) >= -DELAUNAY_EPS {
                continue;
            }
            if !self.flip(h, &mut half) {
                continue;
            }
            flips += 1;
            if flips > limit {
                return Err(Error::Numerical(format!(
                    "the intrinsic Delaunay flips did not finish in {limit} flips ({edges} \
                     edges of the tufted cover)"
                )));
            }
            let g = self.twin[h] as usize;
            for side in [next(h), prev(h), next(g), prev(g)] {
                let e = self.edge[side] as usize;
                if !queued[e] {
                    queued[e] = true;
                    queue.push_back(e as u32);
                }
            }
        }
        Ok(flips)
    }

    /// Replaces `h`'s edge by the other diagonal of its two triangles; `false` (and
    /// nothing changed) when that is not a triangulation (both sides on one triangle,
    /// or a new triangle that breaks the triangle inequality).
    fn flip(&mut self, h: usize, half: &mut [u32]) -> bool {
        let g = self.twin[h] as usize;
        let (t0, t1) = (h / 3, g / 3);
        if t0 == t1 {
            return false;
        }
        // t0 = (a, b, c) from h: a -> b; t1 = (b, a, d) from g: b -> a.
        let (h1, h2, g1, g2) = (next(h), prev(h), next(g), prev(g));
        let l = self.len[h];
        let (l_bc, l_ca, l_ad, l_db) = (self.len[h1], self.len[h2], self.len[g1], self.len[g2]);
        // Lay the quad out: a at the origin, b on the x axis, c above, d below.
        let cx = (l * l + l_ca * l_ca - l_bc * l_bc) / (2.0 * l);
        let cy = (l_ca * l_ca - cx * cx).max(0.0).sqrt();
        let dx = (l * l + l_ad * l_ad - l_db * l_db) / (2.0 * l);
        let dy = -(l_ad * l_ad - dx * dx).max(0.0).sqrt();
        let diagonal = (cx - dx).hypot(cy - dy);
        if !(diagonal.is_finite()
            && area(diagonal, l_db, l_bc) > 0.0
            && area(diagonal, l_ca, l_ad) > 0.0)
        {
            return false;
        }
        let (c, d) = (self.tail[h2], self.tail[g2]);
        // New t0 = (c, d, b) in h's slot and the next two: h: c -> d, then g2's
        // contents, then h1's. New t1 = (d, c, a): g: d -> c, then h2's, then g1's.
        let moved = [(g2, h1), (h1, h2), (h2, g1), (g1, g2)];
        let saved: Vec<(u32, f64, u32, u32)> = moved
            .iter()
            .map(|&(from, _)| {
                (
                    self.tail[from],
                    self.len[from],
                    self.twin[from],
                    self.edge[from],
                )
            })
            .collect();
        let new_slot = |x: usize| -> usize {
            moved
                .iter()
                .find(|&&(from, _)| from == x)
                .map_or(x, |&(_, to)| to)
        };
        for (&(_, to), &(tail, len, _, edge)) in moved.iter().zip(&saved) {
            self.tail[to] = tail;
            self.len[to] = len;
            self.edge[to] = edge;
            half[edge as usize] = to as u32;
        }
        for (&(_, to), &(_, _, old_twin, _)) in moved.iter().zip(&saved) {
            let t = new_slot(old_twin as usize);
            self.twin[to] = t as u32;
            self.twin[t] = to as u32;
        }
        self.tail[h] = c;
        self.tail[g] = d;
        self.len[h] = diagonal;
        self.len[g] = diagonal;
        true
    }
}

/// The mesh's edge lengths raised by the mollification `delta` (module doc, step 1).
fn mollified_lengths(mesh: &Mesh, factor: f64) -> Vec<f64> {
    let lengths = mesh.edge_lengths();
    let eps = factor * mesh.mean_edge_length();
    let mut delta: f64 = 0.0;
    for opposite in mesh.triangle_edges() {
        let [a, b, c] = opposite.map(|e| lengths[e as usize]);
        delta = delta
            .max(eps - a - b + c)
            .max(eps - b - c + a)
            .max(eps - c - a + b);
    }
    lengths.iter().map(|&l| l + delta).collect()
}

/// Fills `order[i].0` with the angle about the edge `u -> v` of face `order[i].1`'s
/// third vertex (corner `order[i].2`), from the first face's, counter-clockwise.
fn angles_about_edge(
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    [u, v]: [u32; 2],
    order: &mut [(f64, u32, u8)],
) {
    let pu = positions[u as usize];
    let d = sub(positions[v as usize], pu);
    let dn = norm(d).max(f64::MIN_POSITIVE);
    let d = d.map(|x| x / dn);
    let radial = |f: u32, c: u8| {
        let w = sub(positions[triangles[f as usize][c as usize] as usize], pu);
        let along = dot(w, d);
        [
            w[0] - along * d[0],
            w[1] - along * d[1],
            w[2] - along * d[2],
        ]
    };
    let e1 = radial(order[0].1, order[0].2);
    let e2 = cross(d, e1);
    for o in order.iter_mut() {
        let r = radial(o.1, o.2);
        o.0 = dot(r, e2).atan2(dot(r, e1));
    }
}

/// The intrinsic Delaunay stiffness and mass of `mesh` (module doc): `L`'s edges as
/// sorted vertex pairs `(i, j)`, `i < j`, with their weights (`L_ij = -weight`), and
/// the lumped mass per vertex.
pub(crate) struct IntrinsicParts {
    pub(crate) edges: Vec<[u32; 2]>,
    pub(crate) weights: Vec<f64>,
    pub(crate) mass: Vec<f64>,
}

pub(crate) fn intrinsic_delaunay(mesh: &Mesh, mollify_factor: f64) -> Result<IntrinsicParts> {
    let mut cover = Triangulation::tufted_cover(mesh, mollify_factor);
    cover.flip_to_delaunay()?;
    Ok(parts(&cover, mesh.vertex_count()))
}

/// Step 4 of the module doc on a triangulation.
pub(crate) fn parts(cover: &Triangulation, n: usize) -> IntrinsicParts {
    // One entry per halfedge: a quarter of its opposite cotangent (half for the cotan
    // weight, half for the cover), on its vertex pair; loops dropped. The stable sort
    // keeps each pair's entries in halfedge order, so the sums are the same bits on
    // every run.
    let mut entries: Vec<([u32; 2], f64)> = (0..cover.tail.len())
        .filter_map(|h| {
            let (a, b) = (cover.tail[h], cover.tail[next(h)]);
            (a != b).then(|| ([a.min(b), a.max(b)], 0.25 * cover.cot_opposite(h)))
        })
        .collect();
    entries.sort_by_key(|e| e.0);
    let mut edges: Vec<[u32; 2]> = Vec::new();
    let mut weights: Vec<f64> = Vec::new();
    for (pair, w) in entries {
        if edges.last() == Some(&pair) {
            *weights.last_mut().expect("a weight per edge") += w;
        } else {
            edges.push(pair);
            weights.push(w);
        }
    }
    let mut mass = vec![0.0; n];
    for t in 0..cover.triangle_count() {
        let a = cover.triangle_area(t) / 6.0;
        for c in 0..3 {
            mass[cover.tail[3 * t + c] as usize] += a;
        }
    }
    IntrinsicParts {
        edges,
        weights,
        mass,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes::{grid, icosphere};

    fn mesh((p, t): (Vec<f64>, Vec<u32>)) -> Mesh {
        Mesh::new(&p, &t).unwrap()
    }

    /// Every halfedge's twin runs the other way, and twins agree on their length.
    fn check_gluing(t: &Triangulation) {
        for h in 0..t.tail.len() {
            let g = t.twin[h] as usize;
            assert_eq!(t.twin[g] as usize, h);
            assert_eq!(t.tail[g], t.tail[next(h)]);
            assert_eq!(t.tail[h], t.tail[next(g)]);
            assert_eq!(t.len[h], t.len[g]);
            assert_eq!(t.edge[h], t.edge[g]);
        }
    }

    /// A grid stretched 4:1 with its interior vertices moved by up to 0.3 of a cell:
    /// the stretched right triangles' pairs are no longer cocircular, and about half
    /// of them not Delaunay.
    fn stretched_grid() -> Mesh {
        let n = 12;
        let (mut p, t) = grid(n, n, 1.0, 1.0);
        let h = 1.0 / n as f64;
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut uniform = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for j in 1..n {
            for i in 1..n {
                let v = 3 * (j * (n + 1) + i);
                p[v] += 0.6 * h * uniform();
                p[v + 1] += 0.6 * h * uniform();
            }
        }
        for x in p.chunks_exact_mut(3) {
            x[0] *= 4.0;
        }
        mesh((p, t))
    }

    #[test]
    fn the_flips_leave_every_weight_non_negative_and_the_gluing_sound() {
        let m = stretched_grid();
        let mut cover = Triangulation::tufted_cover(&m, MOLLIFY_FACTOR);
        check_gluing(&cover);
        let before = (0..cover.tail.len())
            .map(|h| cover.weight(h))
            .fold(f64::INFINITY, f64::min);
        assert!(before < -0.1, "the test mesh is not Delaunay: {before}");
        let flips = cover.flip_to_delaunay().unwrap();
        assert!(flips > 0);
        check_gluing(&cover);
        for h in 0..cover.tail.len() {
            assert!(
                cover.weight(h) >= -DELAUNAY_EPS,
                "weight {}",
                cover.weight(h)
            );
        }
        // Flips keep the area: the cover is twice the mesh.
        let area: f64 = (0..cover.triangle_count())
            .map(|t| cover.triangle_area(t))
            .sum();
        assert!((area - 2.0 * m.total_area()).abs() < 1e-9 * area);
    }

    #[test]
    fn the_cover_of_a_closed_manifold_mesh_is_two_copies() {
        let m = mesh(icosphere(2));
        let cover = Triangulation::tufted_cover(&m, MOLLIFY_FACTOR);
        check_gluing(&cover);
        // Front copies glue to front copies only.
        for h in 0..cover.tail.len() {
            let g = cover.twin[h] as usize;
            assert_eq!((h / 3) % 2, (g / 3) % 2);
        }
    }

    #[test]
    fn mollification_lifts_a_degenerate_triangle_only() {
        // A triangle with a vertex on its opposite edge (zero area) beside a fine one.
        let p = [0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 1e-9, 0.0, 1.0, -1.0, 0.0];
        let t = [0, 1, 2, 1, 0, 3];
        let m = Mesh::new(&p, &t).unwrap();
        let l = mollified_lengths(&m, MOLLIFY_FACTOR);
        let delta = l[0] - m.edge_lengths()[0];
        assert!(delta > 0.0);
        for (a, b) in l.iter().zip(m.edge_lengths()) {
            assert!((a - b - delta).abs() < 1e-15);
        }
        let ok = mesh(icosphere(1));
        assert_eq!(mollified_lengths(&ok, MOLLIFY_FACTOR), ok.edge_lengths());
    }
}
