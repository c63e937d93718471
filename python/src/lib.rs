//! The Python extension `ldf._ldf`: PyO3 over the `ldf` rlib, so Python calls the very
//! Rust functions the C ABI calls (`Mesh::new`, `Model::extract_with`, `match_points`,
//! `symmetric_pairs`, `match_collection`, `dense_map`, `Recognizer`): no second
//! implementation of anything.
//!
//! Every computation runs with the GIL released, on this module's own rayon pool (its
//! size set by `set_num_threads`), from a helper thread while the calling thread waits
//! and checks for signals (so Ctrl-C cancels a long call). Progress goes to any Python
//! callable; an exception raised in it, or `False` returned, cancels the call, which
//! then raises that exception (or `CancelledError`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex, RwLock};
use std::time::Duration;

use numpy::ndarray::{ArrayView1, ArrayView2};
use numpy::{
    Element, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use ldf::extract::{ExtractParams, FeatureKind, Features as RsFeatures};
use ldf::matching::cycle::{match_collection_features, CycleParams};
use ldf::matching::symmetry::symmetric_pairs;
use ldf::matching::{
    check_same_source, match_points, Match, MatchMethod, MatchParams, OrientParams, ZoomOutParams,
};
use ldf::model::{Model as RsModel, ModelParams};
use ldf::progress::Progress;
use ldf::{Error, Mesh as RsMesh};

mod dense;
mod recognition;

// ---------------------------------------------------------------------------------------
// Errors: the library's status codes (the C ABI's LDF_ERR_*), one Python class each,
// defined in ldf/errors.py.

fn status_and_class(e: &Error) -> (i32, &'static str) {
    match e {
        Error::Null(_) => (1, "NullError"),
        Error::InvalidArgument(_) => (2, "InvalidArgumentError"),
        Error::InvalidMesh(_) => (3, "InvalidMeshError"),
        Error::TooLarge(_) => (4, "TooLargeError"),
        Error::BufferTooSmall(_) => (5, "BufferTooSmallError"),
        Error::Io(_) => (6, "LdfIOError"),
        Error::Format(_) => (7, "FormatError"),
        Error::Numerical(_) => (8, "NumericalError"),
        Error::Cancelled(_) => (9, "CancelledError"),
        Error::Unsupported(_) => (11, "UnsupportedVersionError"),
    }
}

fn error_of(py: Python<'_>, class: &str, message: &str) -> PyErr {
    match py
        .import("ldf.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((message,)))
    {
        Ok(value) => PyErr::from_value(value),
        Err(e) => e,
    }
}

fn to_py(py: Python<'_>, e: Error) -> PyErr {
    let (_, class) = status_and_class(&e);
    error_of(py, class, e.message())
}

fn panic_error(py: Python<'_>) -> PyErr {
    error_of(
        py,
        "PanicError",
        "internal error: libldf panicked (please report it with the input that caused it)",
    )
}

/// The status code of a library error class name (the tests compare with ldf.h).
#[pyfunction]
fn _status_codes(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let d = PyDict::new(py);
    for e in [
        Error::Null(String::new()),
        Error::InvalidArgument(String::new()),
        Error::InvalidMesh(String::new()),
        Error::TooLarge(String::new()),
        Error::BufferTooSmall(String::new()),
        Error::Io(String::new()),
        Error::Format(String::new()),
        Error::Numerical(String::new()),
        Error::Cancelled(String::new()),
        Error::Unsupported(String::new()),
    ] {
        let (s, c) = status_and_class(&e);
        d.set_item(c, s)?;
    }
    d.set_item("PanicError", 10)?;
    Ok(d)
}

// ---------------------------------------------------------------------------------------
// The pool, progress and cancellation.

static POOL: RwLock<Option<Arc<rayon::ThreadPool>>> = RwLock::new(None);

fn build_pool(threads: usize) -> Result<rayon::ThreadPool, Error> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("ldf-py-{i}"))
        .build()
        .map_err(|e| Error::InvalidArgument(format!("cannot start {threads} threads: {e}")))
}

fn pool() -> Result<Arc<rayon::ThreadPool>, Error> {
    if let Some(p) = POOL.read().unwrap_or_else(|e| e.into_inner()).as_ref() {
        return Ok(p.clone());
    }
    let mut slot = POOL.write().unwrap_or_else(|e| e.into_inner());
    if slot.is_none() {
        *slot = Some(Arc::new(build_pool(0)?));
    }
    Ok(slot.as_ref().expect("just set").clone())
}

/// Sets how many worker threads libldf's computations use: ``n >= 1``, or 0 for the
/// default (``RAYON_NUM_THREADS`` if set, else one per core). Calls already running
/// finish on their threads. Results do not depend on the thread count.
#[pyfunction]
fn set_num_threads(py: Python<'_>, n: usize) -> PyResult<()> {
    if n > 1024 {
        return Err(to_py(
            py,
            Error::InvalidArgument(format!("{n} threads requested; at most 1024 (0: default)")),
        ));
    }
    let fresh = Arc::new(build_pool(n).map_err(|e| to_py(py, e))?);
    *POOL.write().unwrap_or_else(|e| e.into_inner()) = Some(fresh);
    Ok(())
}

/// The number of worker threads libldf's computations run on.
#[pyfunction]
fn num_threads(py: Python<'_>) -> PyResult<usize> {
    Ok(pool().map_err(|e| to_py(py, e))?.current_num_threads())
}

