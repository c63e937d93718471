//! The per-mesh precomputation of the march: each vertex's push lists of stencils
//! (real triangles, and the virtual ones of obtuse corners unfolded), the plane-wave
//! update, and the vector helpers.

use super::*;

/// One entry of a vertex's push list: when the owning vertex `s` is accepted and
/// `other` is already accepted, `target` may take the plane-wave value of the
/// (possibly unfolded) triangle `target, s, other`. The Gram entries are the squared
/// lengths and the dot product of the vectors from `target` to `s` and to `other`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Stencil {
    pub(super) target: u32,
    pub(super) other: u32,
    pub(super) g_ss: f64,
    pub(super) g_oo: f64,
    pub(super) g_so: f64,
}

/// Compressed per-vertex lists.
#[derive(Clone, Debug)]
pub(super) struct Csr<T> {
    pub(super) offsets: Vec<u32>,
    pub(super) items: Vec<T>,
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
    pub(super) fn row(&self, v: usize) -> &[T] {
        &self.items[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
    pub(super) fn from_pairs(n: usize, mut pairs: Vec<(u32, T)>) -> Csr<T> {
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
pub(super) fn plane_wave(d_s: f64, d_o: f64, g_ss: f64, g_oo: f64, g_so: f64) -> f64 {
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
}

/// [`plane_wave`] with the stencil's determinant and `|SO|^2 > 0` precomputed.
#[inline]
pub(super) fn plane_wave_pre(d_s: f64, d_o: f64, st: &LocalStencil) -> f64 {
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
pub(super) fn unfold(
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
pub(super) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
#[inline]
pub(super) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
pub(super) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
#[inline]
pub(super) fn dot2(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[cfg(test)]
mod tests {
    use super::*;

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
