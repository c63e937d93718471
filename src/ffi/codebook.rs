//! The `LdfCodebook` handle: training from meshes or caller descriptors, its file, and
//! the LGA-BoF of a mesh's feature points.

use std::ffi::{c_char, c_void};

use super::args::{capacity, out_ptr, path_arg, read_params, slice, slice_mut};
use super::geodesic::working_ids;
use super::mesh::{mesh_ref, LdfMesh};
use super::progress::{progress_sink, LdfProgressFn};
use super::signatures::{default_sihks, sihks_params, LdfSihksParams};
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::codebook::descriptor::{DescriptorKind, DescriptorParams};
use crate::codebook::kmeans::{ClusterMethod, ClusterParams};
use crate::codebook::quantize::DEFAULT_K_BOF;
use crate::codebook::{Codebook, CodebookParams};
use crate::error::{Error, Result};
use crate::geodesic::DEFAULT_SAMPLES;
use crate::lgabof::{bof_len, BofWeighting, LgaBofParams, DEFAULT_NODES_PER_BALL};

/// Descriptor: SI-HKS then modified AGD (`frequencies + 1` columns). The paper's.
pub const LDF_DESCRIPTOR_SIHKS_AGD: i32 = 0;
/// Descriptor: SI-HKS alone.
pub const LDF_DESCRIPTOR_SIHKS: i32 = 1;
/// Descriptor: WKS (`wks_energies` columns) then modified AGD.
pub const LDF_DESCRIPTOR_WKS_AGD: i32 = 2;
/// Descriptor: WKS alone.
pub const LDF_DESCRIPTOR_WKS: i32 = 3;
/// Descriptor: columns the caller computes (`ldf_codebook_train_descriptors`); reported
/// by `ldf_codebook_descriptor` only.
pub const LDF_DESCRIPTOR_CUSTOM: i32 = 4;

/// Words by Minkowski weighted k-means from the anomalous-pattern initialization.
pub const LDF_CLUSTER_IMWK: i32 = 0;
/// Words by Euclidean k-means++ and Lloyd iterations (for comparison).
pub const LDF_CLUSTER_KMEANS_PP: i32 = 1;

/// The most words K of a codebook (`LdfCodebookParams.n_words`, and a loaded file's):
/// each LGA-BoF holds `K (K + 1) / 2` floats, 8.4 MB per feature point at the cap.
// A literal, so cbindgen can emit it; a test ties it to the Rust constant.
pub const LDF_MAX_CODEBOOK_WORDS: usize = 2048;

/// LGA-BoF terms weighted by the vertices' areas (stable under remeshing).
pub const LDF_BOF_AREA: i32 = 0;
/// LGA-BoF terms weighted 1 each, as the paper.
pub const LDF_BOF_PLAIN: i32 = 1;

/// A trained vocabulary of geometric words: descriptor parameters, scaling, words and
/// their feature weights, `sigma_min`, `k_BoF`. Made by `ldf_codebook_train`,
/// `ldf_codebook_train_descriptors` or `ldf_codebook_load`; released by
/// `ldf_codebook_free`. Immutable: any number of threads may use one at once.
pub struct LdfCodebook {
    magic: u64,
    codebook: Codebook,
}

const LIVE: u64 = 0x4c44_4643_4f44_4521; // "LDFCODE!"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

