//! The `LdfDenseMap` handle: every vertex of one mesh mapped to a point of another
//! (`ldf_match_dense`), seeded by the two shapes' feature matches and refined through
//! their spectral bases (`crate::matching::dense`).

use std::ffi::c_void;

use super::args::{capacity, flag, out_ptr, read_params, slice_mut};
use super::features::features_ref;
use super::matches::{default_params as default_match_params, match_params, LdfMatchParams};
use super::mesh::mesh_ref;
use super::progress::{LdfProgressFn, Watched};
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::error::{Error, Result};
use crate::matching::dense::{dense_map, DenseMap, DenseParams, StartFit};
use crate::operators::Laplacian;

/// The target of a source vertex the library left out of its working mesh
/// (unreferenced, or in a dropped component) in `ldf_dense_map_get`; its confidence is
/// NaN.
pub const LDF_DENSE_LEFT_OUT: u32 = 0xffff_ffff;

/// `LdfDenseParams.laplacian`: the mesh's own cotangent Laplacian and lumped mass (the
/// operator the features use). The default.
pub const LDF_LAPLACIAN_COTAN: i32 = 0;
/// `LdfDenseParams.laplacian`: the intrinsic Delaunay Laplacian (Sharp and Crane 2020:
/// the cotangent Laplacian and lumped mass of the intrinsic Delaunay triangulation of
/// the mesh's tufted cover, lengths mollified by 1e-5 of the mean edge length; the
/// `robust-laplacian` package's operator), built once per mesh and cached.
pub const LDF_LAPLACIAN_INTRINSIC_DELAUNAY: i32 = 1;

/// How `ldf_match_dense` works. Fill with `ldf_dense_params_default`; `params == NULL`
/// means the defaults.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfDenseParams {
    /// How the feature points are matched into the seeds (default: `LDF_MATCH_RAW`
    /// with the orientation refinement, `ldf_match_params_default`).
    pub seeds: LdfMatchParams,
    /// The size of the functional map fitted to the seeds; >= 1. Default 20.
    pub k_start: usize,
    /// The final basis size, `k_start` to 300 (each mesh's spectrum is computed to this
    /// size and cached on the mesh). Default 100.
    pub k_end: usize,
    /// Basis functions added per ZoomOut round; >= 1. Default 2.
    pub step: usize,
    /// Vertices per shape in the ZoomOut rounds; >= 1. Default 2000.
    pub samples: usize,
    /// Fraction of the seeds, in [0, 0.9], that the first fit explains worst and that
    /// are dropped before the start map is fitted again. Default 0.2.
    pub trim: f64,
    /// ZoomOut rounds at `k_end` on every vertex after the sampled ones, 0 to 10.
    /// Default 1.
    pub vertex_rounds: usize,
    /// 1: also give each image as a point of a triangle (`ldf_dense_map_barycentric`).
    /// Default 0.
    pub barycentric: i32,
    /// Called with the fraction done (seeds to 10%, spectra to 40%, ZoomOut to 90%),
    /// from a libldf worker thread; NULL = no reports. Return nonzero to cancel:
    /// `LDF_ERR_CANCELLED`, no map made.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
    /// 1: find each image by an exhaustive search over `b`'s vertices (an
    /// `n_a x n_b x k_end` product); 0 (the default): by descent on `b`'s mesh graph
    /// from the images of the ZoomOut samples.
    pub exact_search: i32,
    /// The operator whose eigenfunctions are the bases and whose lumped mass weighs
    /// the fits: `LDF_LAPLACIAN_COTAN` (the default) or
    /// `LDF_LAPLACIAN_INTRINSIC_DELAUNAY`; another value is `LDF_ERR_INVALID_ARG`.
    pub laplacian: i32,
}

pub(super) fn default_params() -> LdfDenseParams {
    let d = DenseParams::default();
    LdfDenseParams {
        seeds: default_match_params(),
        k_start: d.k_start,
        k_end: d.k_end,
        step: d.step,
        samples: d.samples,
        trim: d.trim,
        vertex_rounds: d.vertex_rounds,
        barycentric: i32::from(d.barycentric),
        progress: None,
        progress_user_data: std::ptr::null_mut(),
        exact_search: i32::from(d.exact_search),
        laplacian: laplacian_c(d.laplacian),
    }
}

fn laplacian_c(kind: Laplacian) -> i32 {
    match kind {
        Laplacian::Cotan => LDF_LAPLACIAN_COTAN,
        Laplacian::IntrinsicDelaunay => LDF_LAPLACIAN_INTRINSIC_DELAUNAY,
    }
}

