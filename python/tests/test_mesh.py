import numpy as np
import pytest

import ldf
from conftest import icosphere


def test_dtypes_orders_and_strides_give_the_same_mesh():
    v, f = icosphere(2)
    ref = ldf.Mesh(v, f)
    wide = np.zeros((len(v), 6))
    wide[:, ::2] = v
    variants = [
        (np.asfortranarray(v), f),
        (v, np.asfortranarray(f)),
        (v, f.astype(np.int32)),
        (v, f.astype(np.uint32)),
        (v, f.astype(np.uint64)),
        (wide[:, ::2], f),  # a non-contiguous view (column stride 2)
        (np.repeat(v, 2, axis=0)[::2], f),  # row stride 2
        (v.tolist(), f.tolist()),
    ]
    for vv, ff in variants:
        m = ldf.Mesh(vv, ff)
        assert np.array_equal(m.positions, ref.positions)
        assert np.array_equal(m.triangles, ref.triangles)
        assert m.report == ref.report


def test_float32_is_widened_like_the_c_f32_entry():
    v, f = icosphere(2)
    m32 = ldf.Mesh(v.astype(np.float32), f)
    assert m32.positions.dtype == np.float64
    assert np.array_equal(m32.positions, v.astype(np.float32).astype(np.float64))


@pytest.mark.parametrize(
    "vertices, faces, exc, text",
    [
        (np.zeros((3, 3), np.int64), [[0, 1, 2]], TypeError, "float32 or float64"),
        (np.zeros((3, 2)), [[0, 1, 2]], ValueError, "shape (n, 3)"),
        (np.eye(3), np.zeros((1, 3), np.float64), TypeError, "integer array"),
        (np.eye(3), [[0, 1]], ValueError, "shape (m, 3)"),
        (np.eye(3), [[0, 1, -1]], ValueError, "negative"),
        (np.eye(3), [[0, 1, 2**33]], ValueError, "above 2^32"),
    ],
)
def test_refused_arrays(vertices, faces, exc, text):
    with pytest.raises(exc, match=None) as e:
        ldf.Mesh(vertices, faces)
    assert text in str(e.value)


def test_library_errors_carry_status_and_message():
    with pytest.raises(ldf.InvalidMeshError) as e:
        ldf.Mesh(np.eye(3), [[0, 1, 7]])
    assert e.value.status == 3 and "7" in str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, ldf.LdfError)
    v = np.eye(3)
    v[1, 1] = np.nan
    with pytest.raises(ldf.InvalidMeshError):
        ldf.Mesh(v, [[0, 1, 2]])
    with pytest.raises(ldf.LdfIOError) as e:
        ldf.Mesh.read("/nonexistent/shape.ply")
    assert e.value.status == 6 and isinstance(e.value, OSError)


def test_status_codes_are_the_c_headers():
    from conftest import ROOT

    header = (ROOT / "include" / "ldf.h").read_text()
    names = {
        "NullError": "LDF_ERR_NULL", "InvalidArgumentError": "LDF_ERR_INVALID_ARG",
        "InvalidMeshError": "LDF_ERR_INVALID_MESH", "TooLargeError": "LDF_ERR_TOO_LARGE",
        "BufferTooSmallError": "LDF_ERR_BUFFER_TOO_SMALL", "LdfIOError": "LDF_ERR_IO",
        "FormatError": "LDF_ERR_FORMAT", "NumericalError": "LDF_ERR_NUMERICAL",
        "CancelledError": "LDF_ERR_CANCELLED", "PanicError": "LDF_ERR_PANIC",
        "UnsupportedVersionError": "LDF_ERR_UNSUPPORTED_VERSION",
    }
    import re

    codes = ldf._ldf._status_codes()
    for cls, macro in names.items():
        m = re.search(rf"#define {macro} (\d+)", header)
        assert m, macro
        assert codes[cls] == int(m.group(1)) == getattr(ldf, cls).status


def test_cleaning_report_and_caller_numbering():
    v, f = icosphere(2)
    n = len(v)
    # An unreferenced vertex at the front (shifts every working id), a duplicate and a
    # repeated-index triangle.
    v2 = np.vstack([[5.0, 5.0, 5.0], v])
    f2 = np.vstack([f + 1, (f[:1] + 1), [[1, 1, 2]]])
    m = ldf.Mesh(v2, f2)
    r = m.report
    assert r["unreferenced_vertices"] == 1 and r["duplicate_triangles"] == 1
    assert r["repeated_index_triangles"] == 1 and not r["untouched"]
    assert m.input_vertex_count == n + 1 and m.vertex_count == n
    assert m.vertex_status[0] == 1 and (m.vertex_status[1:] == 0).all()
    assert list(m.triangle_status[-2:]) == [3, 1]
    a = m.agd(samples=50)
    assert a.shape == (n + 1,) and np.isnan(a[0]) and np.isfinite(a[1:]).all()
    ref = ldf.Mesh(v, f).agd(samples=50)
    assert np.array_equal(a[1:], ref)
    d = m.geodesic([1])
    assert np.isnan(d[0]) and d[1] == 0.0
    with pytest.raises(ldf.InvalidArgumentError, match="left out"):
        m.geodesic([0])
    s = m.sihks(k=30)
    assert s.shape == (n + 1, 6) and np.isnan(s[0]).all()
