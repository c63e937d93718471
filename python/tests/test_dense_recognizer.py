"""The dense map and the recognizer from Python: shapes, numbering, round trips and
bad input (the same core as ldf_match_dense and ldf_recognizer_*)."""

import numpy as np
import pytest

import ldf


@pytest.fixture(scope="module")
def features(model, meshes):
    return [model.extract(m) for m in meshes]


def test_a_mesh_maps_to_itself_exactly(meshes, features):
    m, f = meshes[0], features[0]
    d = ldf.match_dense(m, f, m, f)
    assert len(d) == m.input_vertex_count
    assert d.target.dtype == np.uint32 and d.confidence.dtype == np.float64
    np.testing.assert_array_equal(d.target, np.arange(m.input_vertex_count))
    assert d.seeds > 0
    k = d.functional_map.shape[0]
    assert d.functional_map.shape == (k, k)
    assert d.corners.shape == (0, 3) and d.weights.shape == (0, 3)
    assert not d.target.flags.writeable


def test_barycentric_images_and_another_shape(meshes, features):
    d = ldf.match_dense(meshes[0], features[0], meshes[1], features[1], barycentric=True,
                        k_end=40)
    n = meshes[0].input_vertex_count
    assert d.corners.shape == (n, 3) and d.weights.shape == (n, 3)
    assert np.all(d.target < meshes[1].input_vertex_count)
    np.testing.assert_allclose(d.weights.sum(axis=1), 1.0, atol=1e-9)
    assert np.all(d.weights >= 0)
    assert np.all((d.confidence > 0) & (d.confidence <= 1))
    # Deterministic: the same call, the same bits.
    again = ldf.match_dense(meshes[0], features[0], meshes[1], features[1], barycentric=True,
                            k_end=40)
    np.testing.assert_array_equal(d.target, again.target)
    np.testing.assert_array_equal(d.confidence, again.confidence)


def test_dense_bad_input_and_cancel(meshes, features):
    m0, m1 = meshes[0], meshes[1]
    with pytest.raises(ldf.InvalidArgumentError, match="k"):
        ldf.match_dense(m0, features[0], m1, features[1], k_end=100000)
    with pytest.raises(ldf.InvalidArgumentError):
        # Features of another mesh than the one given.
        ldf.match_dense(m0, features[1], m1, features[1])
    with pytest.raises(ldf.InvalidArgumentError, match="method"):
        ldf.match_dense(m0, features[0], m1, features[1], method="nearest")
    with pytest.raises(ldf.InvalidArgumentError, match="laplacian"):
        ldf.match_dense(m0, features[0], m1, features[1], laplacian="robust")
    with pytest.raises(ldf.CancelledError):
        ldf.match_dense(m0, features[0], m1, features[1], progress=lambda f: f < 0.3)


def test_the_intrinsic_laplacian_maps_a_mesh_to_itself(meshes, features):
    m, f = meshes[0], features[0]
    d = ldf.match_dense(m, f, m, f, laplacian="intrinsic_delaunay", k_end=40)
    np.testing.assert_array_equal(d.target, np.arange(m.input_vertex_count))


def test_a_collection_of_copies_maps_exactly_and_bad_input_is_refused(meshes, features):
    m, f = meshes[0], features[0]
    maps, moved = ldf.match_collection_dense([m, m, m], [f, f, f])
    assert len(maps) == 6 and moved == [0] * 6
    for d in maps:
        np.testing.assert_array_equal(d.target, np.arange(m.input_vertex_count))
    maps, moved = ldf.match_collection_dense(meshes[:3], features[:3], [(0, 1), (1, 2), (0, 2)])
    assert len(maps) == 3 and len(moved) == 3
    assert all(np.all(d.target < meshes[1].input_vertex_count) for d in maps)
    with pytest.raises(ldf.InvalidArgumentError, match="itself"):
        ldf.match_collection_dense(meshes[:2], features[:2], [(1, 1)])
    with pytest.raises(ldf.InvalidArgumentError):
        # Features of another mesh than the one given.
        ldf.match_collection_dense(meshes[:2], [features[1], features[0]])
    with pytest.raises(ldf.CancelledError):
        ldf.match_collection_dense(meshes[:3], features[:3], progress=lambda x: x < 0.2)


def test_collections_name_the_features_without_geometry(model, meshes, features):
    nogeo = model.extract(meshes[1], geometry=False)
    with pytest.raises(ldf.InvalidArgumentError, match=r"features\[1\].*geometry=True"):
        ldf.match_collection_dense(meshes[:2], [features[0], nogeo])
    with pytest.raises(ldf.InvalidArgumentError, match=r"features\[1\].*geometry=True"):
        ldf.match_collection([features[0], nogeo])


def test_recognizer_train_classify_save_load(features, tmp_path):
    classes = ["first", "second"]
    labels = [0, 0, 1, 1]
    rec = ldf.Recognizer.train(features, labels, classes, words=8, seed=3)
    assert rec.classes == classes and rec.words == 8
    assert rec.classifier == "logistic" and rec.metric == "chi2"
    for f, want in zip(features, labels):
        label, scores = rec.classify(f)
        assert scores.shape == (2,) and abs(scores.sum() - 1) < 1e-9
        assert label == want, (label, scores)
    d = rec.descriptor(features[0])
    assert d.shape == (8,) and abs(d.sum() - 1) < 1e-9
    assert rec.distance(d, d) == 0.0
    assert rec.distance(d, rec.descriptor(features[3])) > 0
    path = tmp_path / "shapes.ldfr"
    rec.save(path)
    back = ldf.Recognizer.load(path)
    assert back.classes == classes
    np.testing.assert_array_equal(back.classify(features[2])[1], rec.classify(features[2])[1])
    same = ldf.Recognizer.from_bytes(path.read_bytes())
    np.testing.assert_array_equal(same.descriptor(features[1]), rec.descriptor(features[1]))
    nearest = ldf.Recognizer.train(features, labels, classes, words=8, classifier="nearest")
    assert nearest.classifier == "nearest"
    assert nearest.classify(features[1])[0] == 0


def test_recognizer_bad_input(features, tmp_path):
    with pytest.raises(ldf.InvalidArgumentError, match="labels"):
        ldf.Recognizer.train(features, [0, 1], ["a", "b"], words=8)
    with pytest.raises(ldf.InvalidArgumentError, match="classifier"):
        ldf.Recognizer.train(features, [0, 0, 1, 1], ["a", "b"], classifier="svm")
    with pytest.raises(ldf.InvalidArgumentError, match="same name"):
        ldf.Recognizer.train(features, [0, 0, 1, 1], ["a", "a"], words=8)
    rec = ldf.Recognizer.train(features, [0, 0, 1, 1], ["a", "b"], words=8)
    with pytest.raises(ValueError, match="8 values"):
        rec.distance([0.5, 0.5], [0.5, 0.5])
    bad = tmp_path / "bad.ldfr"
    bad.write_bytes(b"not a recognizer")
    with pytest.raises(ldf.LdfError):
        ldf.Recognizer.load(bad)
    with pytest.raises(ldf.LdfIOError):
        ldf.Recognizer.load(tmp_path / "missing.ldfr")