fn laplacian_of(value: i32) -> Result<Laplacian> {
    match value {
        LDF_LAPLACIAN_COTAN => Ok(Laplacian::Cotan),
        LDF_LAPLACIAN_INTRINSIC_DELAUNAY => Ok(Laplacian::IntrinsicDelaunay),
        other => Err(Error::InvalidArgument(format!(
            "laplacian is {other}: use LDF_LAPLACIAN_COTAN (0) or \
             LDF_LAPLACIAN_INTRINSIC_DELAUNAY (1)"
        ))),
    }
}

pub(super) fn dense_params(p: &LdfDenseParams) -> Result<DenseParams> {
    let d = DenseParams {
        seeds: match_params(&p.seeds)?,
        k_start: p.k_start,
        k_end: p.k_end,
        step: p.step,
        samples: p.samples,
        trim: p.trim,
        vertex_rounds: p.vertex_rounds,
        barycentric: flag(p.barycentric, "barycentric")?,
        exact_search: flag(p.exact_search, "exact_search")?,
        laplacian: laplacian_of(p.laplacian)?,
        start: StartFit::Seeds,
    };
    d.validate()?;
    Ok(d)
}

/// A dense map from a source mesh to a target mesh: per source vertex (the caller's
/// numbering, the caller's vertex count) a target vertex, a confidence and, when asked
/// for, a triangle point. Made by `ldf_match_dense`, released by
/// `ldf_dense_map_free`. Immutable and self-contained.
pub struct LdfDenseMap {
    magic: u64,
    map: DenseMap,
}

const LIVE: u64 = 0x4c44_4644_454e_5345; // "LDFDENSE"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

fn map_ref<'a>(map: *const LdfDenseMap) -> Result<&'a LdfDenseMap> {
    if map.is_null() {
        return Err(Error::Null("map is NULL".into()));
    }
    // SAFETY: non-NULL; the caller promises it came from libldf; the tag check catches
    // the common case of a freed or foreign handle.
    let handle = unsafe { &*map };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(
            "map is not a live LdfDenseMap (already freed, or not a dense map)".into(),
        ));
    }
    Ok(handle)
}

/// Fills `*out` with the defaults (each field's comment gives today's value). NULL
/// `out`: `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_dense_params_default(out: *mut LdfDenseParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// Maps every vertex of mesh `a` to a point of mesh `b` into a new `*out`: the feature
/// points of `fa` (extracted from `a`) are matched to those of `fb` (extracted from
/// `b`, by the same model, of the same kind) by `params->seeds`, a functional map is
/// fitted to those seeds and grown by ZoomOut in the meshes' spectral bases, and each
/// vertex of `a` goes to its nearest vertex of `b` in the final map's embedding.
/// The features need geometry when the seeds use the orientation test (the default)
/// or spectral matching; they need no basis (the meshes' spectra are computed here, to
/// `k_end`, and cached on the meshes). Cost on 12.5k-vertex meshes, 2 threads: about a
/// second once the features are extracted (docs/dense.md). Thread-safe.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (dead handles, features not of these
/// meshes, features of different models or kinds, features without geometry where the
/// seeds need it, a parameter outside its domain); `LDF_ERR_NUMERICAL` (an eigen-solve
/// or fit failed); `LDF_ERR_CANCELLED`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_match_dense(
    a: *const super::mesh::LdfMesh,
    fa: *const super::features::LdfFeatures,
    b: *const super::mesh::LdfMesh,
    fb: *const super::features::LdfFeatures,
    params: *const LdfDenseParams,
    out: *mut *mut LdfDenseMap,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        let (ma, mb) = (mesh_ref(a, "a")?, mesh_ref(b, "b")?);
        let (xa, xb) = (features_ref(fa, "fa")?, features_ref(fb, "fb")?);
        // SAFETY: the caller promises a params struct or NULL.
        let p = unsafe { read_params(params, default_params())? };
        let dp = dense_params(&p)?;
        let watch = Watched::new(p.progress, p.progress_user_data);
        let map = watch.finish(
            dense_map(ma, &xa.features, mb, &xb.features, &dp, &watch),
            "the dense map",
        )?;
        // SAFETY: `out` was checked non-NULL and aligned before any work.
        unsafe { *out = boxed_dense_map(map) };
        Ok(())
    })
}

/// A new handle owning `map`, for the caller to release with `ldf_dense_map_free`.
pub(super) fn boxed_dense_map(map: DenseMap) -> *mut LdfDenseMap {
    Box::into_raw(Box::new(LdfDenseMap { magic: LIVE, map }))
}

/// Releases a dense map. NULL is a no-op; a second free is caught in the common case.
#[no_mangle]
pub unsafe extern "C" fn ldf_dense_map_free(map: *mut LdfDenseMap) {
    guard_or_here((), || {
        if map.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from libldf; the tag check refuses the
        // commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*map).magic != LIVE {
                return;
            }
            (*map).magic = FREED;
            drop(Box::from_raw(map));
        }
    })
}

