//! Geodesic distances, farthest point sampling, the diameter and the AGD of an
//! `LdfMesh`. Vertex ids in and out are the caller's; distances are in the mesh's units.

use std::ffi::c_void;

use super::args::{out_ptr, read_params, slice, slice_mut};
use super::mesh::{mesh_ref, write_rows, LdfMesh};
use super::progress::{progress_sink, LdfProgressFn};
use super::status::{guard, guard_here, LdfStatus};
use crate::error::{Error, Result};
use crate::geodesic::sampling::Fps;
use crate::Mesh;

/// Sampling-based geodesic queries: how many farthest point samples, from which seed,
/// and a progress/cancel callback. Fill with `ldf_geodesic_params_default`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfGeodesicParams {
    /// Farthest point samples; 0 (the default) = 400, or the kept vertex count if smaller.
    pub n_samples: usize,
    /// Fixes the first sample (the vertex farthest from a seeded random vertex). Default 0.
    pub seed: u64,
    /// Called while the samples and their fields are computed (NULL = no reports).
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
}

fn default_params() -> LdfGeodesicParams {
    LdfGeodesicParams {
        n_samples: 0,
        seed: 0,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
    }
}

/// Fills `*out` with the defaults (400 samples or fewer, seed 0, no callback).
/// NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_geodesic_params_default(out: *mut LdfGeodesicParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// The caller's source ids as working ids, each checked.
unsafe fn working_sources(mesh: &Mesh, sources: *const u32, n_sources: usize) -> Result<Vec<u32>> {
    // SAFETY: the caller's promise, passed on.
    unsafe { working_ids(mesh, sources, n_sources, "sources", "source") }
}

/// The caller's vertex ids (the argument `name`, each a `what`: "source", "feature
/// point") as working ids, each checked: in range, and kept by cleaning.
pub(crate) unsafe fn working_ids(
    mesh: &Mesh,
    ids: *const u32,
    n_ids: usize,
    name: &str,
    what: &str,
) -> Result<Vec<u32>> {
    // SAFETY: the caller promises n_ids ids at `ids`.
    let ids = unsafe { slice(ids, n_ids, name)? };
    if ids.is_empty() {
        return Err(Error::InvalidArgument(format!("no {name} given (count 0)")));
    }
    let n = mesh.input_vertex_count();
    ids.iter()
        .map(|&v| {
            if v as usize >= n {
                return Err(Error::InvalidArgument(format!(
                    "{what} {v} is out of range: the mesh has {n} vertices"
                )));
            }
            mesh.working_index(v as usize).ok_or_else(|| {
                Error::InvalidArgument(format!(
                    "{what} {v} was left out by cleaning (unreferenced, or in a dropped \
                     component): nothing is defined there"
                ))
            })
        })
        .collect()
}

/// Runs the sampling `params` asks for (NULL = defaults).
unsafe fn sampling(mesh: &Mesh, params: *const LdfGeodesicParams) -> Result<std::sync::Arc<Fps>> {
    // SAFETY: see `request`.
    let (samples, seed, sink) = unsafe { request(mesh, params)? };
    mesh.sampling(samples, seed, sink.as_ref())
}

/// What `params` (NULL = defaults) asks for: the sample count (0 = the default), the
/// seed and the progress sink.
unsafe fn request(
    mesh: &Mesh,
    params: *const LdfGeodesicParams,
) -> Result<(usize, u64, Box<dyn crate::progress::Progress>)> {
    // SAFETY: see `read_params`.
    let p = unsafe { read_params(params, default_params())? };
    let samples = if p.n_samples == 0 {
        mesh.default_sample_count()
    } else {
        p.n_samples
    };
    Ok((
        samples,
        p.seed,
        progress_sink(p.progress, p.progress_user_data),
    ))
}

/// Geodesic distance from every vertex to the nearest of `sources` (caller ids) by the
/// heat method (Crane et al. 2013; time step = mean edge length squared; averaged
/// Neumann and Dirichlet solutions on meshes with boundary): `out` receives
/// `ldf_mesh_vertex_count(mesh)` values, 0 at the sources, NaN at left-out vertices
/// (a dropped component has no path to the kept one). The factorization is done once
/// per mesh and cached. Mean error against exact polyhedral geodesics: about 1.3% on
/// SCAPE, 3% on TOSCA david. Empty, out-of-range or left-out source:
/// `LDF_ERR_INVALID_ARG`.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_geodesic(
    mesh: *const LdfMesh,
    sources: *const u32,
    n_sources: usize,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: the caller's arrays, checked by the helpers.
        let ids = unsafe { working_sources(m, sources, n_sources)? };
        out_ptr(out, "out")?;
        let d = m.geodesic_distance(&ids)?;
        // SAFETY: the caller promises the documented output size.
        unsafe { write_rows(m, &d, 1, out) }
    })
}

