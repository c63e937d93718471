import ctypes
import threading
import time

import numpy as np
import pytest

import ldf


def test_extract_shapes_views_and_numbering(model, meshes):
    f = model.extract(meshes[0])
    n = model.samples
    assert len(f) == n and f.dim == model.feature_dim and f.kind == "ldf"
    assert f.data.dtype == np.float32 and f.data.shape == (n, f.dim)
    assert not f.data.flags.writeable and not f.data.flags.owndata
    assert f.data.base is not None  # a view into the features' memory
    assert f.distances.shape == (n, n) and np.allclose(f.distances, f.distances.T)
    assert f.positions.shape == (n, 3) and f.normals.shape == (n, 3)
    assert f.model_id == model.id and f.diameter > 0
    with pytest.raises(ValueError):
        f.data[0, 0] = 1.0
    # Views outlive the Python name of their owner.
    data = model.extract(meshes[0]).data
    assert np.array_equal(data, f.data)


def test_points_are_caller_ids_and_refused_when_bad(model, meshes):
    m = meshes[1]
    f = model.extract(m, points=np.array([5, 17, 99], np.int32), kind="lgabof", geometry=False)
    assert list(f.vertices) == [5, 17, 99] and f.dim == model.words * (model.words + 1) // 2
    assert not f.has_geometry and f.distances.shape == (0, 0)
    with pytest.raises(ldf.InvalidArgumentError) as e:
        model.extract(m, points=[m.input_vertex_count])
    assert e.value.status == 2 and "out of range" in str(e.value)
    with pytest.raises(ldf.InvalidArgumentError, match="kind"):
        model.extract(m, kind="nope")


def test_save_load_round_trip_and_corrupt_files(model, model_path, meshes, tmp_path):
    again = ldf.Model.load(model_path)
    assert again.id == model.id
    a, b = model.extract(meshes[2]), again.extract(meshes[2])
    assert np.array_equal(a.data, b.data)
    raw = model_path.read_bytes()
    (tmp_path / "cut.ldf").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ldf.LdfError) as e:
        ldf.Model.load(tmp_path / "cut.ldf")
    assert e.value.status == ldf.FormatError.status
    with pytest.raises(ldf.FormatError):
        ldf.Model.from_bytes(b"not a model")


def test_bit_for_bit_with_the_c_abi(model, model_path, shapes, libldf):
    """Python and C (target/release/libldf.so, the same Rust core) agree to the bit."""
    L = libldf
    P = ctypes.c_void_p
    L.ldf_mesh_new.argtypes = [P, ctypes.c_size_t, P, ctypes.c_size_t, ctypes.POINTER(P)]
    L.ldf_model_load.argtypes = [ctypes.c_char_p, ctypes.POINTER(P)]
    L.ldf_extract.argtypes = [P, P, P, ctypes.POINTER(P)]
    L.ldf_features_count.argtypes = [P]
    L.ldf_features_count.restype = ctypes.c_size_t
    L.ldf_features_dim.argtypes = [P]
    L.ldf_features_dim.restype = ctypes.c_size_t
    L.ldf_features_data.argtypes = [P, P, ctypes.c_size_t]
    L.ldf_features_vertices.argtypes = [P, P, ctypes.c_size_t]
    L.ldf_features_distances.argtypes = [P, P, ctypes.c_size_t]
    L.ldf_match.argtypes = [P, P, P, ctypes.POINTER(P)]
    L.ldf_matches_count.argtypes = [P]
    L.ldf_matches_count.restype = ctypes.c_size_t
    L.ldf_matches_get.argtypes = [P, P, P, P, ctypes.c_size_t]
    for fn in ("ldf_mesh_free", "ldf_model_free", "ldf_features_free", "ldf_matches_free"):
        getattr(L, fn).argtypes = [P]

    cmodel = P()
    assert L.ldf_model_load(str(model_path).encode(), ctypes.byref(cmodel)) == 0
    pymodel = ldf.Model.load(model_path)
    cfeat = []
    pyfeat = []
    for v, f in shapes[:2]:
        v = np.ascontiguousarray(v, np.float64)
        f32 = np.ascontiguousarray(f, np.uint32)
        cm = P()
        assert L.ldf_mesh_new(v.ctypes.data, len(v), f32.ctypes.data, len(f32), ctypes.byref(cm)) == 0
        cf = P()
        assert L.ldf_extract(cmodel, cm, None, ctypes.byref(cf)) == 0
        n, d = L.ldf_features_count(cf), L.ldf_features_dim(cf)
        data = np.empty((n, d), np.float32)
        verts = np.empty(n, np.uint32)
        dist = np.empty((n, n), np.float64)
        assert L.ldf_features_data(cf, data.ctypes.data, data.size) == 0
        assert L.ldf_features_vertices(cf, verts.ctypes.data, n) == 0
        assert L.ldf_features_distances(cf, dist.ctypes.data, dist.size) == 0
        pf = pymodel.extract(ldf.Mesh(v, f))
        assert np.array_equal(pf.data, data)  # bit for bit
        assert np.array_equal(pf.vertices, verts)
        assert np.array_equal(pf.distances, dist)
        cfeat.append(cf)
        pyfeat.append(pf)
        L.ldf_mesh_free(cm)
    cmatch = P()
    assert L.ldf_match(cfeat[0], cfeat[1], None, ctypes.byref(cmatch)) == 0
    k = L.ldf_matches_count(cmatch)
    sv, tv, conf = np.empty(k, np.uint32), np.empty(k, np.uint32), np.empty(k)
    assert L.ldf_matches_get(cmatch, sv.ctypes.data, tv.ctypes.data, conf.ctypes.data, k) == 0
    # NULL params: the Rust defaults (raw matches, then the orientation refinement).
    pm = ldf.match(pyfeat[0], pyfeat[1])
    assert np.array_equal(pm.source_vertices, sv)
    assert np.array_equal(pm.target_vertices, tv)
    assert np.array_equal(pm.confidence, conf)
    L.ldf_matches_free(cmatch)
    for cf in cfeat:
        L.ldf_features_free(cf)
    L.ldf_model_free(cmodel)


