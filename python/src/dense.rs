//! `ldf.match_dense` and `ldf.DenseMap`: the library's `matching::dense::dense_map`
//! (as `ldf_match_dense`), every vertex of one mesh mapped to the other.

use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use ldf::matching::dense::{dense_map, DenseMap as RsDenseMap, DenseParams, LEFT_OUT};

use ldf::matching::cycle::{match_collection_dense as rs_collection_dense, CycleParams};
use ldf::operators::Laplacian;
use ldf::Error;

use crate::{
    every_ordered_pair, match_params, need_geometry, need_geometry_each, progress_callable, run,
    to_py, view1, view2, Features, Mesh,
};

/// A dense map from mesh ``a`` to mesh ``b``, per vertex of ``a`` in its caller
/// numbering: ``target`` (a vertex of ``b``, or ``LEFT_OUT`` = 2^32 - 1 for a vertex the
/// library dropped while cleaning), ``confidence`` (in (0, 1]: 1 an exact fit, 0.5 a
/// typical one; NaN where left out) and, with ``barycentric=True``, ``corners`` and
/// ``weights`` (the triangle of ``b`` the image lies on and its barycentric weights).
#[pyclass(frozen, module = "ldf._ldf")]
pub(crate) struct DenseMap {
    map: RsDenseMap,
}

#[pymethods]
impl DenseMap {
    fn __len__(&self) -> usize {
        self.map.target.len()
    }
    /// ``(n_a,)`` uint32: each vertex's image in ``b`` (``LEFT_OUT`` where none).
    #[getter]
    fn target<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().map.target)
    }
    /// ``(n_a,)`` float64 confidence of each vertex's image.
    #[getter]
    fn confidence<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view1(slf.as_any(), &slf.get().map.confidence)
    }
    /// ``(n_a, 3)`` uint32 corners of the image's triangle (``(0, 3)`` unless
    /// ``barycentric=True``).
    #[getter]
    fn corners<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        let c = &slf.get().map.corners;
        view2(slf.as_any(), c.as_flattened(), c.len(), 3)
    }
    /// ``(n_a, 3)`` float64 barycentric weights on ``corners`` (``(0, 3)`` unless
    /// ``barycentric=True``).
    #[getter]
    fn weights<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let w = &slf.get().map.weights;
        view2(slf.as_any(), w.as_flattened(), w.len(), 3)
    }
    /// The seed matches the map started from.
    #[getter]
    fn seeds(&self) -> usize {
        self.map.seeds
    }
    /// ``(k, k)`` float64: the final functional map ``C`` (``Phi_a C ~ Phi_b[target]``,
    /// ``k = k_end``).
    #[getter]
    fn functional_map<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = &slf.get().map.map;
        view2(slf.as_any(), &m.c, m.k, m.k)
    }
    fn __repr__(&self) -> String {
        let left = self.map.target.iter().filter(|&&t| t == LEFT_OUT).count();
        format!(
            "ldf.DenseMap({} vertices, {left} left out, {} seeds)",
            self.map.target.len(),
            self.map.seeds
        )
    }
}