/// The progress sink handed to the library: calls the Python callable (with the GIL),
/// remembers an exception it raised, and says stop once a cancel was asked for.
struct Sink<'a> {
    callback: Option<&'a Py<PyAny>>,
    cancel: &'a AtomicBool,
    error: &'a Mutex<Option<PyErr>>,
}

impl Progress for Sink<'_> {
    fn report(&self, fraction: f64) -> bool {
        if self.cancel.load(Ordering::Relaxed) {
            return false;
        }
        let Some(cb) = self.callback else {
            return true;
        };
        Python::with_gil(|py| match cb.call1(py, (fraction,)) {
            Ok(v) => {
                // Only an explicit False cancels (None, the usual return, goes on).
                let stop = v.bind(py).is_instance_of::<pyo3::types::PyBool>()
                    && !v.bind(py).is_truthy().unwrap_or(true);
                if stop {
                    self.cancel.store(true, Ordering::Relaxed);
                }
                !stop
            }
            Err(e) => {
                self.error
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .get_or_insert(e);
                self.cancel.store(true, Ordering::Relaxed);
                false
            }
        })
    }
}

/// A progress object: a callable taking the fraction done, or a tqdm-like bar (an
/// object with `update` and `total`), made callable here.
fn progress_callable(
    py: Python<'_>,
    progress: Option<Bound<'_, PyAny>>,
) -> PyResult<Option<Py<PyAny>>> {
    let Some(p) = progress else { return Ok(None) };
    if p.is_none() {
        return Ok(None);
    }
    if p.is_callable() {
        return Ok(Some(p.unbind()));
    }
    if p.hasattr("update")? && p.hasattr("total")? {
        let f = py
            .import("ldf._progress")?
            .getattr("bar_callback")?
            .call1((p,))?;
        return Ok(Some(f.unbind()));
    }
    Err(PyTypeError::new_err(
        "progress must be a callable taking the fraction done (0..1), or a tqdm bar",
    ))
}

/// Runs `job` on the pool with the GIL released, the calling thread checking for
/// signals every 50 ms; maps the outcome to Python.
fn run<R: Send>(
    py: Python<'_>,
    progress: Option<&Py<PyAny>>,
    job: impl FnOnce(&dyn Progress) -> Result<R, Error> + Send,
) -> PyResult<R> {
    let cancel = AtomicBool::new(false);
    let error: Mutex<Option<PyErr>> = Mutex::new(None);
    let pool = pool().map_err(|e| to_py(py, e))?;
    let outcome = {
        let sink = Sink {
            callback: progress,
            cancel: &cancel,
            error: &error,
        };
        let sink = &sink;
        let (cancel, error) = (&cancel, &error);
        py.allow_threads(move || {
            std::thread::scope(|s| {
                let (tx, rx) = mpsc::channel::<()>();
                let worker = s.spawn(move || {
                    let r = pool.install(|| job(sink));
                    let _ = tx.send(());
                    r
                });
                loop {
                    match rx.recv_timeout(Duration::from_millis(50)) {
                        Err(mpsc::RecvTimeoutError::Timeout) => {
                            if let Err(e) = Python::with_gil(|py| py.check_signals()) {
                                error
                                    .lock()
                                    .unwrap_or_else(|p| p.into_inner())
                                    .get_or_insert(e);
                                cancel.store(true, Ordering::Relaxed);
                            }
                        }
                        _ => break,
                    }
                }
                worker.join()
            })
        })
    };
    let raised = error.into_inner().unwrap_or_else(|p| p.into_inner());
    match outcome {
        // A KeyboardInterrupt (or a callback's exception) that came too late to stop
        // the work is still raised: it must not be lost.
        Ok(Ok(r)) => match raised {
            Some(pe) => Err(pe),
            None => Ok(r),
        },
        Ok(Err(e)) => Err(match (raised, &e) {
            (Some(pe), Error::Cancelled(_)) => pe,
            _ => to_py(py, e),
        }),
        Err(_) => Err(panic_error(py)),
    }
}

// ---------------------------------------------------------------------------------------
// numpy in and out.

fn as_ndarray<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyUntypedArray>> {
    if let Ok(a) = obj.downcast::<PyUntypedArray>() {
        return Ok(a.clone());
    }
    let a = py.import("numpy")?.getattr("asarray")?.call1((obj,))?;
    Ok(a.downcast_into::<PyUntypedArray>()?)
}

fn dtype_name(a: &Bound<'_, PyUntypedArray>) -> String {
    a.dtype()
        .str()
        .map(|s| s.to_string())
        .unwrap_or_else(|_| "?".into())
}

/// The values of a 2-d array of `T` in row-major order, whatever its strides.
fn rows<T: Element + Copy>(
    a: &Bound<'_, PyUntypedArray>,
    cols: usize,
    what: &str,
) -> PyResult<Vec<T>> {
    let a = a.downcast::<PyArrayDyn<T>>()?.readonly();
    let v = a.as_array();
    if v.ndim() != 2 || v.shape()[1] != cols {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (n, {cols}), got {:?}",
            v.shape()
        )));
    }
    Ok(match v.as_slice() {
        Some(s) => s.to_vec(),
        None => v.iter().copied().collect(),
    })
}

enum Positions {
    F64(Vec<f64>),
    F32(Vec<f32>),
}

