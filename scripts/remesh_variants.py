#!/usr/bin/env python3
"""Remeshed variants of shapes of a data set (issue 27, "robust to the discretization").

    remesh_variants.py SET_DIR OUT_DIR SHAPE... [--variants a,b] [--pairs FILE]

SET_DIR is a set in the layout of ../shared/data (meshes/<shape>.ply, and for FAUST_r
corr/<shape>.vts); OUT_DIR/<variant>/ gets meshes/<shape>.ply and corr/<shape>.vts in
the FAUST_r layout, so examples/dense_eval.rs loads it as a set with a template:

- the template of a FAUST_r shape is FAUST's (its corr/<shape>.vts); the template of a
  set with shared numbering (SCAPE) is that numbering: template point i = vertex i;
- line k of the variant's corr/<shape>.vts is the variant's vertex nearest (Euclidean,
  in 3D) to the original's position of template point k.

Variants (pymeshlab, i.e. MeshLab's filters):

- isotropic: isotropic explicit remeshing (10 iterations) at the original's mean edge
  length;
- decimated: quadric edge collapse to a third of the original's faces (topology and
  normals preserved, optimal placement);
- marching_cubes: MeshLab's "uniform mesh resampling": the signed distance field of the
  original on a regular grid, its zero level set extracted by marching cubes, close
  vertices merged; the cell size chosen (a few trials) for about the original's vertex
  count;
- anisotropic: stretched remeshing: the shape scaled by 3 along its longest
  bounding-box axis, isotropically remeshed there, scaled back: triangles about three
  times shorter along that axis than across it, at about the original's vertex count.

With --pairs (a dense_eval --write-pairs file), writes OUT_DIR/<variant>/oracle/
<a>__<b>.txt for every pair: each vertex of the remeshed a to its nearest template point
on the original a, that point's vertex in the remeshed b's corr: the map a perfect
matcher of the originals would give, carried by the same nearest points, i.e. the floor
the nearest-point ground truth puts under any map's score. OUT_DIR/<variant>/stats.csv
lists per shape the vertex and face counts and the mean and largest distance of the
template points to their new vertices (over the original's mean edge length).
"""
import argparse
import os
import sys
import time

import numpy as np
import pymeshlab as ml
from scipy.spatial import cKDTree

ALL = ["isotropic", "decimated", "marching_cubes", "anisotropic"]


def read_vts(path):
    with open(path) as f:
        return np.array([int(l.split()[0]) for l in f if l.strip()], dtype=np.int64)


def header_vertices(path):
    with open(path, "rb") as fh:
        for line in fh:
            if line.startswith(b"element vertex"):
                return int(line.split()[2])
            if line.startswith(b"end_header"):
                break
    return -1


def topology(v, f):
    ms = fresh(v, f)
    g = ms.get_topological_measures()
    return (
        g["connected_components_number"],
        g["genus"],
        g["boundary_edges"],
        g["non_two_manifold_edges"],
    )


def mean_edge(v, f):
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    return float(np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1).mean())


def arrays(m):
    # Copies: a mesh of a MeshSet does not outlive its MeshSet.
    return (
        np.array(m.vertex_matrix(), dtype=np.float64),
        np.array(m.face_matrix(), dtype=np.int32),
    )


def finite(v, f):
    """Drops vertices with a non-finite coordinate (marching cubes leaves a few at
    degenerate cells), the faces using them, and vertices no face uses."""
    ok = np.isfinite(v).all(1)
    f = f[ok[f].all(1)]
    used = np.zeros(len(v), bool)
    used[f.ravel()] = True
    new = np.cumsum(used) - 1
    return v[used], new[f].astype(np.int32), int((~ok).sum())


def fresh(v, f):
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=v, face_matrix=f))
    return ms


def isotropic(v, f, edge):
    ms = fresh(v, f)
    ms.meshing_isotropic_explicit_remeshing(
        iterations=10, targetlen=ml.PureValue(edge), featuredeg=180
    )
    return arrays(ms.current_mesh())


def decimated(v, f, edge):
    ms = fresh(v, f)
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=len(f) // 3,
        preservenormal=True,
        preservetopology=True,
        optimalplacement=True,
        qualitythr=0.3,
    )
    return arrays(ms.current_mesh())


def marching_cubes(v, f, edge):
    target = len(v)
    # Marching cubes on a grid of cell h gives roughly area / (0.6 h^2) vertices; start
    # at the edge length and correct the cell size by the square root of the ratio.
    cell, best = edge, None
    for _ in range(4):
        ms = fresh(v, f)
        ms.generate_resampled_uniform_mesh(
            cellsize=ml.PureValue(cell),
            offset=ml.PureValue(0.0),
            mergeclosevert=True,
            discretize=False,
            multisample=True,
            absdist=False,
        )
        # Keep the largest connected component (stray sheets at holes, if any).
        ms.meshing_remove_connected_component_by_diameter(
            mincomponentdiag=ml.PercentageValue(20)
        )
        ms.meshing_remove_unreferenced_vertices()
        m = arrays(ms.current_mesh())
        n = len(m[0])
        print(f"  marching cubes, cell {cell:.4g}: {n} vertices", flush=True)
        if best is None or abs(n - target) < abs(best[0] - target):
            best = (n, m, cell)
        if abs(n - target) < 0.1 * target:
            break
        cell *= np.sqrt(n / target)
    return best[1]