/// How `ldf_codebook_train` works. Fill with `ldf_codebook_params_default`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfCodebookParams {
    /// Number of words K, 2 to `LDF_MAX_CODEBOOK_WORDS`. Default 100 (the paper's).
    pub n_words: usize,
    /// `LDF_DESCRIPTOR_SIHKS_AGD` (default), `_SIHKS`, `_WKS_AGD` or `_WKS`.
    pub descriptor: i32,
    /// The SI-HKS parameters; `sihks.spectrum.k` is the number of eigenpairs (0 = 100,
    /// or fewer on small meshes; at most 1000); `sihks.spectrum.progress` is not called
    /// (use `progress` below).
    pub sihks: LdfSihksParams,
    /// WKS energies, for the WKS descriptors, 1 to 1000. Default 6.
    pub wks_energies: usize,
    /// Farthest point samples of the AGD estimate (1 to 4000), and their seed. Default
    /// 400 and 0 (the mesh caches that sampling; the LGA-BoF's geodesic diameter comes
    /// from it).
    pub agd_samples: usize,
    /// The seed of the AGD estimate's farthest point samples (see `agd_samples`).
    /// Default 0.
    pub agd_seed: u64,
    /// `LDF_CLUSTER_IMWK` (default) or `LDF_CLUSTER_KMEANS_PP`.
    pub method: i32,
    /// Minkowski exponent (distance and weight exponent), in [1, 16]. Default 2.
    pub beta: f64,
    /// Cap on the clustering's assignment passes. Default 100.
    pub max_iterations: usize,
    /// Seed of the clustering and of the per-shape row sampling. Default 0.
    pub seed: u64,
    /// Descriptor rows clustered per shape (uniform draw without replacement); 0 (the
    /// default) = every vertex. The scaling always uses every vertex.
    pub max_points_per_shape: usize,
    /// Soft quantization width: `theta ~ exp(-|x - c|^2 / (k_bof sigma_min^2))`. Default 1.
    pub k_bof: f64,
    /// Called during training with the fraction done (NULL = no reports); return
    /// nonzero to cancel (`LDF_ERR_CANCELLED`, no codebook made).
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
}

/// How `ldf_mesh_lgabof` works. Fill with `ldf_lgabof_params_default`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfLgaBofParams {
    /// Ball radius as a fraction of the geodesic diameter D, in (0, 1]. Default 0.08.
    pub radius: f64,
    /// Kernel `exp(-k_gd g / D)` on in-ball geodesics. Default 10.
    pub k_gd: f64,
    /// `LDF_BOF_AREA` (default) or `LDF_BOF_PLAIN`.
    pub weighting: i32,
    /// Anchors per ball of the in-ball distance estimate (see the README); 0 = every
    /// vertex an anchor, the exact sum (quadratic cost). Default 24.
    pub nodes_per_ball: usize,
    /// Called while the mesh's descriptor is computed (NULL = no reports); return
    /// nonzero to cancel.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
}

pub(crate) fn default_codebook_params() -> LdfCodebookParams {
    let c = ClusterParams::default();
    let d = DescriptorParams::default();
    LdfCodebookParams {
        n_words: c.k,
        descriptor: LDF_DESCRIPTOR_SIHKS_AGD,
        sihks: default_sihks(),
        wks_energies: d.wks_energies,
        agd_samples: DEFAULT_SAMPLES,
        agd_seed: 0,
        method: LDF_CLUSTER_IMWK,
        beta: c.beta,
        max_iterations: c.max_iterations,
        seed: 0,
        max_points_per_shape: 0,
        k_bof: DEFAULT_K_BOF,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
    }
}

pub(crate) fn default_lgabof_params() -> LdfLgaBofParams {
    let d = LgaBofParams::default();
    LdfLgaBofParams {
        radius: d.radius,
        k_gd: d.k_gd,
        weighting: LDF_BOF_AREA,
        nodes_per_ball: DEFAULT_NODES_PER_BALL,
        progress: None,
        progress_user_data: std::ptr::null_mut(),
    }
}

/// Fills `*out` with the codebook defaults. NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_params_default(out: *mut LdfCodebookParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_codebook_params() };
        Ok(())
    })
}

/// Fills `*out` with the LGA-BoF defaults. NULL `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_lgabof_params_default(out: *mut LdfLgaBofParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: as above.
        unsafe { slice_mut(out, 1, "out")?[0] = default_lgabof_params() };
        Ok(())
    })
}