fn read_positions(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Positions> {
    let a = as_ndarray(py, obj)?;
    if a.ndim() != 2 || a.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "vertices must have shape (n, 3), got {:?}",
            a.shape()
        )));
    }
    let dt = a.dtype();
    if dt.is_equiv_to(&numpy::dtype::<f64>(py)) {
        Ok(Positions::F64(rows::<f64>(&a, 3, "vertices")?))
    } else if dt.is_equiv_to(&numpy::dtype::<f32>(py)) {
        Ok(Positions::F32(rows::<f32>(&a, 3, "vertices")?))
    } else {
        Err(PyTypeError::new_err(format!(
            "vertices must be float32 or float64, got dtype {}",
            dtype_name(&a)
        )))
    }
}

/// Indices of any integer dtype, checked to fit `u32`.
fn read_indices(
    py: Python<'_>,
    obj: &Bound<'_, PyAny>,
    cols: Option<usize>,
    what: &str,
) -> PyResult<Vec<u32>> {
    let a = as_ndarray(py, obj)?;
    match cols {
        Some(c) if a.ndim() != 2 || a.shape()[1] != c => {
            return Err(PyValueError::new_err(format!(
                "{what} must have shape (m, {c}), got {:?}",
                a.shape()
            )))
        }
        None if a.ndim() != 1 => {
            return Err(PyValueError::new_err(format!(
                "{what} must be one-dimensional, got shape {:?}",
                a.shape()
            )))
        }
        _ => {}
    }
    let flat: Vec<i128> = {
        macro_rules! take {
            ($($t:ty),*) => {{
                $(
                    if a.dtype().is_equiv_to(&numpy::dtype::<$t>(py)) {
                        let r = a.downcast::<PyArrayDyn<$t>>()?.readonly();
                        let v = r.as_array();
                        Some(v.iter().map(|&x| x as i128).collect::<Vec<i128>>())
                    } else
                )*
                { None }
            }};
        }
        match take!(i32, i64, u32, u64, i16, u16, i8, u8) {
            Some(v) => v,
            None => {
                return Err(PyTypeError::new_err(format!(
                    "{what} must be an integer array (int32, int64, uint32, ...), got dtype {}",
                    dtype_name(&a)
                )))
            }
        }
    };
    flat.iter()
        .map(|&x| {
            u32::try_from(x).map_err(|_| {
                PyValueError::new_err(format!("{what}: index {x} is negative or above 2^32 - 1"))
            })
        })
        .collect()
}

/// A read-only numpy view of `data` (rows x cols) whose memory `owner` keeps alive.
fn view2<'py, T: Element>(
    owner: &Bound<'py, PyAny>,
    data: &[T],
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let v = ArrayView2::from_shape((rows, cols), data)
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    // SAFETY: `data` lives in a frozen (immutable) pyclass that `owner` is: it is never
    // moved or written while the owner lives, and the array holds a reference to the
    // owner as its base. The array is marked read-only below.
    let a = unsafe { PyArray2::borrow_from_array(&v, owner.clone()) };
    a.getattr("flags")?.setattr("writeable", false)?;
    Ok(a)
}

fn view1<'py, T: Element>(
    owner: &Bound<'py, PyAny>,
    data: &[T],
) -> PyResult<Bound<'py, PyArray1<T>>> {
    let v = ArrayView1::from(data);
    // SAFETY: as in `view2`.
    let a = unsafe { PyArray1::borrow_from_array(&v, owner.clone()) };
    a.getattr("flags")?.setattr("writeable", false)?;
    Ok(a)
}

fn owned2<'py, T: Element>(
    py: Python<'py>,
    data: Vec<T>,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let rows = data.len() / cols.max(1);
    PyArray1::from_vec(py, data).reshape([rows, cols])
}

// ---------------------------------------------------------------------------------------
// Mesh.

/// A validated, cleaned, immutable triangle mesh.
///
/// ``Mesh(vertices, faces)`` takes an ``(n, 3)`` float32 or float64 array and an
/// ``(m, 3)`` integer array (any order or strides; copied). Cleaning drops repeated-index,
/// zero-area and duplicate triangles, unreferenced vertices and all but the largest
/// component; ``report`` says what it did. Per-vertex outputs are in the caller's
/// numbering (``input_vertex_count`` rows), NaN at vertices cleaning left out.
#[pyclass(frozen, module = "ldf._ldf")]
struct Mesh {
    mesh: RsMesh,
}

impl Mesh {
    /// Caller vertex ids to working ids, refusing out-of-range or left-out ones.
    fn working(&self, py: Python<'_>, ids: &[u32], what: &str) -> PyResult<Vec<u32>> {
        let n = self.mesh.input_vertex_count();
        ids.iter()
            .map(|&v| {
                if v as usize >= n {
                    return Err(to_py(
                        py,
                        Error::InvalidArgument(format!(
                            "{what} {v} is out of range (the mesh has {n} vertices)"
                        )),
                    ));
                }
                self.mesh.working_index(v as usize).ok_or_else(|| {
                    to_py(
                        py,
                        Error::InvalidArgument(format!(
                            "{what} {v} was left out by cleaning ({:?})",
                            self.mesh.vertex_status()[v as usize]
                        )),
                    )
                })
            })
            .collect()
    }

    fn per_vertex<'py>(
        &self,
        py: Python<'py>,
        working: &[f64],
        cols: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let out = self.mesh.scatter_to_input(working, cols);
        if cols == 1 {
            Ok(PyArray1::from_vec(py, out).into_any())
        } else {
            Ok(owned2(py, out, cols)?.into_any())
        }
    }
}