/// Geodesic distance to the nearest of `sources` by fast marching (first order, obtuse
/// corners unfolded), stopped at `radius` (`INFINITY` = the whole mesh): `out` receives
/// `ldf_mesh_vertex_count(mesh)` values, `INFINITY` where the front did not reach
/// within `radius`, NaN at left-out vertices. The accurate local distance behind the
/// geodesic balls; cheap when `radius` is small. `radius` NaN or negative:
/// `LDF_ERR_INVALID_ARG`.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_geodesic_local(
    mesh: *const LdfMesh,
    sources: *const u32,
    n_sources: usize,
    radius: f64,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: the caller's arrays, checked by the helpers.
        let ids = unsafe { working_sources(m, sources, n_sources)? };
        out_ptr(out, "out")?;
        if radius.is_nan() || radius < 0.0 {
            return Err(Error::InvalidArgument(format!(
                "radius is {radius}: use a distance >= 0, or INFINITY for the whole mesh"
            )));
        }
        let geo = m.local_geodesics();
        let mut ws = geo.workspace();
        let seeds: Vec<(u32, f64)> = ids.iter().map(|&v| (v, 0.0)).collect();
        geo.march(&mut ws, &seeds, radius)?;
        let d: Vec<f64> = (0..m.vertex_count() as u32)
            .map(|v| {
                let x = ws.distance(v);
                if x <= radius {
                    x
                } else {
                    f64::INFINITY
                }
            })
            .collect();
        // SAFETY: the caller promises the documented output size.
        unsafe { write_rows(m, &d, 1, out) }
    })
}

/// Farthest point sampling: the first sample is the vertex farthest from vertex
/// `splitmix64(seed) mod n` (working order), each next one the vertex farthest from
/// those chosen (fast marching; ties to the lowest id). `out` receives `n_samples` caller
/// vertex ids, in the order chosen, none repeated. Deterministic for a seed, whatever
/// the thread count. Computes no distance fields (and caches nothing) unless the mesh
/// already holds that sampling from `ldf_mesh_fps_fields`. `n_samples` 0 or above the
/// kept vertex count: `LDF_ERR_INVALID_ARG`.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_fps(
    mesh: *const LdfMesh,
    n_samples: usize,
    seed: u64,
    out: *mut u32,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        out_ptr(out, "out")?;
        let samples = m.farthest_points(n_samples, seed)?;
        // SAFETY: the caller promises n_samples writable ids.
        let ids = unsafe { slice_mut(out, samples.len(), "out")? };
        write_ids(m, &samples, ids);
        Ok(())
    })
}

/// Working vertex ids as the caller's.
fn write_ids(mesh: &Mesh, working: &[u32], out: &mut [u32]) {
    let to_input = mesh.to_input();
    for (o, &s) in out.iter_mut().zip(working) {
        *o = to_input[s as usize];
    }
}

/// The shared start of the sampling queries: the mesh, a checked output pointer, and
/// the (cached) sampling `params` asks for.
unsafe fn sampled<'a, T>(
    mesh: *const LdfMesh,
    params: *const LdfGeodesicParams,
    out: *mut T,
    out_name: &str,
) -> Result<(&'a Mesh, std::sync::Arc<Fps>)> {
    let m = mesh_ref(mesh, "mesh")?;
    out_ptr(out, out_name)?;
    // SAFETY: see `sampling`.
    let fps = unsafe { sampling(m, params)? };
    Ok((m, fps))
}

/// Farthest point sampling as `ldf_mesh_fps`, with `params` (NULL = defaults; with
/// `n_samples == 0` the count is 400 or the kept vertex count if smaller) and optional
/// outputs: `samples` (`n_samples` caller ids), `fields` (NULL or `n_samples x
/// ldf_mesh_vertex_count(mesh)`, row `i` the heat-method distance from sample `i`, NaN at
/// left-out vertices) and `cell_areas` (NULL or `n_samples`: each sample's geodesic
/// Voronoi cell area; they sum to the kept area). The result is cached per mesh for the
/// latest `(n_samples, seed)`. Memory: `n_samples x n` floats (84 MB at 400 x 52k).
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_fps_fields(
    mesh: *const LdfMesh,
    params: *const LdfGeodesicParams,
    samples: *mut u32,
    fields: *mut f64,
    cell_areas: *mut f64,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller's pointers, checked by the helpers.
        let (m, fps) = unsafe { sampled(mesh, params, samples, "samples")? };
        let k = fps.samples.len();
        // SAFETY: the caller promises the documented output sizes.
        unsafe {
            write_ids(m, &fps.samples, slice_mut(samples, k, "samples")?);
            if !cell_areas.is_null() {
                slice_mut(cell_areas, k, "cell_areas")?.copy_from_slice(&fps.cell_areas);
            }
            if !fields.is_null() {
                let rows = m.input_vertex_count();
                let n = m.vertex_count();
                let total = k.checked_mul(rows).ok_or_else(|| {
                    Error::TooLarge(format!("{k} x {rows} field values overflow"))
                })?;
                let out = slice_mut(fields, total, "fields")?;
                let f = fps.fields.as_ref().expect("the cached sampling has fields");
                let mut row = vec![0.0; n];
                for (i, dst) in out.chunks_exact_mut(rows).enumerate() {
                    for (r, &v) in row.iter_mut().zip(&f[i * n..(i + 1) * n]) {
                        *r = v as f64;
                    }
                    m.scatter_to_input_into(&row, 1, dst);
                }
            }
        }
        Ok(())
    })
}