def anisotropic(v, f, edge, stretch=3.0):
    axis = int(np.argmax(v.max(0) - v.min(0)))
    s = np.ones(3)
    s[axis] = stretch
    vs = v * s
    # Edge length in the stretched space for the original's vertex count: area scales
    # by the stretched area over the original's.
    def area(x):
        return 0.5 * np.linalg.norm(
            np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]]), axis=1
        ).sum()

    e = edge * np.sqrt(area(vs) / area(v))
    ms = fresh(vs, f)
    ms.meshing_isotropic_explicit_remeshing(
        iterations=10, targetlen=ml.PureValue(e), featuredeg=180
    )
    rv, rf = arrays(ms.current_mesh())
    return rv / s, rf


MAKERS = {
    "isotropic": isotropic,
    "decimated": decimated,
    "marching_cubes": marching_cubes,
    "anisotropic": anisotropic,
}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("set_dir")
    p.add_argument("out_dir")
    p.add_argument("shapes", nargs="*")
    p.add_argument("--variants", default=",".join(ALL))
    p.add_argument("--pairs")
    a = p.parse_args()
    variants = a.variants.split(",")
    for x in variants:
        if x not in MAKERS:
            sys.exit(f"unknown variant {x} (known: {', '.join(ALL)})")
    pairs = []
    if a.pairs:
        with open(a.pairs) as fh:
            pairs = [l.split()[-2:] for l in fh if l.strip()]
    shapes = list(dict.fromkeys(a.shapes + [s for pr in pairs for s in pr]))
    if not shapes:
        sys.exit("no shapes (name them, or give --pairs)")
    corr_dir = os.path.join(a.set_dir, "corr")
    # Per shape: the original's template point positions, and per variant the new
    # vertices' corr.
    template_pos, new_pos, corr = {}, {}, {}
    stats = {x: [] for x in variants}
    for name in shapes:
        ms = ml.MeshSet()
        ms.load_new_mesh(os.path.join(a.set_dir, "meshes", name + ".ply"))
        m = ms.current_mesh()
        v = m.vertex_matrix().astype(np.float64)
        f = m.face_matrix().astype(np.int32)
        if len(v) != header_vertices(os.path.join(a.set_dir, "meshes", name + ".ply")):
            sys.exit(f"{name}: pymeshlab read {len(v)} vertices, not the file's numbering")
        if os.path.isdir(corr_dir):
            t = v[read_vts(os.path.join(corr_dir, name + ".vts"))]
        else:
            t = v
        template_pos[name] = t
        edge = mean_edge(v, f)
        for x in variants:
            t0 = time.time()
            rv, rf = MAKERS[x](v, f, edge)
            rv, rf, bad = finite(rv, rf)
            if bad:
                print(f"  {x} {name}: {bad} non-finite vertices dropped", flush=True)
            d, idx = cKDTree(rv).query(t)
            base = os.path.join(a.out_dir, x)
            os.makedirs(os.path.join(base, "meshes"), exist_ok=True)
            os.makedirs(os.path.join(base, "corr"), exist_ok=True)
            out = fresh(rv, rf)
            out.save_current_mesh(
                os.path.join(base, "meshes", name + ".ply"),
                binary=True,
                save_vertex_color=False,
                save_vertex_normal=False,
                save_vertex_quality=False,
                save_vertex_radius=False,
                save_face_color=False,
                save_face_quality=False,
                save_wedge_texcoord=False,
                save_wedge_normal=False,
            )
            with open(os.path.join(base, "corr", name + ".vts"), "w") as fh:
                fh.write("".join(f"{i}\n" for i in idx))
            new_pos[(x, name)] = rv
            corr[(x, name)] = idx
            topo = topology(rv, rf)
            stats[x].append(
                (name, len(v), len(f), len(rv), len(rf), d.mean() / edge, d.max() / edge)
                + topo
                + (topology(v, f)[1],)
            )
            print(
                f"{x} {name}: {len(v)} -> {len(rv)} vertices, {len(f)} -> {len(rf)} faces, "
                f"truth carried {d.mean() / edge:.2f} edge on average "
                f"(max {d.max() / edge:.2f}), components {topo[0]}, genus {topo[1]}, "
                f"{topo[2]} boundary edges, {time.time() - t0:.1f} s",
                flush=True,
            )
    for x in variants:
        base = os.path.join(a.out_dir, x)
        with open(os.path.join(base, "stats.csv"), "w") as fh:
            fh.write(
                "shape,vertices,faces,new_vertices,new_faces,carry_mean_edges,"
                "carry_max_edges,components,genus,boundary_edges,non_manifold_edges,"
                "original_genus\n"
            )
            for row in stats[x]:
                fh.write(",".join(str(c) for c in row) + "\n")
        if not pairs:
            continue
        od = os.path.join(base, "oracle")
        os.makedirs(od, exist_ok=True)
        with open(os.path.join(od, "times.csv"), "w") as times:
            times.write("a,b,seconds\n")
            for sa, sb in pairs:
                _, k = cKDTree(template_pos[sa]).query(new_pos[(x, sa)])
                m = corr[(x, sb)][k]
                with open(os.path.join(od, f"{sa}__{sb}.txt"), "w") as fh:
                    fh.write("".join(f"{i}\n" for i in m))
                times.write(f"{sa},{sb},0\n")


if __name__ == "__main__":
    main()