#[pymethods]
impl Mesh {
    #[new]
    fn new(
        py: Python<'_>,
        vertices: &Bound<'_, PyAny>,
        faces: &Bound<'_, PyAny>,
    ) -> PyResult<Mesh> {
        let positions = read_positions(py, vertices)?;
        let triangles = read_indices(py, faces, Some(3), "faces")?;
        let mesh = run(py, None, move |_| match &positions {
            Positions::F64(p) => RsMesh::new(p, &triangles),
            Positions::F32(p) => RsMesh::from_f32(p, &triangles),
        })?;
        Ok(Mesh { mesh })
    }

    /// Reads an OFF, PLY or OBJ file (by extension), in the file's vertex numbering.
    #[staticmethod]
    fn read(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Mesh> {
        let mesh = run(py, None, move |_| RsMesh::read(&path))?;
        Ok(Mesh { mesh })
    }

    /// Vertices of the working (cleaned) mesh.
    #[getter]
    fn vertex_count(&self) -> usize {
        self.mesh.vertex_count()
    }
    /// Triangles of the working mesh.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.mesh.triangle_count()
    }
    /// Vertices the caller passed in: the length of every per-vertex output.
    #[getter]
    fn input_vertex_count(&self) -> usize {
        self.mesh.input_vertex_count()
    }
    #[getter]
    fn input_triangle_count(&self) -> usize {
        self.mesh.input_triangle_count()
    }

    /// What cleaning did, and the working mesh's topology, as a dict.
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = self.mesh.report();
        let d = PyDict::new(py);
        d.set_item("input_vertices", r.input_vertices)?;
        d.set_item("input_triangles", r.input_triangles)?;
        d.set_item("vertices", r.vertices)?;
        d.set_item("triangles", r.triangles)?;
        d.set_item("repeated_index_triangles", r.repeated_index_triangles)?;
        d.set_item("zero_area_triangles", r.zero_area_triangles)?;
        d.set_item("duplicate_triangles", r.duplicate_triangles)?;
        d.set_item("unreferenced_vertices", r.unreferenced_vertices)?;
        d.set_item("components", r.components)?;
        d.set_item("dropped_component_vertices", r.dropped_component_vertices)?;
        d.set_item("dropped_component_triangles", r.dropped_component_triangles)?;
        d.set_item("edges", r.edges)?;
        d.set_item("boundary_edges", r.boundary_edges)?;
        d.set_item("boundary_loops", r.boundary_loops)?;
        d.set_item("nonmanifold_edges", r.nonmanifold_edges)?;
        d.set_item("nonmanifold_vertices", r.nonmanifold_vertices)?;
        d.set_item(
            "inconsistently_oriented_edges",
            r.inconsistently_oriented_edges,
        )?;
        d.set_item("euler_characteristic", r.euler_characteristic)?;
        d.set_item("untouched", r.is_untouched())?;
        d.set_item("closed_manifold", r.is_closed_manifold())?;
        Ok(d)
    }

    /// Per input vertex: 0 kept, 1 unreferenced, 2 on a dropped component (uint8).
    #[getter]
    fn vertex_status<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        let v: Vec<u8> = self
            .mesh
            .vertex_status()
            .iter()
            .map(|&s| s.into())
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// Per input triangle: 0 kept, 1 repeated index, 2 zero area, 3 duplicate,
    /// 4 dropped component (uint8).
    #[getter]
    fn triangle_status<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u8>> {
        let v: Vec<u8> = self
            .mesh
            .triangle_status()
            .iter()
            .map(|&s| s.into())
            .collect();
        PyArray1::from_vec(py, v)
    }

    /// Per working vertex, its id in the caller's numbering (uint32).
    #[getter]
    fn to_input<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.mesh.to_input())
    }

    /// The working vertices' positions, ``(vertex_count, 3)`` float64.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        owned2(py, self.mesh.positions().as_flattened().to_vec(), 3)
    }

    /// The working triangles, ``(triangle_count, 3)`` uint32, in working vertex ids.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<u32>>> {
        owned2(py, self.mesh.triangles().as_flattened().to_vec(), 3)
    }

    /// Total surface area.
    #[getter]
    fn area(&self) -> f64 {
        self.mesh.total_area()
    }

    /// Geodesic distance (heat method) from every vertex to the nearest of ``sources``
    /// (caller's ids), per input vertex (NaN where left out).
    fn geodesic<'py>(
        &self,
        py: Python<'py>,
        sources: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let ids = read_indices(py, sources, None, "sources")?;
        let ids = self.working(py, &ids, "source")?;
        let mesh = &self.mesh;
        let d = run(py, None, move |_| mesh.geodesic_distance(&ids))?;
        self.per_vertex(py, &d, 1)
    }

    /// The scale-invariant heat kernel signature (the default SI-HKS parameters, on
    /// ``k`` eigenpairs), ``(input_vertex_count, 6)``.
    #[pyo3(signature = (k = 100, progress = None))]
    fn sihks<'py>(
        &self,
        py: Python<'py>,
        k: usize,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cb = progress_callable(py, progress)?;
        let mesh = &self.mesh;
        let params = ldf::spectrum::signatures::SihksParams::default();
        let cols = params.frequencies;
        let d = run(py, cb.as_ref(), move |p| {
            mesh.sihks(k.min(mesh.vertex_count()), &params, p)
        })?;
        self.per_vertex(py, &d, cols)
    }

    /// The average geodesic distance (area-weighted mean 1) from ``samples`` farthest
    /// point samples, per input vertex.
    #[pyo3(signature = (samples = 400, seed = 0, progress = None))]
    fn agd<'py>(
        &self,
        py: Python<'py>,
        samples: usize,
        seed: u64,
        progress: Option<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cb = progress_callable(py, progress)?;
        let mesh = &self.mesh;
        let a = run(py, cb.as_ref(), move |p| {
            mesh.agd(samples.min(mesh.vertex_count()), seed, p)
        })?;
        self.per_vertex(py, &a.values, 1)
    }

    fn __repr__(&self) -> String {
        format!(
            "ldf.Mesh({} vertices, {} triangles; input {} vertices)",
            self.mesh.vertex_count(),
            self.mesh.triangle_count(),
            self.mesh.input_vertex_count()
        )
    }
}