/// The number of source vertices (the caller's vertex count of mesh `a`), the length
/// of every output; 0 for NULL or a dead handle. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dense_map_count(map: *const LdfDenseMap) -> usize {
    guard_or_here(0, || map_ref(map).map_or(0, |m| m.map.target.len()))
}

/// Copies the map: per source vertex `i` (the caller's numbering of `a`), its target
/// vertex (the caller's numbering of `b`; `LDF_DENSE_LEFT_OUT` for a vertex left out)
/// into `targets[i]`, and its confidence in (0, 1] (`1 / (1 + d / median d)`, `d` the
/// squared spectral-embedding distance to its image; NaN for a vertex left out) into
/// `confidence[i]`. Either may be NULL (not written); each non-NULL one holds
/// `capacity` values, at least `ldf_dense_map_count` (else
/// `LDF_ERR_BUFFER_TOO_SMALL`, nothing written). Errors: `LDF_ERR_NULL` (map),
/// `LDF_ERR_INVALID_ARG` (dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dense_map_get(
    map: *const LdfDenseMap,
    targets: *mut u32,
    confidence: *mut f64,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let m = &map_ref(map)?.map;
        let n = m.target.len();
        capacity(n, capacity_values, "each output")?;
        // SAFETY: the caller promises capacity_values >= n writable values at each
        // non-NULL pointer.
        unsafe {
            if !targets.is_null() {
                slice_mut(targets, n, "targets")?.copy_from_slice(&m.target);
            }
            if !confidence.is_null() {
                slice_mut(confidence, n, "confidence")?.copy_from_slice(&m.confidence);
            }
        }
        Ok(())
    })
}

/// Copies the images as triangle points (the map made with `barycentric = 1`): per
/// source vertex `i`, the three corners of the target triangle (the caller's
/// numbering of `b`) into `corners[3i..3i+3]` and the point's barycentric weights
/// (non-negative, sum 1) into `weights[3i..3i+3]`; `LDF_DENSE_LEFT_OUT` and NaN for a
/// vertex left out. Either may be NULL; each non-NULL one holds `3 x capacity`
/// values, `capacity` at least `ldf_dense_map_count`. Errors: `LDF_ERR_NULL` (map),
/// `LDF_ERR_INVALID_ARG` (dead handle, a map made without `barycentric`),
/// `LDF_ERR_BUFFER_TOO_SMALL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_dense_map_barycentric(
    map: *const LdfDenseMap,
    corners: *mut u32,
    weights: *mut f64,
    capacity_vertices: usize,
) -> LdfStatus {
    guard_here(|| {
        let m = &map_ref(map)?.map;
        let n = m.target.len();
        if m.corners.len() != n {
            return Err(Error::InvalidArgument(
                "the map was made without barycentric = 1: it has no triangle points".into(),
            ));
        }
        capacity(n, capacity_vertices, "each output (in vertices)")?;
        // SAFETY: the caller promises 3 x capacity_vertices writable values at each
        // non-NULL pointer.
        unsafe {
            if !corners.is_null() {
                let c = slice_mut(corners, 3 * n, "corners")?;
                for (dst, x) in c.chunks_exact_mut(3).zip(&m.corners) {
                    dst.copy_from_slice(x);
                }
            }
            if !weights.is_null() {
                let w = slice_mut(weights, 3 * n, "weights")?;
                for (dst, x) in w.chunks_exact_mut(3).zip(&m.weights) {
                    dst.copy_from_slice(x);
                }
            }
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_c_defaults_are_the_rust_defaults() {
        assert_eq!(
            dense_params(&default_params()).unwrap(),
            DenseParams::default()
        );
        assert_eq!(LDF_DENSE_LEFT_OUT, crate::matching::dense::LEFT_OUT);
        let mut bad = default_params();
        bad.barycentric = 2;
        assert!(dense_params(&bad).is_err());
        bad = default_params();
        bad.k_end = 0;
        assert!(dense_params(&bad).is_err());
        for value in [-1, 2, i32::MAX] {
            bad = default_params();
            bad.laplacian = value;
            let err = dense_params(&bad).unwrap_err();
            assert!(
                matches!(&err, Error::InvalidArgument(m) if m.contains("laplacian")),
                "{err:?}"
            );
        }
        let mut idt = default_params();
        idt.laplacian = LDF_LAPLACIAN_INTRINSIC_DELAUNAY;
        assert_eq!(
            dense_params(&idt).unwrap().laplacian,
            Laplacian::IntrinsicDelaunay
        );
    }
}