pub(crate) fn codebook_params(
    p: &LdfCodebookParams,
    custom_dim: Option<usize>,
) -> Result<CodebookParams> {
    let kind = match (custom_dim, p.descriptor) {
        (Some(dim), _) => DescriptorKind::Custom(dim),
        (None, LDF_DESCRIPTOR_SIHKS_AGD) => DescriptorKind::SihksAgd,
        (None, LDF_DESCRIPTOR_SIHKS) => DescriptorKind::Sihks,
        (None, LDF_DESCRIPTOR_WKS_AGD) => DescriptorKind::WksAgd,
        (None, LDF_DESCRIPTOR_WKS) => DescriptorKind::Wks,
        (None, other) => {
            return Err(Error::InvalidArgument(format!(
                "descriptor is {other}: use LDF_DESCRIPTOR_SIHKS_AGD (0), _SIHKS (1), \
                 _WKS_AGD (2) or _WKS (3)"
            )))
        }
    };
    let method = match p.method {
        LDF_CLUSTER_IMWK => ClusterMethod::MinkowskiWeighted,
        LDF_CLUSTER_KMEANS_PP => ClusterMethod::KMeansPlusPlus,
        other => {
            return Err(Error::InvalidArgument(format!(
                "method is {other}: use LDF_CLUSTER_IMWK (0) or LDF_CLUSTER_KMEANS_PP (1)"
            )))
        }
    };
    if p.n_words > LDF_MAX_CODEBOOK_WORDS {
        return Err(Error::InvalidArgument(format!(
            "n_words is {}: at most LDF_MAX_CODEBOOK_WORDS = {LDF_MAX_CODEBOOK_WORDS} (each \
             LGA-BoF holds K (K + 1) / 2 values)",
            p.n_words
        )));
    }
    Ok(CodebookParams {
        descriptor: DescriptorParams {
            kind,
            spectrum_k: if p.sihks.spectrum.k == 0 {
                100
            } else {
                p.sihks.spectrum.k
            },
            sihks: sihks_params(&p.sihks)?,
            wks_energies: p.wks_energies,
            agd_samples: p.agd_samples,
            agd_seed: p.agd_seed,
        },
        clustering: ClusterParams {
            k: p.n_words,
            method,
            beta: p.beta,
            max_iterations: p.max_iterations,
            seed: p.seed,
            ..ClusterParams::default()
        },
        max_points_per_shape: p.max_points_per_shape,
        sample_seed: p.seed,
        k_bof: p.k_bof,
    })
}

pub(crate) fn lgabof_params(p: &LdfLgaBofParams) -> Result<LgaBofParams> {
    let weighting = match p.weighting {
        LDF_BOF_AREA => BofWeighting::Area,
        LDF_BOF_PLAIN => BofWeighting::Plain,
        other => {
            return Err(Error::InvalidArgument(format!(
                "weighting is {other}: use LDF_BOF_AREA (0) or LDF_BOF_PLAIN (1)"
            )))
        }
    };
    let params = LgaBofParams {
        radius: p.radius,
        k_gd: p.k_gd,
        weighting,
        nodes_per_ball: (p.nodes_per_ball > 0).then_some(p.nodes_per_ball),
    };
    params.validate()?;
    Ok(params)
}

pub(crate) fn codebook_ref<'a>(cb: *const LdfCodebook, name: &str) -> Result<&'a Codebook> {
    if cb.is_null() {
        return Err(Error::Null(format!("{name} is NULL")));
    }
    // SAFETY: non-NULL; the caller promises it came from libldf; the tag check catches
    // the common case of a freed handle.
    let handle = unsafe { &*cb };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(format!(
            "{name} is not a live LdfCodebook (already freed, or not a codebook)"
        )));
    }
    Ok(&handle.codebook)
}

pub(crate) fn hand_out(codebook: Codebook, out: *mut *mut LdfCodebook) {
    let boxed = Box::new(LdfCodebook {
        magic: LIVE,
        codebook,
    });
    // SAFETY: `out` was checked non-NULL and aligned by the caller of this function.
    unsafe { *out = Box::into_raw(boxed) };
}

/// Trains a codebook on `n_meshes` meshes (`params` NULL = defaults): each mesh's
/// descriptor (computed and cached on the mesh, meshes in parallel), the scaling on
/// every vertex, the words by clustering. Errors: NULL pointers, no meshes, bad
/// parameters (`LDF_ERR_INVALID_ARG`), fewer distinct descriptor rows than words,
/// `LDF_ERR_NUMERICAL` if the eigen-solve fails, `LDF_ERR_CANCELLED`. `*out` is written
/// only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_train(
    meshes: *const *const LdfMesh,
    n_meshes: usize,
    params: *const LdfCodebookParams,
    out: *mut *mut LdfCodebook,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises n_meshes pointers at `meshes`, and a params struct.
        let (handles, p) = unsafe {
            (
                slice(meshes, n_meshes, "meshes")?,
                read_params(params, default_codebook_params())?,
            )
        };
        let meshes = handles
            .iter()
            .enumerate()
            .map(|(i, &m)| mesh_ref(m, &format!("meshes[{i}]")))
            .collect::<Result<Vec<_>>>()?;
        let cp = codebook_params(&p, None)?;
        let sink = progress_sink(p.progress, p.progress_user_data);
        hand_out(Codebook::train(&meshes, &cp, sink.as_ref())?, out);
        Ok(())
    })
}