// ---------------------------------------------------------------------------------------
// Features.

/// Features of some vertices of a mesh, with what matching needs (the points' geodesic
/// distances, the diameter, positions and normals) when extracted with geometry.
/// Arrays are read-only views into the features' memory.
#[pyclass(frozen, module = "ldf._ldf")]
struct Features {
    features: RsFeatures,
    /// The points in the caller's numbering.
    input_vertices: Vec<u32>,
}

fn kind_name(k: Option<FeatureKind>) -> &'static str {
    match k {
        Some(FeatureKind::Ldf) => "ldf",
        Some(FeatureKind::LgaBof) => "lgabof",
        Some(FeatureKind::Sihks) => "sihks",
        None => "unknown",
    }
}

fn parse_kind(py: Python<'_>, s: &str) -> PyResult<Option<FeatureKind>> {
    match s {
        "ldf" => Ok(Some(FeatureKind::Ldf)),
        "lgabof" => Ok(Some(FeatureKind::LgaBof)),
        "sihks" => Ok(Some(FeatureKind::Sihks)),
        "unknown" => Ok(None),
        _ => Err(to_py(
            py,
            Error::InvalidArgument(format!("kind {s:?}: use \"ldf\", \"lgabof\" or \"sihks\"")),
        )),
    }
}

fn f64_rows(py: Python<'_>, obj: &Bound<'_, PyAny>, cols: usize, what: &str) -> PyResult<Vec<f64>> {
    let a = as_ndarray(py, obj)?;
    let a = py
        .import("numpy")?
        .getattr("asarray")?
        .call1((a, "float64"))?
        .downcast_into::<PyUntypedArray>()?;
    rows::<f64>(&a, cols, what)
}

#[pymethods]
impl Features {
    /// Features rebuilt from their arrays (as ``ldf.batch`` saves them): ``data``
    /// ``(n, dim)`` float32, ``vertices`` (n,) the points in the caller's numbering;
    /// with geometry also ``distances`` ``(n, n)``, ``diameter``, ``positions`` and
    /// ``normals`` ``(n, 3)``. ``model_id`` and ``kind`` let matching refuse features of
    /// different models. Without a spectral basis (ZoomOut needs the mesh's).
    #[staticmethod]
    #[pyo3(signature = (data, vertices, distances = None, diameter = 0.0, positions = None, normals = None, model_id = 0, kind = "unknown"))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        py: Python<'_>,
        data: &Bound<'_, PyAny>,
        vertices: &Bound<'_, PyAny>,
        distances: Option<&Bound<'_, PyAny>>,
        diameter: f64,
        positions: Option<&Bound<'_, PyAny>>,
        normals: Option<&Bound<'_, PyAny>>,
        model_id: u64,
        kind: &str,
    ) -> PyResult<Features> {
        let kind = parse_kind(py, kind)?;
        let a = as_ndarray(py, data)?;
        if a.ndim() != 2 {
            return Err(PyValueError::new_err("data must have shape (n, dim)"));
        }
        let (n, dim) = (a.shape()[0], a.shape()[1]);
        if !a.dtype().is_equiv_to(&numpy::dtype::<f32>(py)) {
            return Err(PyTypeError::new_err(format!(
                "data must be float32 (features are), got dtype {}",
                dtype_name(&a)
            )));
        }
        let data = rows::<f32>(&a, dim, "data")?;
        let verts = read_indices(py, vertices, None, "vertices")?;
        if verts.len() != n {
            return Err(PyValueError::new_err(format!(
                "{} vertices for {n} feature rows",
                verts.len()
            )));
        }
        let distances = match distances {
            Some(d) => f64_rows(py, d, n, "distances")?,
            None => Vec::new(),
        };
        let frames = |o: Option<&Bound<'_, PyAny>>, what: &str| -> PyResult<Vec<[f64; 3]>> {
            match o {
                Some(x) => {
                    let v = f64_rows(py, x, 3, what)?;
                    if v.len() != 3 * n {
                        return Err(PyValueError::new_err(format!("{what} must have {n} rows")));
                    }
                    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
                }
                None => Ok(Vec::new()),
            }
        };
        let positions = frames(positions, "positions")?;
        let normals = frames(normals, "normals")?;
        if distances.len() != 0 && distances.len() != n * n {
            return Err(PyValueError::new_err(format!(
                "distances must be ({n}, {n})"
            )));
        }
        Ok(Features {
            features: RsFeatures {
                vertices: verts.clone(),
                dim,
                data,
                distances,
                diameter,
                positions,
                normals,
                basis: None,
                model_id,
                kind,
            },
            input_vertices: verts,
        })
    }

    fn __len__(&self) -> usize {
        self.features.len()
    }
    /// Values per feature point.
    #[getter]
    fn dim(&self) -> usize {
        self.features.dim
    }
    /// ``"ldf"``, ``"lgabof"``, ``"sihks"`` (or ``"unknown"``).
    #[getter]
    fn kind(&self) -> &'static str {
        kind_name(self.features.kind)
    }
    /// The id (content hash) of the model that made them; 0 when unknown.
    #[getter]
    fn model_id(&self) -> u64 {
        self.features.model_id
    }
    #[getter]
    fn has_geometry(&self) -> bool {
        self.features.has_geometry()
    }
    #[getter]
    fn has_basis(&self) -> bool {
        self.features.basis.is_some()
    }
    /// ``(n, dim)`` float32, a read-only view.
    #[getter]
    fn data<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let f = &slf.get().features;
        view2(slf.as_any(), &f.data, f.len(), f.dim)
    }
    /// The feature points in the caller's vertex numbering, (n,) uint32 (a view).
    #[getter]
    fn vertices<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().input_vertices)
    }
    /// The feature points as working (cleaned mesh) vertex ids, (n,) uint32.
    #[getter]
    fn working_vertices<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().features.vertices)
    }
    /// ``(n, n)`` float64 symmetrized geodesic distances between the points (empty
    /// ``(0, 0)`` without geometry).
    #[getter]
    fn distances<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = &slf.get().features;
        let n = if f.has_geometry() { f.len() } else { 0 };
        view2(slf.as_any(), &f.distances, n, n)
    }
    /// The mesh's geodesic diameter estimate (0 without geometry).
    #[getter]
    fn diameter(&self) -> f64 {
        self.features.diameter
    }
    /// ``(n, 3)`` float64 positions of the points (``(0, 3)`` without geometry).
    #[getter]
    fn positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = &slf.get().features;
        view2(
            slf.as_any(),
            f.positions.as_flattened(),
            f.positions.len(),
            3,
        )
    }
    /// ``(n, 3)`` float64 unit outward normals at the points.
    #[getter]
    fn normals<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let f = &slf.get().features;
        view2(slf.as_any(), f.normals.as_flattened(), f.normals.len(), 3)
    }
    fn __repr__(&self) -> String {
        format!(
            "ldf.Features({} points x {}, kind {}, geometry {})",
            self.features.len(),
            self.features.dim,
            kind_name(self.features.kind),
            self.features.has_geometry()
        )
    }
}

