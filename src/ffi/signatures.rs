//! Spectral signatures (HKS, SI-HKS, WKS) of an `LdfMesh`, the parameter structs that
//! choose them, and the progress/cancel callback of the eigen-solve behind them.

use std::ffi::c_void;

use super::args::{read_params, slice, slice_mut};
use super::mesh::{mesh_ref, write_rows, LdfMesh};
use super::progress::{progress_sink, LdfProgressFn};
use super::status::{guard, guard_here, LdfStatus};
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::spectrum::signatures::DEFAULT_REFERENCE_AREA;
use crate::spectrum::{SihksDerivative, SihksParams};
use crate::Mesh;

/// The `SI-HKS` signal: the analytic derivative of `log h` in `tau` (Bronstein's).
pub const LDF_SIHKS_ANALYTIC: i32 = 0;
/// The `SI-HKS` signal: the forward difference of `log h` (`N - 1` samples).
pub const LDF_SIHKS_FORWARD_DIFFERENCE: i32 = 1;

/// The spectrum behind a signature. Fill with `ldf_spectrum_params_default` and change
/// what you need.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfSpectrumParams {
    /// Eigenpairs used; 0 (the default) = 100, or the kept vertex count if smaller.
    pub k: usize,
    /// Called during the eigen-solve (NULL = no reports). Not called when the mesh's
    /// cache already holds the spectrum.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
}

/// SI-HKS parameters (`method.md` §1). Fill with `ldf_sihks_params_default`; the
/// defaults are the paper's grid with libldf's documented choices.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfSihksParams {
    /// The spectrum: `k` and the progress callback.
    pub spectrum: LdfSpectrumParams,
    /// Base of `t = alpha^tau`, > 1. Default 2.
    pub alpha: f64,
    /// First `tau`. Default 1.
    pub tau_start: f64,
    /// Last `tau` (included when on the grid). Default 20.
    pub tau_end: f64,
    /// `tau` step. Default 0.2 (96 samples).
    pub tau_step: f64,
    /// `|DFT|` bins returned: the row width of the output. Default 6.
    pub frequencies: usize,
    /// `LDF_SIHKS_ANALYTIC` (default) or `LDF_SIHKS_FORWARD_DIFFERENCE`.
    pub derivative: i32,
    /// Nonzero: return bins `0 .. frequencies - 1` (DC kept); 0 (default): `1 .. frequencies`.
    pub keep_dc: i32,
    /// Eigenvalues are rescaled to a mesh of this area before sampling, which makes the
    /// descriptor scale-invariant and fits the `tau` window to any mesh's units. Default
    /// 2e4. 0 = raw units, as the paper (suits TOSCA's units only).
    pub reference_area: f64,
}

fn default_spectrum() -> LdfSpectrumParams {
    LdfSpectrumParams {
        k: 0,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
    }
}

pub(crate) fn default_sihks() -> LdfSihksParams {
    let d = SihksParams::default();
    LdfSihksParams {
        spectrum: default_spectrum(),
        alpha: d.alpha,
        tau_start: d.tau_start,
        tau_end: d.tau_end,
        tau_step: d.tau_step,
        frequencies: d.frequencies,
        derivative: LDF_SIHKS_ANALYTIC,
        keep_dc: 0,
        reference_area: DEFAULT_REFERENCE_AREA,
    }
}

/// Fills `*out` with the defaults (k automatic, no progress callback).
/// NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_spectrum_params_default(out: *mut LdfSpectrumParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_spectrum() };
        Ok(())
    })
}

/// Fills `*out` with the SI-HKS defaults: alpha 2, tau 1..20 step 0.2, 6 frequencies,
/// analytic derivative, DC dropped, reference area 2e4, k automatic.
/// NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_sihks_params_default(out: *mut LdfSihksParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: as above.
        unsafe { slice_mut(out, 1, "out")?[0] = default_sihks() };
        Ok(())
    })
}

/// The effective `k` and progress sink of a spectrum request on `mesh`.
fn spectrum_request(mesh: &Mesh, p: &LdfSpectrumParams) -> (usize, Box<dyn Progress>) {
    let k = if p.k == 0 {
        100.min(mesh.vertex_count())
    } else {
        p.k
    };
    (k, progress_sink(p.progress, p.progress_user_data))
}

