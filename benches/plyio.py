"""The one PLY reader of the Python benchmarks and fixture scripts: binary little-endian
PLY as the data sets ship it (float x y z, then uchar-count int faces). numpy only."""
from pathlib import Path

import numpy as np


def read_binary_ply(path):
    """(V, F): float64 `n x 3` positions and int64 `m x 3` triangles, C-contiguous."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").split()
    nv = int(header[header.index("vertex") + 1])
    nf = int(header[header.index("face") + 1])
    V = np.frombuffer(data, dtype="<f4", count=nv * 3, offset=end).reshape(nv, 3).astype(np.float64)
    fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    F = np.frombuffer(data, dtype=fdt, count=nf, offset=end + nv * 12)["i"].astype(np.int64)
    return np.ascontiguousarray(V), np.ascontiguousarray(F)