// ---------------------------------------------------------------------------------------
// Model.

/// A trained model: codebook (scaling + words) and the network on its LGA-BoFs.
#[pyclass(frozen, module = "ldf._ldf")]
struct Model {
    model: RsModel,
}

#[pymethods]
impl Model {
    /// Loads a model file (refusing a truncated, corrupted or newer one).
    #[staticmethod]
    fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Model> {
        let model = run(py, None, move |_| RsModel::load(&path))?;
        Ok(Model { model })
    }

    /// A model from the bytes of a model file.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Model> {
        let data = data.to_vec();
        let model = run(py, None, move |_| RsModel::from_bytes(&data))?;
        Ok(Model { model })
    }

    /// Writes the model file.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let m = &self.model;
        run(py, None, move |_| m.save(&path))
    }

    /// Trains a model on ``meshes`` (the library's defaults, with these overrides):
    /// ``words`` codebook words (K), ``samples`` feature points per shape, ``hidden``
    /// the network's layer sizes, ``epochs`` per layer. Progress: codebook 0-40%, bags
    /// 40-60%, network 60-100%.
    #[staticmethod]
    #[pyo3(signature = (meshes, *, words = None, samples = None, seed = None, hidden = None, epochs = None, progress = None))]
    #[allow(clippy::too_many_arguments)]
    fn train(
        py: Python<'_>,
        meshes: Vec<Py<Mesh>>,
        words: Option<usize>,
        samples: Option<usize>,
        seed: Option<u64>,
        hidden: Option<Vec<usize>>,
        epochs: Option<usize>,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Model> {
        let cb = progress_callable(py, progress)?;
        let mut params = ModelParams::default();
        if let Some(k) = words {
            params.codebook.clustering.k = k;
        }
        if let Some(s) = samples {
            params.samples = s;
        }
        if let Some(s) = seed {
            params.seed = s;
        }
        if let Some(h) = hidden {
            params.dbn.hidden = h;
        }
        if let Some(e) = epochs {
            params.dbn.epochs = e;
        }
        let refs: Vec<&RsMesh> = meshes.iter().map(|m| &m.get().mesh).collect();
        let model = run(py, cb.as_ref(), move |p| RsModel::train(&refs, &params, p))?;
        Ok(Model { model })
    }

    /// Features of ``mesh``: at ``points`` (caller's vertex ids) or, by default, at the
    /// model's farthest point samples. ``kind``: ``"ldf"`` (the network's output),
    /// ``"lgabof"`` (its input) or ``"sihks"``. ``geometry``: also the points' geodesic
    /// distances, positions and normals (spectral matching, the orientation test and
    /// symmetry need them). ``basis``: keep the mesh's spectral basis (ZoomOut).
    #[pyo3(signature = (mesh, points = None, *, kind = "ldf", geometry = true, basis = false, progress = None))]
    #[allow(clippy::too_many_arguments)]
    fn extract(
        &self,
        py: Python<'_>,
        mesh: &Mesh,
        points: Option<&Bound<'_, PyAny>>,
        kind: &str,
        geometry: bool,
        basis: bool,
        progress: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Features> {
        let cb = progress_callable(py, progress)?;
        let kind = parse_kind(py, kind)?.ok_or_else(|| {
            to_py(
                py,
                Error::InvalidArgument("kind \"unknown\" cannot be extracted".into()),
            )
        })?;
        let points = match points {
            Some(p) if !p.is_none() => {
                let ids = read_indices(py, p, None, "points")?;
                Some(mesh.working(py, &ids, "feature point")?)
            }
            _ => None,
        };
        let params = ExtractParams {
            kind,
            geometry,
            basis,
        };
        let (m, rs_mesh) = (&self.model, &mesh.mesh);
        let features = run(py, cb.as_ref(), move |p| {
            m.extract_with(rs_mesh, points.as_deref(), &params, p)
        })?;
        let to_input = rs_mesh.to_input();
        let input_vertices = features
            .vertices
            .iter()
            .map(|&v| to_input[v as usize])
            .collect();
        Ok(Features {
            features,
            input_vertices,
        })
    }

    /// Values per feature (the network's last layer).
    #[getter]
    fn feature_dim(&self) -> usize {
        self.model.feature_dim()
    }
    /// Feature points per shape (farthest point samples).
    #[getter]
    fn samples(&self) -> usize {
        self.model.samples
    }
    /// Codebook words (K).
    #[getter]
    fn words(&self) -> usize {
        self.model.codebook.size()
    }
    /// The model's id: a 64-bit content hash, the same after save and load.
    #[getter]
    fn id(&self) -> u64 {
        self.model.id()
    }
    fn __repr__(&self) -> String {
        format!(
            "ldf.Model(K = {}, {} samples, {}-d features, id {:016x})",
            self.model.codebook.size(),
            self.model.samples,
            self.model.feature_dim(),
            self.model.id()
        )
    }
}

// ---------------------------------------------------------------------------------------
// Matching.

/// Correspondences between two shapes' feature points: ``source[i]`` (a row of the first
/// shape's features) to ``target[i]`` (of the second), with ``confidence`` in [0, 1];
/// ``source_vertices``/``target_vertices`` are the same points in the meshes' caller
/// numbering.
#[pyclass(frozen, module = "ldf._ldf")]
struct Matches {
    source: Vec<u32>,
    target: Vec<u32>,
    confidence: Vec<f64>,
    source_vertices: Vec<u32>,
    target_vertices: Vec<u32>,
}

impl Matches {
    fn of(m: &[Match], a: &[u32], b: &[u32]) -> Matches {
        Matches {
            source: m.iter().map(|x| x.source).collect(),
            target: m.iter().map(|x| x.target).collect(),
            confidence: m.iter().map(|x| x.confidence).collect(),
            source_vertices: m.iter().map(|x| a[x.source as usize]).collect(),
            target_vertices: m.iter().map(|x| b[x.target as usize]).collect(),
        }
    }
}

#[pymethods]
impl Matches {
    fn __len__(&self) -> usize {
        self.source.len()
    }
    #[getter]
    fn source<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().source)
    }
    #[getter]
    fn target<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().target)
    }
    #[getter]
    fn confidence<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view1(slf.as_any(), &slf.get().confidence)
    }
    #[getter]
    fn source_vertices<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().source_vertices)
    }
    #[getter]
    fn target_vertices<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        view1(slf.as_any(), &slf.get().target_vertices)
    }
    fn __repr__(&self) -> String {
        format!("ldf.Matches({} correspondences)", self.source.len())
    }
}