def test_match_symmetry_collection(model, meshes):
    fs = [model.extract(m) for m in meshes[:3]]
    m = ldf.match(fs[0], fs[1])
    assert len(m) == len(fs[0]) and m.confidence.min() >= 0 and m.confidence.max() <= 1
    assert np.array_equal(m.source_vertices, fs[0].vertices[m.source])
    assert np.array_equal(m.target_vertices, fs[1].vertices[m.target])
    raw = ldf.match(fs[0], fs[1], orient=False)
    assert len(raw) == len(fs[0])
    s = ldf.symmetry(fs[0])
    assert (s.source < s.target).all()
    maps = ldf.match_collection(fs)
    assert len(maps) == 6 and all(len(x) > 0 for x in maps)
    with pytest.raises(ldf.InvalidArgumentError, match="method"):
        ldf.match(fs[0], fs[1], method="nope")
    nogeo = model.extract(meshes[0], geometry=False)
    with pytest.raises(ldf.InvalidArgumentError, match="geometry"):
        ldf.symmetry(nogeo)
    other = model.extract(meshes[1], kind="sihks")
    with pytest.raises(ldf.InvalidArgumentError):
        ldf.match(fs[0], other)


def test_features_from_arrays_match_like_the_originals(model, meshes):
    a, b = model.extract(meshes[0]), model.extract(meshes[1])
    copy = lambda f: ldf.Features.from_arrays(  # noqa: E731
        np.array(f.data), np.array(f.vertices), np.array(f.distances), f.diameter,
        np.array(f.positions), np.array(f.normals), f.model_id, f.kind)
    m1, m2 = ldf.match(a, b), ldf.match(copy(a), copy(b))
    assert np.array_equal(m1.target_vertices, m2.target_vertices)
    assert np.array_equal(m1.confidence, m2.confidence)


def test_progress_callable_tqdm_and_cancel(model, shapes):
    seen = []
    model.extract(ldf.Mesh(*shapes[3]), progress=seen.append)
    assert seen and seen == sorted(seen) and seen[-1] == pytest.approx(1.0)

    class Boom(Exception):
        pass

    def stop(fraction):
        if fraction > 0.1:
            raise Boom("stop here")

    with pytest.raises(Boom):
        model.extract(ldf.Mesh(*shapes[3]), progress=stop)
    with pytest.raises(ldf.CancelledError) as e:
        model.extract(ldf.Mesh(*shapes[3]), progress=lambda f: f < 0.1)
    assert e.value.status == 9
    tqdm = pytest.importorskip("tqdm")
    import io

    with tqdm.tqdm(total=100, file=io.StringIO()) as bar:
        model.extract(ldf.Mesh(*shapes[3]), progress=bar)
        assert bar.n == pytest.approx(100)
    with pytest.raises(TypeError, match="progress"):
        model.extract(ldf.Mesh(*shapes[3]), progress=42)


def test_keyboard_interrupt_cancels(model, shapes):
    import _thread

    v, f = shapes[3]
    mesh = ldf.Mesh(v, f)
    timer = threading.Timer(0.05, _thread.interrupt_main)
    timer.start()
    t = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        model.extract(mesh, kind="ldf")
        time.sleep(5)  # if extraction finished first, the interrupt lands here
    timer.cancel()
    assert time.perf_counter() - t < 5


def test_thread_count():
    before = ldf.num_threads()
    ldf.set_num_threads(1)
    assert ldf.num_threads() == 1
    ldf.set_num_threads(0)
    assert ldf.num_threads() >= 1
    with pytest.raises(ldf.InvalidArgumentError):
        ldf.set_num_threads(100000)
    ldf.set_num_threads(before)


def test_the_gil_is_released(model, shapes):
    """While one thread extracts, another runs Python: with the GIL held for the call
    it would not advance at all. And two threads' extractions are in flight at once."""
    meshes = [ldf.Mesh(*shapes[i % 4]) for i in range(2)]
    done = threading.Event()
    spans = []

    def work(m):
        t = time.perf_counter()
        model.extract(m, geometry=True)
        spans.append((t, time.perf_counter()))

    # Python progress in the main thread during one extraction.
    th = threading.Thread(target=work, args=(meshes[0],))
    th.start()
    ticks = 0
    while th.is_alive():
        ticks += 1
        time.sleep(0)  # a pure-Python loop iteration that needs the GIL
    th.join()
    assert ticks > 100, ticks
    # Two threads at once: their calls overlap in time.
    spans.clear()
    threads = [threading.Thread(target=work, args=(ldf.Mesh(*shapes[i]),)) for i in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    (a0, a1), (b0, b1) = sorted(spans)
    assert b0 < a1, "the second extraction started only after the first ended"