/// Trains a codebook on caller-computed descriptors: `n_sets` row-major blocks, block
/// `i` at `descriptors[i]` with `n_rows[i]` rows of `dim` finite values (one block per
/// training shape). `params->descriptor` is ignored (the codebook's descriptor is
/// "custom"); use it with `ldf_mesh_lgabof_descriptors`.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_train_descriptors(
    descriptors: *const *const f64,
    n_rows: *const usize,
    n_sets: usize,
    dim: usize,
    params: *const LdfCodebookParams,
    out: *mut *mut LdfCodebook,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        if dim == 0 {
            return Err(Error::InvalidArgument("dim is 0".into()));
        }
        // SAFETY: the caller promises n_sets pointers and counts, and a params struct.
        let (ptrs, counts, p) = unsafe {
            (
                slice(descriptors, n_sets, "descriptors")?,
                slice(n_rows, n_sets, "n_rows")?,
                read_params(params, default_codebook_params())?,
            )
        };
        let mut blocks = Vec::with_capacity(n_sets);
        for (i, (&ptr, &rows)) in ptrs.iter().zip(counts).enumerate() {
            let len = rows.checked_mul(dim).ok_or_else(|| {
                Error::TooLarge(format!("n_rows[{i}] = {rows} rows of {dim} overflow"))
            })?;
            // SAFETY: the caller promises n_rows[i] * dim values at descriptors[i].
            blocks.push(unsafe { slice(ptr, len, &format!("descriptors[{i}]"))? });
        }
        let cp = codebook_params(&p, Some(dim))?;
        let sink = progress_sink(p.progress, p.progress_user_data);
        hand_out(
            Codebook::train_on_descriptors(&blocks, dim, &cp, sink.as_ref())?,
            out,
        );
        Ok(())
    })
}

/// Writes the codebook to `path` (a safetensors file; see the README for its tensors
/// and metadata), atomically: a temporary file renamed into place.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_save(
    codebook: *const LdfCodebook,
    path: *const c_char,
) -> LdfStatus {
    guard(|| {
        let cb = codebook_ref(codebook, "codebook")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        cb.save(path)
    })
}

/// Reads a codebook file. Truncated, corrupted, foreign or inconsistent files:
/// `LDF_ERR_FORMAT`; a newer format version: `LDF_ERR_UNSUPPORTED_VERSION`; unreadable:
/// `LDF_ERR_IO`.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_load(
    path: *const c_char,
    out: *mut *mut LdfCodebook,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        hand_out(Codebook::load(path)?, out);
        Ok(())
    })
}

/// Frees a codebook. NULL is a no-op; a second free is caught in the common case (what is
/// and is not detected: `LDF_ERR_INVALID_ARG`).
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_free(codebook: *mut LdfCodebook) {
    guard_or_here((), || {
        if codebook.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from libldf; the tag check refuses the
        // commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*codebook).magic != LIVE {
                return;
            }
            (*codebook).magic = FREED;
            drop(Box::from_raw(codebook));
        }
    })
}

/// The number of words K (0 for NULL or a dead handle).
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_size(codebook: *const LdfCodebook) -> usize {
    guard_or_here(0, || {
        codebook_ref(codebook, "codebook").map_or(0, |c| c.size())
    })
}

/// Descriptor columns per vertex (0 for NULL or a dead handle).
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_dim(codebook: *const LdfCodebook) -> usize {
    guard_or_here(0, || {
        codebook_ref(codebook, "codebook").map_or(0, |c| c.dim())
    })
}

/// Values per LGA-BoF: K (K + 1) / 2 (5050 for K = 100; 0 for NULL).
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_bof_len(codebook: *const LdfCodebook) -> usize {
    guard_or_here(0, || {
        codebook_ref(codebook, "codebook").map_or(0, |c| bof_len(c.size()))
    })
}