fn match_params(
    py: Python<'_>,
    method: &str,
    orient: bool,
    zoomout: bool,
) -> PyResult<MatchParams> {
    let method = match method {
        "raw" => MatchMethod::Raw,
        "mutual" => MatchMethod::Mutual,
        "spectral" => MatchMethod::Spectral,
        _ => {
            return Err(to_py(
                py,
                Error::InvalidArgument(format!(
                    "method {method:?}: use \"raw\", \"mutual\" or \"spectral\""
                )),
            ))
        }
    };
    Ok(MatchParams {
        method,
        orient: orient.then(OrientParams::default),
        zoomout: zoomout.then(ZoomOutParams::default),
        ..MatchParams::default()
    })
}

fn need_geometry(py: Python<'_>, f: &RsFeatures, name: &str, what: &str) -> PyResult<()> {
    if f.has_geometry() {
        Ok(())
    } else {
        Err(to_py(
            py,
            Error::InvalidArgument(format!(
                "{what} needs the points' geometry: {name} was extracted without it \
                 (geometry=True)"
            )),
        ))
    }
}

/// [`need_geometry`] for each of a collection's features, named `features[i]`.
fn need_geometry_each<'f>(
    py: Python<'_>,
    features: impl IntoIterator<Item = &'f RsFeatures>,
    what: &str,
) -> PyResult<()> {
    for (i, f) in features.into_iter().enumerate() {
        need_geometry(py, f, &format!("features[{i}]"), what)?;
    }
    Ok(())
}