pub(crate) fn sihks_params(p: &LdfSihksParams) -> Result<SihksParams> {
    let derivative = match p.derivative {
        LDF_SIHKS_ANALYTIC => SihksDerivative::Analytic,
        LDF_SIHKS_FORWARD_DIFFERENCE => SihksDerivative::ForwardDifference,
        other => {
            return Err(Error::InvalidArgument(format!(
                "derivative is {other}: use LDF_SIHKS_ANALYTIC (0) or \
                 LDF_SIHKS_FORWARD_DIFFERENCE (1)"
            )))
        }
    };
    let reference_area = if p.reference_area == 0.0 {
        None
    } else {
        Some(p.reference_area)
    };
    Ok(SihksParams {
        alpha: p.alpha,
        tau_start: p.tau_start,
        tau_end: p.tau_end,
        tau_step: p.tau_step,
        frequencies: p.frequencies,
        derivative,
        keep_dc: p.keep_dc != 0,
        reference_area,
    })
}

/// As `ldf_mesh_spectrum`, with `k` and a progress/cancel callback from `params`
/// (NULL = defaults: k automatic, no callback). `eigenvalues` receives `k` values (`k`
/// as resolved: with `params->k == 0`, 100 or the kept vertex count if smaller).
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_spectrum_with_params(
    mesh: *const LdfMesh,
    params: *const LdfSpectrumParams,
    eigenvalues: *mut f64,
    eigenvectors: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: see `read_params`.
        let p = unsafe { read_params(params, default_spectrum())? };
        super::args::out_ptr(eigenvalues, "eigenvalues")?;
        let (k, sink) = spectrum_request(m, &p);
        let pairs = m.spectrum_with_progress(k, sink.as_ref())?;
        // SAFETY: the caller promises k doubles (and, if non-NULL, rows x k).
        unsafe {
            slice_mut(eigenvalues, k, "eigenvalues")?.copy_from_slice(&pairs.eigenvalues);
            if !eigenvectors.is_null() {
                write_rows(m, &pairs.eigenvectors, k, eigenvectors)?;
            }
        }
        Ok(())
    })
}

/// The scale-invariant heat kernel signature of every vertex: `out` receives
/// `ldf_mesh_vertex_count(mesh) x params->frequencies` values (6 with NULL params),
/// row-major, caller numbering, NaN rows for left-out vertices. The spectrum is computed
/// once per mesh and cached. Bad parameters: `LDF_ERR_INVALID_ARG` with the reason;
/// cancelled: `LDF_ERR_CANCELLED`. Nothing is written on failure.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_sihks(
    mesh: *const LdfMesh,
    params: *const LdfSihksParams,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: see `read_params`.
        let p = unsafe { read_params(params, default_sihks())? };
        super::args::out_ptr(out, "out")?;
        let rust = sihks_params(&p)?;
        let (k, sink) = spectrum_request(m, &p.spectrum);
        let rows = m.sihks(k, &rust, sink.as_ref())?;
        // SAFETY: the caller promises the documented output size.
        unsafe { write_rows(m, &rows, p.frequencies, out) }
    })
}

/// The heat kernel signature `h(x, t) = sum_k exp(-lambda_k t) phi_k(x)^2` at the
/// caller's `n_times` times (each finite and > 0, in the mesh's own units: `t` scales
/// as area): `out` receives `ldf_mesh_vertex_count(mesh) x n_times` values, row-major,
/// caller numbering, NaN rows for left-out vertices. `params`: the spectrum (NULL =
/// defaults). Evaluated in log space, so it never underflows to 0.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_hks(
    mesh: *const LdfMesh,
    times: *const f64,
    n_times: usize,
    params: *const LdfSpectrumParams,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: see `read_params`; `times` holds n_times doubles by the caller's promise.
        let (p, times) = unsafe {
            (
                read_params(params, default_spectrum())?,
                slice(times, n_times, "times")?,
            )
        };
        super::args::out_ptr(out, "out")?;
        let (k, sink) = spectrum_request(m, &p);
        let rows = m.hks(k, times, sink.as_ref())?;
        // SAFETY: the caller promises the documented output size.
        unsafe { write_rows(m, &rows, n_times, out) }
    })
}

/// The wave kernel signature at `n_energies` log-spaced energies (Aubry et al. 2011, as
/// pyFM's scaled `auto_WKS`): `out` receives `ldf_mesh_vertex_count(mesh) x n_energies`
/// values, row-major, caller numbering, NaN rows for left-out vertices.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_wks(
    mesh: *const LdfMesh,
    n_energies: usize,
    params: *const LdfSpectrumParams,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: see `read_params`.
        let p = unsafe { read_params(params, default_spectrum())? };
        super::args::out_ptr(out, "out")?;
        let (k, sink) = spectrum_request(m, &p);
        let rows = m.wks(k, n_energies, sink.as_ref())?;
        // SAFETY: the caller promises the documented output size.
        unsafe { write_rows(m, &rows, n_energies, out) }
    })
}
