"""Shared fixtures: generated meshes (no research data needed) and a small model
trained on them once per session."""

import os
from pathlib import Path

import numpy as np
import pytest

import ldf

ROOT = Path(__file__).resolve().parents[2]


def icosphere(level: int):
    """A unit icosphere subdivided ``level`` times: (V float64, F int64)."""
    t = (1 + 5**0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t),
         (0, -1, -t), (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
         (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
         (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = list(f)
    for _ in range(level):
        cache = {}

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        nf = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = nf
    return np.array(verts), np.array(faces, dtype=np.int64)


def bumpy(level: int, seed: int):
    """An icosphere stretched and bumped (a different non-rigid shape per seed)."""
    v, f = icosphere(level)
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(4, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    r = 1 + 0.25 * sum(np.exp(-8 * np.sum((v - ci) ** 2, axis=1)) for ci in c)
    v = v * r[:, None] * np.array([1.6, 1.0, 0.8])
    return v, f


@pytest.fixture(scope="session")
def shapes():
    return [bumpy(4, s) for s in range(4)]  # 2562 vertices each


@pytest.fixture(scope="session")
def meshes(shapes):
    return [ldf.Mesh(v, f) for v, f in shapes]


@pytest.fixture(scope="session")
def model(meshes):
    return ldf.Model.train(meshes[:3], words=12, samples=60, hidden=[40, 16], epochs=3)


@pytest.fixture(scope="session")
def model_path(model, tmp_path_factory):
    p = tmp_path_factory.mktemp("model") / "small.ldf"
    model.save(p)
    return p


@pytest.fixture(scope="session")
def libldf():
    """The C ABI (target/release/libldf.so) through ctypes, for bit-for-bit checks."""
    import ctypes

    # run-tests.sh's build makes it beside the extension (CARGO_TARGET_DIR, default
    # target/), as a plain `cargo build --release` does.
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    found = [target / "release" / "libldf.so"]
    found = [p for p in found if p.exists()]
    if not found:
        pytest.skip("libldf.so not built (python/run-tests.sh or cargo build --release --lib)")
    so = found[0]
    return ctypes.CDLL(str(so))