/// Matches the feature points of ``a`` to those of ``b`` (the library's
/// ``match_points``, as ``ldf_match``): ``method`` ``"raw"`` (nearest feature, the
/// default), ``"mutual"`` or ``"spectral"``; ``orient`` the orientation refinement (on
/// by default; needs geometry), ``zoomout`` the ZoomOut refinement (needs both
/// features extracted with ``basis=True``). Refuses features of different models or
/// kinds.
#[pyfunction(name = "match")]
#[pyo3(signature = (a, b, *, method = "raw", orient = true, zoomout = false))]
fn match_(
    py: Python<'_>,
    a: &Features,
    b: &Features,
    method: &str,
    orient: bool,
    zoomout: bool,
) -> PyResult<Matches> {
    let mp = match_params(py, method, orient, zoomout)?;
    let (fa, fb) = (&a.features, &b.features);
    check_same_source(fa, fb).map_err(|e| to_py(py, e))?;
    if mp.method == MatchMethod::Spectral {
        need_geometry(py, fa, "a", "spectral matching")?;
        need_geometry(py, fb, "b", "spectral matching")?;
    }
    if mp.orient.is_some() {
        need_geometry(py, fa, "a", "the orientation test (orient=True)")?;
        need_geometry(py, fb, "b", "the orientation test (orient=True)")?;
    }
    let m = run(py, None, move |_| {
        match_points(&fa.point_set(), &fb.point_set(), &mp)
    })?;
    Ok(Matches::of(&m, &a.input_vertices, &b.input_vertices))
}

/// Intrinsic symmetry on one shape: pairs of feature points that are each other's
/// nearest feature among the points farther than ``exclusion`` (a fraction of the
/// diameter) from themselves (as ``ldf_symmetry``). Needs geometry.
#[pyfunction]
#[pyo3(signature = (features, exclusion = 0.08))]
fn symmetry(py: Python<'_>, features: &Features, exclusion: f64) -> PyResult<Matches> {
    let f = &features.features;
    need_geometry(py, f, "features", "symmetry")?;
    let m = run(py, None, move |_| {
        symmetric_pairs(&f.point_set(), exclusion)
    })?;
    Ok(Matches::of(
        &m,
        &features.input_vertices,
        &features.input_vertices,
    ))
}

/// Cycle-consistent matching of a collection (as ``ldf_match_collection``): every pair
/// of ``pairs`` (index pairs into ``features``; default every ordered pair) matched as
/// ``match`` does, then the maps voted by their agreement through the other shapes.
/// Returns one ``Matches`` per pair, in order.
#[pyfunction]
#[pyo3(signature = (features, pairs = None, *, method = "raw", orient = true, zoomout = false, tolerance = 0.08, rounds = 8, vote_rounds = 1, progress = None))]
#[allow(clippy::too_many_arguments)]
fn match_collection<'py>(
    py: Python<'py>,
    features: Vec<Py<Features>>,
    pairs: Option<Vec<(usize, usize)>>,
    method: &str,
    orient: bool,
    zoomout: bool,
    tolerance: f64,
    rounds: usize,
    vote_rounds: usize,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyList>> {
    let cb = progress_callable(py, progress)?;
    let mp = match_params(py, method, orient, zoomout)?;
    let shapes: Vec<&Features> = features.iter().map(|f| f.get()).collect();
    need_geometry_each(
        py,
        shapes.iter().map(|f| &f.features),
        "cycle-consistent matching",
    )?;
    let pairs = pairs.unwrap_or_else(|| every_ordered_pair(shapes.len()));
    let cycle = CycleParams {
        tolerance,
        rounds,
        vote_rounds,
    };
    let all: Vec<&RsFeatures> = shapes.iter().map(|f| &f.features).collect();
    let list = pairs.clone();
    let found = run(py, cb.as_ref(), move |p| {
        match_collection_features(&all, &list, &mp, &cycle, p)
    })?;
    let out = PyList::empty(py);
    for (m, &(x, y)) in found.maps.iter().zip(&pairs) {
        out.append(Matches::of(
            m,
            &shapes[x].input_vertices,
            &shapes[y].input_vertices,
        ))?;
    }
    Ok(out)
}

/// Every ordered pair `(x, y)`, `x != y`, of `n` shapes: the collection calls' default.
pub(crate) fn every_ordered_pair(n: usize) -> Vec<(usize, usize)> {
    (0..n)
        .flat_map(|x| (0..n).filter(move |&y| y != x).map(move |y| (x, y)))
        .collect()
}

/// The library version, ``major * 10000 + minor * 100 + patch``.
#[pyfunction]
fn version() -> u32 {
    ldf::VERSION
}

#[pymodule]
fn _ldf(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Mesh>()?;
    m.add_class::<Features>()?;
    m.add_class::<Model>()?;
    m.add_class::<Matches>()?;
    m.add_class::<dense::DenseMap>()?;
    m.add_class::<recognition::Recognizer>()?;
    m.add_function(wrap_pyfunction!(dense::match_dense, m)?)?;
    m.add_function(wrap_pyfunction!(dense::match_collection_dense, m)?)?;
    m.add("LEFT_OUT", ldf::matching::dense::LEFT_OUT)?;
    m.add_function(wrap_pyfunction!(match_, m)?)?;
    m.add_function(wrap_pyfunction!(symmetry, m)?)?;
    m.add_function(wrap_pyfunction!(match_collection, m)?)?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    m.add_function(wrap_pyfunction!(_status_codes, m)?)?;
    Ok(())
}