/// The codebook's descriptor, an `LDF_DESCRIPTOR_*` value (-1 for NULL).
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_descriptor(codebook: *const LdfCodebook) -> i32 {
    guard_or_here(-1, || {
        codebook_ref(codebook, "codebook").map_or(-1, |c| match c.descriptor.kind {
            DescriptorKind::SihksAgd => LDF_DESCRIPTOR_SIHKS_AGD,
            DescriptorKind::Sihks => LDF_DESCRIPTOR_SIHKS,
            DescriptorKind::WksAgd => LDF_DESCRIPTOR_WKS_AGD,
            DescriptorKind::Wks => LDF_DESCRIPTOR_WKS,
            DescriptorKind::Custom(_) => LDF_DESCRIPTOR_CUSTOM,
        })
    })
}

/// Copies the words (K x dim, row-major, in the scaled space) into `words` and, unless
/// NULL, their feature weights (K x dim) into `weights`; `capacity` is each array's
/// length in values.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_words(
    codebook: *const LdfCodebook,
    words: *mut f64,
    weights: *mut f64,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let cb = codebook_ref(codebook, "codebook")?;
        capacity(cb.words.len(), capacity_values, "words")?;
        // SAFETY: the caller promises capacity_values writable values at each.
        unsafe {
            slice_mut(words, cb.words.len(), "words")?.copy_from_slice(&cb.words);
            if !weights.is_null() {
                slice_mut(weights, cb.weights.len(), "weights")?.copy_from_slice(&cb.weights);
            }
        }
        Ok(())
    })
}

/// Soft assignments of `n_rows` descriptor rows (`dim` unscaled values each, as the
/// codebook's descriptor gives them): `out` gets `n_rows x K` values, each row
/// non-negative and summing to 1.
#[no_mangle]
pub unsafe extern "C" fn ldf_codebook_assign(
    codebook: *const LdfCodebook,
    rows: *const f64,
    n_rows: usize,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let cb = codebook_ref(codebook, "codebook")?;
        let len = n_rows
            .checked_mul(cb.dim())
            .ok_or_else(|| Error::TooLarge(format!("{n_rows} rows overflow")))?;
        let out_len = n_rows
            .checked_mul(cb.size())
            .ok_or_else(|| Error::TooLarge(format!("{n_rows} rows overflow")))?;
        // SAFETY: the caller promises the documented lengths.
        let (rows, out) = unsafe { (slice(rows, len, "rows")?, slice_mut(out, out_len, "out")?) };
        out.copy_from_slice(&cb.assign(rows)?);
        Ok(())
    })
}

/// The LGA-BoFs of `n_points` feature points (caller's vertex ids) of `mesh`:
/// `out` gets `n_points x ldf_codebook_bof_len(codebook)` floats, row by row the upper
/// triangle of each K x K bag, largest entry 1. The mesh's descriptor (the codebook's
/// kind, not "custom"), geodesic diameter and distances are computed and cached on the
/// mesh. A point left out by cleaning or out of range: `LDF_ERR_INVALID_ARG`.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_lgabof(
    mesh: *const LdfMesh,
    codebook: *const LdfCodebook,
    points: *const u32,
    n_points: usize,
    params: *const LdfLgaBofParams,
    out: *mut f32,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller's promises, passed on.
        let r = unsafe { bag_request(mesh, codebook, points, n_points, params, out)? };
        let sink = progress_sink(r.params.progress, r.params.progress_user_data);
        r.out
            .copy_from_slice(&r.cb.lgabof(r.mesh, &r.ids, &r.lgabof, sink.as_ref())?);
        Ok(())
    })
}

/// `ldf_mesh_lgabof` from the caller's descriptor: `descriptors` holds
/// `ldf_mesh_input_vertex_count(mesh) x ldf_codebook_dim(codebook)` values in the
/// caller's numbering (rows of vertices left out by cleaning are ignored and may be NaN).
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_lgabof_descriptors(
    mesh: *const LdfMesh,
    codebook: *const LdfCodebook,
    descriptors: *const f64,
    points: *const u32,
    n_points: usize,
    params: *const LdfLgaBofParams,
    out: *mut f32,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller's promises, passed on.
        let r = unsafe { bag_request(mesh, codebook, points, n_points, params, out)? };
        let dim = r.cb.dim();
        let in_len = r
            .mesh
            .input_vertex_count()
            .checked_mul(dim)
            .ok_or_else(|| Error::TooLarge("descriptor size overflows".into()))?;
        // SAFETY: the caller promises one row of `dim` values per input vertex.
        let input = unsafe { slice(descriptors, in_len, "descriptors")? };
        let mut working = Vec::with_capacity(r.mesh.vertex_count() * dim);
        for &v in r.mesh.to_input() {
            working.extend_from_slice(&input[v as usize * dim..(v as usize + 1) * dim]);
        }
        r.out.copy_from_slice(
            &r.cb
                .lgabof_of_descriptors(r.mesh, &working, &r.ids, &r.lgabof)?,
        );
        Ok(())
    })
}

