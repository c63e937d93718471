"""Loads two meshes, extracts their local deep features, matches them and saves a
picture of the map: the first shape coloured by position, each feature point's match
on the second shape drawn in the colour of its source.

    python match_two.py MODEL A.ply B.ply [map.png]

e.g. with the SCAPE model and two SCAPE poses (same numbering, so the share of matches
at the true vertex's neighbourhood is printed too):

    python match_two.py ../../eval/scape/model.ldf \\
        ../../../shared/data/scape/meshes/mesh000.ply ../../../shared/data/scape/meshes/mesh035.ply
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import ldf  # noqa: E402


def main(model_path, a_path, b_path, out="map.png"):
    model = ldf.Model.load(model_path)
    a, b = ldf.Mesh.read(a_path), ldf.Mesh.read(b_path)
    fa, fb = model.extract(a), model.extract(b)
    m = ldf.match(fa, fb)
    print(f"{len(m)} matches, median confidence {np.median(m.confidence):.2f}")
    if a.input_vertex_count == b.input_vertex_count:
        # Same numbering (SCAPE poses): geodesic error of each match on b, in units of
        # b's diameter (the paper's convention).
        err = np.array([b.geodesic([t])[s] for s, t in zip(m.source_vertices, m.target_vertices)])
        err /= fb.diameter
        print(f"within 0.08 D of the true vertex: {np.mean(err <= 0.08):.1%}")

    pa, pb = fa.positions, fb.positions
    ia = {v: i for i, v in enumerate(fa.vertices)}
    ib = {v: i for i, v in enumerate(fb.vertices)}
    lo, hi = pa.min(0), pa.max(0)
    colour = (pa - lo) / np.where(hi > lo, hi - lo, 1)
    src = np.array([ia[v] for v in m.source_vertices])
    dst = np.array([ib[v] for v in m.target_vertices])
    # The view: the first shape's two longest bounding-box axes; the second shape
    # drawn beside it along the second of them.
    ax0, ax1 = np.argsort(hi - lo)[::-1][:2]
    shift = np.zeros(3)
    shift[ax1] = (hi - lo)[ax1] * 1.3 + (pa[:, ax1].max() - pb[:, ax1].min()) - (hi - lo)[ax1]

    def view(p):
        return p[:, ax0], p[:, ax1]

    fig, ax = plt.subplots(figsize=(10, 6))
    va, vb = np.asarray(a.positions), np.asarray(b.positions) + shift
    ax.scatter(*view(va), s=0.2, c="0.85")
    ax.scatter(*view(vb), s=0.2, c="0.85")
    ax.scatter(*view(pa[src]), s=12, c=colour[src])
    ax.scatter(*view(pb[dst] + shift), s=12, c=colour[src])
    for i in range(0, len(src), 8):
        p, q = pa[src[i]], pb[dst[i]] + shift
        ax.plot([p[ax0], q[ax0]], [p[ax1], q[ax1]], lw=0.3, c=colour[src[i]])
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(f"{a_path.split('/')[-1]} -> {b_path.split('/')[-1]}: LDF matches (colour = source)")
    fig.savefig(out, dpi=120, bbox_inches="tight")
    print(f"wrote {out}")


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    main(*sys.argv[1:5])
