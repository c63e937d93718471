"""pyFM (PyPI `pyfmaps`) on the pairs `dense_eval --write-pairs` lists, with the settings
of pyFM's own Quickstart (README of pyfmaps 1.3.1): WKS descriptors
(`preprocess(descr_type="WKS", subsample_step=2)`, 200 eigenpairs), a functional map of
size 30 with descriptor preservation, Laplacian and descriptor commutativity and the
orientation-preserving term (`fit(K=30, w_descr=1, w_lap=0.1, w_dcomm=1, w_orient=1)`),
ZoomOut 30 -> 110 (`zoomout_refine(nit=16, step=5)`), then the pointwise map. Meshes
are area-normalized and centred (`TriMesh(..., area_normalize=True, center=True)`, as
the Quickstart's `TriMesh.load`).

    python scripts/pyfm_bench.py PAIRS OUT_DIR [--threads N]

Writes `OUT_DIR/<a>__<b>.txt` (line i: the vertex of b that vertex i of a maps to, in
the files' numbering) and `OUT_DIR/times.csv` (`a,b,seconds,preprocess_seconds`:
`seconds` is fit + ZoomOut + pointwise map, `preprocess_seconds` the spectra and WKS
of both meshes, the counterpart of libldf's feature extraction). Thread counts are set
by the caller through OMP_NUM_THREADS / OPENBLAS_NUM_THREADS (scripts/bench-pyfm.sh).
"""
import argparse
import os
import sys
import time

import numpy as np

from pyFM.functional import FunctionalMapping
from pyFM.mesh import TriMesh

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def read_ply(path):
    """Binary little-endian PLY with triangle faces (the layout of shared/data)."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise ValueError(f"{path}: not binary little-endian PLY")
    elements, current = [], None
    for line in header:
        w = line.split()
        if w[0] == "element":
            current = [w[1], int(w[2]), []]
            elements.append(current)
        elif w[0] == "property":
            current[2].append(w[1:])
    offset = end
    vertices = faces = None
    for name, count, props in elements:
        if name == "vertex":
            dt = np.dtype([(p[1], "<" + PLY_TYPES[p[0]]) for p in props])
            v = np.frombuffer(data, dtype=dt, count=count, offset=offset)
            offset += dt.itemsize * count
            vertices = np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)
        elif name == "face":
            p = props[0]
            assert p[0] == "list" and len(props) == 1, "faces: one list property"
            dt = np.dtype([("n", "<" + PLY_TYPES[p[1]]), ("i", "<" + PLY_TYPES[p[2]], 3)])
            fc = np.frombuffer(data, dtype=dt, count=count, offset=offset)
            if not np.all(fc["n"] == 3):
                raise ValueError(f"{path}: faces are not all triangles")
            offset += dt.itemsize * count
            faces = fc["i"].astype(np.int64)
        else:
            raise ValueError(f"{path}: unexpected element {name}")
    return vertices, faces


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("pairs")
    ap.add_argument("out")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    pairs = [l.split() for l in open(args.pairs) if l.strip()]
    times = open(os.path.join(args.out, "times.csv"), "w")
    times.write("a,b,seconds,preprocess_seconds\n")
    for k, (pa, pb, na, nb) in enumerate(pairs):
        va, fa = read_ply(pa)
        vb, fb = read_ply(pb)
        # pyFM maps functions mesh1 -> mesh2 and points mesh2 -> mesh1: mesh1 is the
        # target b, mesh2 the source a.
        mesh1 = TriMesh(vb, fb, area_normalize=True, center=True)
        mesh2 = TriMesh(va, fa, area_normalize=True, center=True)
        model = FunctionalMapping(mesh1, mesh2)
        t0 = time.perf_counter()
        model.preprocess(descr_type="WKS", subsample_step=2)
        t1 = time.perf_counter()
        model.fit(K=30, w_descr=1e0, w_lap=1e-1, w_dcomm=1e0, w_orient=1e0)
        fm_zo = model.zoomout_refine(nit=16, step=5)
        p2p_21 = model.get_p2p(fm_zo, n_jobs=args.threads)
        t2 = time.perf_counter()
        np.savetxt(os.path.join(args.out, f"{na}__{nb}.txt"), p2p_21, fmt="%d")
        times.write(f"{na},{nb},{t2 - t1:.4f},{t1 - t0:.4f}\n")
        times.flush()
        print(f"[{k + 1}/{len(pairs)}] {na} -> {nb}: {t2 - t1:.2f} s (+ {t1 - t0:.2f} s preprocess)",
              file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