/// The checked arguments of an LGA-BoF call.
struct BagRequest<'a> {
    mesh: &'a crate::Mesh,
    cb: &'a Codebook,
    ids: Vec<u32>,
    params: LdfLgaBofParams,
    lgabof: LgaBofParams,
    out: &'a mut [f32],
}

unsafe fn bag_request<'a>(
    mesh: *const LdfMesh,
    codebook: *const LdfCodebook,
    points: *const u32,
    n_points: usize,
    params: *const LdfLgaBofParams,
    out: *mut f32,
) -> Result<BagRequest<'a>> {
    let (mesh, cb) = (mesh_ref(mesh, "mesh")?, codebook_ref(codebook, "codebook")?);
    // SAFETY: the caller promises n_points ids, a params struct and n_points * bof_len
    // writable floats.
    let (ids, params) = unsafe {
        (
            working_ids(mesh, points, n_points, "points", "feature point")?,
            read_params(params, default_lgabof_params())?,
        )
    };
    let lgabof = lgabof_params(&params)?;
    let len = bof_out_len(n_points, cb)?;
    check_lgabof_memory(n_points, mesh, cb, 0, "the LGA-BoFs")?;
    // SAFETY: the caller promises n_points * bof_len writable floats at `out`.
    let out = unsafe { slice_mut(out, len, "out")? };
    Ok(BagRequest {
        mesh,
        cb,
        ids,
        params,
        lgabof,
        out,
    })
}

/// What the LGA-BoFs of `n_points` points of a mesh of `n` kept vertices hold at their
/// peak, in bytes, beside what is made of them: the bags (`n_points x K (K + 1) / 2`
/// floats, built before any is copied out), the soft assignments of every vertex
/// (`n x K` doubles) and each worker's `K x K` double matrix and its upper triangle
/// (`12 K^2` bytes per thread). Saturating.
pub(crate) fn lgabof_bytes(n_points: usize, n: usize, k: usize) -> u128 {
    let k = k as u128;
    let bags = (n_points as u128)
        .saturating_mul(bof_len_u128(k))
        .saturating_mul(4);
    let theta = (n as u128).saturating_mul(k).saturating_mul(8);
    let threads = rayon::current_num_threads() as u128;
    let scratch = threads
        .saturating_mul(k)
        .saturating_mul(k)
        .saturating_mul(12);
    bags.saturating_add(theta).saturating_add(scratch)
}

fn bof_len_u128(k: u128) -> u128 {
    k.saturating_mul(k + 1) / 2
}

/// Refuses, before any work, LGA-BoFs of `n_points` points whose memory
/// ([`lgabof_bytes`] plus `beside` bytes) cannot be had: `LDF_ERR_TOO_LARGE` with the
/// figure, not an allocation failure after the balls are computed.
pub(crate) fn check_lgabof_memory(
    n_points: usize,
    mesh: &crate::Mesh,
    cb: &Codebook,
    beside: u128,
    what: &str,
) -> Result<()> {
    let bytes = lgabof_bytes(n_points, mesh.vertex_count(), cb.size()).saturating_add(beside);
    if crate::error::can_allocate(bytes) {
        return Ok(());
    }
    Err(Error::TooLarge(format!(
        "{what} of {n_points} feature points with a codebook of K = {} words ({} values \
         each): about {:.1} GB, which cannot be allocated; ask for fewer points",
        cb.size(),
        bof_len(cb.size()),
        bytes as f64 / 1e9
    )))
}

fn bof_out_len(n_points: usize, cb: &Codebook) -> Result<usize> {
    n_points
        .checked_mul(bof_len(cb.size()))
        .ok_or_else(|| Error::TooLarge(format!("{n_points} bags overflow")))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_word_cap_is_the_loaders() {
        assert_eq!(
            super::LDF_MAX_CODEBOOK_WORDS,
            crate::codebook::file::MAX_WORDS
        );
    }
}