/// The `n_samples x n_samples` geodesic distances between the farthest point samples of
/// `params` (NULL = defaults), row-major in sample order: `(d_ij + d_ji) / 2` from the
/// samples' heat-method fields, 0 on the diagonal, exactly symmetric.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_sample_distances(
    mesh: *const LdfMesh,
    params: *const LdfGeodesicParams,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller's pointers, checked by the helper.
        let (m, fps) = unsafe { sampled(mesh, params, out, "out")? };
        let (k, n) = (fps.samples.len(), m.vertex_count());
        let f = fps.fields.as_ref().expect("the cached sampling has fields");
        let total = k
            .checked_mul(k)
            .ok_or_else(|| Error::TooLarge(format!("{k} x {k} sample distances overflow")))?;
        // SAFETY: the caller promises k x k doubles.
        let out = unsafe { slice_mut(out, total, "out")? };
        for i in 0..k {
            for j in 0..k {
                let dij = f[i * n + fps.samples[j] as usize] as f64;
                let dji = f[j * n + fps.samples[i] as usize] as f64;
                out[i * k + j] = if i == j { 0.0 } else { 0.5 * (dij + dji) };
            }
        }
        Ok(())
    })
}

/// The geodesic diameter `D` (the unit of every radius and error in LDF): the largest
/// distance in the heat-method fields of the farthest point samples of `params` (NULL =
/// defaults: 400 samples, seed 0). The second sample is the end of a double sweep, so
/// this is at least the double-sweep value; it estimates the true diameter from below,
/// up to the heat method's error (about 1-3%).
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_geodesic_diameter(
    mesh: *const LdfMesh,
    params: *const LdfGeodesicParams,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller's pointers, checked by the helper.
        let (_, fps) = unsafe { sampled(mesh, params, out, "out")? };
        // SAFETY: checked non-NULL and aligned by `sampled`.
        unsafe { slice_mut(out, 1, "out")?[0] = fps.diameter };
        Ok(())
    })
}

/// The modified average geodesic distance of every vertex (Bu et al. 2014, §3.1): the
/// area-weighted mean geodesic distance to the rest of the shape divided by its
/// area-weighted mean over the shape, so its area-weighted mean is 1; invariant to
/// isometries and scaling. Estimated from the 400 (or fewer) farthest point samples,
/// weighted by their Voronoi areas (about 1% from the all-pairs value). `out` receives
/// `ldf_mesh_vertex_count(mesh)` values, NaN at left-out vertices.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_agd(mesh: *const LdfMesh, out: *mut f64) -> LdfStatus {
    // SAFETY: NULL params are the defaults; the rest is the caller's promise.
    guard(|| unsafe { agd_into(mesh, std::ptr::null(), out) })
}

/// As `ldf_mesh_agd`, with the sampling of `params` (NULL = defaults) and its progress
/// callback.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_agd_with_params(
    mesh: *const LdfMesh,
    params: *const LdfGeodesicParams,
    out: *mut f64,
) -> LdfStatus {
    // SAFETY: the caller's promise, passed on.
    guard(|| unsafe { agd_into(mesh, params, out) })
}

unsafe fn agd_into(
    mesh: *const LdfMesh,
    params: *const LdfGeodesicParams,
    out: *mut f64,
) -> Result<()> {
    let m = mesh_ref(mesh, "mesh")?;
    out_ptr(out, "out")?;
    // SAFETY: see `request`.
    let (samples, seed, sink) = unsafe { request(m, params)? };
    let agd = m.agd(samples, seed, sink.as_ref())?;
    // SAFETY: the caller promises the documented output size.
    unsafe { write_rows(m, &agd.values, 1, out) }
}