/// The dense map from ``mesh_a`` to ``mesh_b`` (as ``ldf_match_dense``), seeded by
/// matching their features ``features_a`` and ``features_b`` (extracted from these
/// meshes by one model, of one kind; ``method``/``orient`` as in ``match``), refined by
/// ZoomOut from ``k_start`` to ``k_end`` basis functions on ``samples`` vertices, then
/// on every vertex. ``barycentric``: also each image as a point of a triangle.
/// ``laplacian``: the operator whose bases the map is fitted in, ``"cotan"`` (the
/// default) or ``"intrinsic_delaunay"`` (better on meshes full of slivers, e.g.
/// marching-cubes output; docs/dense.md).
/// Defaults: the library's (``DenseParams::default``, docs/dense.md).
#[pyfunction]
#[pyo3(signature = (mesh_a, features_a, mesh_b, features_b, *, method = "raw", orient = true, k_start = None, k_end = None, samples = None, barycentric = false, laplacian = "cotan", progress = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn match_dense(
    py: Python<'_>,
    mesh_a: &Mesh,
    features_a: &Features,
    mesh_b: &Mesh,
    features_b: &Features,
    method: &str,
    orient: bool,
    k_start: Option<usize>,
    k_end: Option<usize>,
    samples: Option<usize>,
    barycentric: bool,
    laplacian: &str,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<DenseMap> {
    let cb = progress_callable(py, progress)?;
    let laplacian = match laplacian {
        "cotan" => Laplacian::Cotan,
        "intrinsic_delaunay" => Laplacian::IntrinsicDelaunay,
        _ => {
            return Err(to_py(
                py,
                Error::InvalidArgument(format!(
                    "laplacian {laplacian:?}: use \"cotan\" or \"intrinsic_delaunay\""
                )),
            ))
        }
    };
    let mut params = DenseParams {
        seeds: match_params(py, method, orient, false)?,
        barycentric,
        laplacian,
        ..DenseParams::default()
    };
    if let Some(k) = k_start {
        params.k_start = k;
    }
    if let Some(k) = k_end {
        params.k_end = k;
    }
    if let Some(s) = samples {
        params.samples = s;
    }
    if orient {
        need_geometry(
            py,
            &features_a.features,
            "features_a",
            "the orientation test (orient=True)",
        )?;
        need_geometry(
            py,
            &features_b.features,
            "features_b",
            "the orientation test (orient=True)",
        )?;
    }
    let (ma, mb) = (&mesh_a.mesh, &mesh_b.mesh);
    let (fa, fb) = (&features_a.features, &features_b.features);
    let map = run(py, cb.as_ref(), move |p| {
        dense_map(ma, fa, mb, fb, &params, p)
    })?;
    Ok(DenseMap { map })
}

/// Every listed ordered pair's dense map, voted through the collection's cycles (as
/// ``ldf_match_collection_dense``): ``features[i]`` extracted from ``meshes[i]`` with
/// geometry, all by one model and of one kind; ``pairs`` indices into them (default:
/// every ordered pair). Each pair's own dense map (the defaults) is read on its feature
/// points, the point maps are voted through the triangles ``x -> c -> y`` among the
/// pairs (``tolerance``: agreement within this fraction of the target's diameter;
/// ``vote_rounds`` of the vote per round), and a pair whose vote moved 15% of its
/// points is mapped again, in rounds until none changes. Returns ``(maps, moved)``: a
/// ``DenseMap`` per pair, and per pair how many of its feature points the collection
/// gave another image (0: the pair kept its own map).
#[pyfunction]
#[pyo3(signature = (meshes, features, pairs = None, *, tolerance = 0.08, vote_rounds = 1, progress = None))]
pub(crate) fn match_collection_dense(
    py: Python<'_>,
    meshes: Vec<Py<Mesh>>,
    features: Vec<Py<Features>>,
    pairs: Option<Vec<(usize, usize)>>,
    tolerance: f64,
    vote_rounds: usize,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<(Vec<DenseMap>, Vec<usize>)> {
    let cb = progress_callable(py, progress)?;
    let ms: Vec<&ldf::Mesh> = meshes.iter().map(|m| &m.get().mesh).collect();
    let fs: Vec<&ldf::extract::Features> = features.iter().map(|f| &f.get().features).collect();
    need_geometry_each(py, fs.iter().copied(), "the collection's dense maps")?;
    let pairs = pairs.unwrap_or_else(|| every_ordered_pair(fs.len()));
    let cycle = CycleParams {
        tolerance,
        vote_rounds,
        ..CycleParams::default()
    };
    let made = run(py, cb.as_ref(), move |p| {
        rs_collection_dense(&ms, &fs, &pairs, &DenseParams::default(), &cycle, p)
    })?;
    let maps = made.maps.into_iter().map(|map| DenseMap { map }).collect();
    Ok((maps, made.voted))
}
