import gc
import os

import numpy as np
import pytest

import ldf
from conftest import icosphere

psutil = pytest.importorskip("psutil")


def rss():
    gc.collect()
    return psutil.Process(os.getpid()).memory_info().rss


def test_no_leak_over_ten_thousand_calls(model, meshes):
    v, f = icosphere(1)  # 42 vertices
    fa, fb = model.extract(meshes[0]), model.extract(meshes[1])

    def calls(n):
        # n calls in all, taking turns: a mesh and its report, the features' views, a
        # match, a refused input (its exception).
        for i in range(n):
            k = i % 4
            if k == 0:
                m = ldf.Mesh(v, f)
                _ = m.report, m.vertex_status
            elif k == 1:
                _ = fa.data, fa.distances, fa.vertices
            elif k == 2:
                ldf.match(fa, fb, orient=False)
            else:
                try:
                    ldf.Mesh(v, [[0, 1, 99]])
                except ldf.InvalidMeshError:
                    pass

    calls(500)  # warm up allocators and caches
    before = rss()
    calls(10_000)
    grown = rss() - before
    # A leak of one mesh (about 3 KB) or one match per call would be > 8 MiB.
    assert grown < 8 * 2**20, f"RSS grew {grown / 2**20:.1f} MiB over 10^4 calls"
