#!/usr/bin/env python3
"""Generates the mesh files the C++ tests load with OpenMesh and CGAL.

Standard library only; the output is deterministic, so rerunning it rewrites the
committed files byte for byte.  Run from anywhere:

    python3 cpp_tests/data/make_data.py          # writes next to this script
    python3 cpp_tests/data/make_data.py OUTDIR

Files (every one well under 150 KB):
  sphere.off      icosphere, 3 subdivisions: 642 vertices, 1280 triangles, closed, chi = 2
  torus.ply       binary little-endian PLY, 32 x 16 torus: 512 vertices, 1024 triangles, chi = 0
  grid_hole.obj   wavy 12 x 12 grid (13 x 13 vertices) with a 2-square hole, plus one
                  stray vertex that no face uses: 170 vertices, 284 triangles, 2 boundary
                  loops (outer 48 edges, hole 6 edges), chi = 0 on the faces' vertices
  two_pieces.off  two disconnected pieces: an icosphere (2 subdivisions, radius 1) and a
                  small octahedron (radius 0.3) three units away: 168 vertices, 328 triangles

Degenerate triangles (i, i, j) are not written to a file: OpenMesh's add_face refuses
them on read, so the tests build that case in memory (test_degenerate.cpp).
"""

import math
import os
import struct
import sys


def fmt(x):
    """Nine significant digits: every value round-trips through a float32."""
    s = "%.9g" % x
    return "0" if s in ("-0", "0") else s


def icosphere(subdivisions, radius=1.0, center=(0.0, 0.0, 0.0)):
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
             (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
             (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
             (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
             (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
             (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]

    def unit(v):
        n = math.sqrt(sum(c * c for c in v))
        return tuple(c / n for c in v)

    verts = [unit(v) for v in verts]
    for _ in range(subdivisions):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                pa, pb = verts[a], verts[b]
                verts.append(unit(tuple((pa[k] + pb[k]) / 2 for k in range(3))))
                cache[key] = len(verts) - 1
            return cache[key]

        new_faces = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new_faces += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new_faces
    pts = [tuple(center[k] + radius * v[k] for k in range(3)) for v in verts]
    return pts, faces


def torus(nu, nv, big_r=1.0, small_r=0.35):
    pts, faces = [], []
    for i in range(nu):
        u = 2 * math.pi * i / nu
        for j in range(nv):
            v = 2 * math.pi * j / nv
            pts.append(((big_r + small_r * math.cos(v)) * math.cos(u),
                        (big_r + small_r * math.cos(v)) * math.sin(u),
                        small_r * math.sin(v)))
    idx = lambda i, j: (i % nu) * nv + (j % nv)
    for i in range(nu):
        for j in range(nv):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            faces += [(a, b, c), (a, c, d)]
    return pts, faces


def grid_with_hole(n=12, hole=((5, 5), (6, 5))):
    pts, faces = [], []
    for j in range(n + 1):
        for i in range(n + 1):
            x, y = i / n, j / n
            pts.append((x, y, 0.1 * math.sin(2 * math.pi * x) * math.cos(2 * math.pi * y)))
    idx = lambda i, j: j * (n + 1) + i
    for j in range(n):
        for i in range(n):
            if (i, j) in hole:
                continue
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            faces += [(a, b, c), (a, c, d)]
    pts.append((0.5, 0.5, 2.0))  # stray vertex: no face uses it
    return pts, faces


def octahedron(radius, center):
    p = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]
    pts = [tuple(center[k] + radius * v[k] for k in range(3)) for v in p]
    faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4),
             (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    return pts, faces


def write_off(path, pts, faces):
    with open(path, "w", newline="\n") as f:
        f.write("OFF\n%d %d 0\n" % (len(pts), len(faces)))
        for p in pts:
            f.write(" ".join(fmt(c) for c in p) + "\n")
        for t in faces:
            f.write("3 %d %d %d\n" % t)


def write_obj(path, pts, faces, comment):
    with open(path, "w", newline="\n") as f:
        f.write("# %s\n" % comment)
        for p in pts:
            f.write("v " + " ".join(fmt(c) for c in p) + "\n")
        for t in faces:
            f.write("f %d %d %d\n" % tuple(i + 1 for i in t))


def write_ply_binary(path, pts, faces):
    header = ("ply\nformat binary_little_endian 1.0\n"
              "comment libldf test data (cpp_tests/data/make_data.py)\n"
              "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
              "element face %d\nproperty list uchar int vertex_indices\nend_header\n"
              % (len(pts), len(faces)))
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        for p in pts:
            f.write(struct.pack("<3f", *p))
        for t in faces:
            f.write(struct.pack("<B3i", 3, *t))


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    os.makedirs(out, exist_ok=True)

    write_off(os.path.join(out, "sphere.off"), *icosphere(3))
    write_ply_binary(os.path.join(out, "torus.ply"), *torus(32, 16))
    write_obj(os.path.join(out, "grid_hole.obj"), *grid_with_hole(),
              "open wavy grid with a 2-square hole and one unreferenced vertex (the last)")

    sp, sf = icosphere(2)
    op, of = octahedron(0.3, (3.0, 0.0, 0.0))
    write_off(os.path.join(out, "two_pieces.off"), sp + op,
              sf + [tuple(i + len(sp) for i in t) for t in of])

    for name in sorted(os.listdir(out)):
        if name.endswith((".off", ".ply", ".obj")):
            size = os.path.getsize(os.path.join(out, name))
            assert size < 150 * 1024, name
            print("%-16s %7d bytes" % (name, size))


if __name__ == "__main__":
    main()
