//! The `LdfFeatures` handle: extraction of a mesh's feature points' descriptors with a
//! model (local deep features, or the LGA-BoF or SI-HKS baselines) with what matching
//! needs besides (the points' geodesic distances, the diameter, positions, normals).

use std::ffi::c_void;

use super::args::{capacity, flag, out_ptr, read_params, slice_mut};
use super::geodesic::working_ids;
use super::mesh::{mesh_ref, LdfMesh};
use super::model::{model_ref, LdfModel};
use super::progress::{LdfProgressFn, Watched};
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::error::{Error, Result};
use crate::extract::{ExtractParams, FeatureKind, Features};

/// Features: the network's output on each point's LGA-BoF (`ldf_model_feature_dim`
/// values), the local deep features. The default.
pub const LDF_FEATURE_LDF: i32 = 0;
/// Features: the LGA-BoF itself (`K (K + 1) / 2` values, the network's input).
pub const LDF_FEATURE_LGABOF: i32 = 1;
/// Features: the SI-HKS of each point with the codebook's descriptor parameters (6
/// values by default), the paper's low-level baseline.
pub const LDF_FEATURE_SIHKS: i32 = 2;

/// The most feature points `ldf_extract` computes geometry for (their `n x n` distances
/// take 8 bytes each: 200 MB at the cap); extract more without geometry.
// A literal, so cbindgen can emit it; a test ties it to the Rust constant.
pub const LDF_MAX_GEOMETRY_POINTS: usize = 5000;

/// How `ldf_extract` works. Fill with `ldf_extract_params_default`; `params == NULL`
/// means the defaults.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfExtractParams {
    /// `LDF_FEATURE_LDF` (default), `LDF_FEATURE_LGABOF` or `LDF_FEATURE_SIHKS`.
    pub kind: i32,
    /// The feature points, `n_vertices` vertex ids in the caller's numbering (as given
    /// to `ldf_mesh_new`); each must be a vertex cleaning kept. Not kept: the features
    /// copy what they need.
    pub vertices: *const u32,
    /// The number of ids at `vertices`. 0 (the default): the points are the model's own
    /// sampling, `ldf_model_samples(model)` farthest point samples (fewer on a mesh with
    /// fewer kept vertices), and `vertices` is not read.
    pub n_vertices: usize,
    /// 1 (the default): also compute the points' pairwise geodesic distances, the
    /// mesh's geodesic diameter, and the points' positions and outward normals, which
    /// spectral matching, the orientation test and symmetry need. Free for the model's
    /// own sampling (its distance fields are cached on the mesh); for caller points one
    /// heat-method solve per point (the factorization is cached on the mesh), and
    /// `n x n` doubles of memory (at most `LDF_MAX_GEOMETRY_POINTS` points).
    /// 0: features alone (raw and mutual matching only).
    pub geometry: i32,
    /// Called during extraction with the fraction done (geometry 0-50% when asked for,
    /// then the features), from a libldf worker thread; NULL = no reports. Return
    /// nonzero to cancel: `LDF_ERR_CANCELLED`, no features made.
    pub progress: LdfProgressFn,
    /// Passed back to `progress` unchanged.
    pub progress_user_data: *mut c_void,
    /// 1: also keep the mesh's spectral basis (its eigenvectors, shared with the mesh's
    /// cache, and vertex areas) with the features, which `LdfMatchParams.zoomout` needs:
    /// `n x k` doubles stay alive as long as the features (the model's `k`, 100 by
    /// default: 10 MB at 12.5k vertices). 0 (the default): not kept.
    pub basis: i32,
}

fn default_params() -> LdfExtractParams {
    let d = ExtractParams::default();
    LdfExtractParams {
        kind: kind_code(d.kind),
        vertices: std::ptr::null(),
        n_vertices: 0,
        geometry: i32::from(d.geometry),
        progress: None,
        progress_user_data: std::ptr::null_mut(),
        basis: i32::from(d.basis),
    }
}

fn kind_code(kind: FeatureKind) -> i32 {
    match kind {
        FeatureKind::Ldf => LDF_FEATURE_LDF,
        FeatureKind::LgaBof => LDF_FEATURE_LGABOF,
        FeatureKind::Sihks => LDF_FEATURE_SIHKS,
    }
}

fn extract_params(p: &LdfExtractParams) -> Result<ExtractParams> {
    let kind = match p.kind {
        LDF_FEATURE_LDF => FeatureKind::Ldf,
        LDF_FEATURE_LGABOF => FeatureKind::LgaBof,
        LDF_FEATURE_SIHKS => FeatureKind::Sihks,
        other => {
            return Err(Error::InvalidArgument(format!(
                "kind is {other}: use LDF_FEATURE_LDF (0), LDF_FEATURE_LGABOF (1) or \
                 LDF_FEATURE_SIHKS (2)"
            )))
        }
    };
    let geometry = flag(p.geometry, "geometry")?;
    let basis = flag(p.basis, "basis")?;
    Ok(ExtractParams {
        kind,
        geometry,
        basis,
    })
}

/// The features of some vertices of one mesh, with the vertices (in the caller's
/// numbering) and, when extracted with geometry, their geodesic distances, the mesh's
/// diameter, positions and outward normals. Made by `ldf_extract`; released by
/// `ldf_features_free`. Immutable: any number of threads may read and match one at
/// once. Holds no reference to the model or the mesh: either may be freed first.
pub struct LdfFeatures {
    magic: u64,
    pub(crate) features: Features,
    /// The feature points in the caller's numbering.
    pub(crate) input_vertices: Vec<u32>,
    kind: i32,
}

const LIVE: u64 = 0x4c44_4646_4541_5421; // "LDFFEAT!"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

pub(crate) fn features_ref<'a>(
    features: *const LdfFeatures,
    name: &str,
) -> Result<&'a LdfFeatures> {
    if features.is_null() {
        return Err(Error::Null(format!("{name} is NULL")));
    }
    // SAFETY: non-NULL; the caller promises it came from libldf; the tag check catches
    // the common case of a freed or foreign handle.
    let handle = unsafe { &*features };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(format!(
            "{name} is not a live LdfFeatures (already freed, or not features)"
        )));
    }
    Ok(handle)
}

/// Fills `*out` with the defaults: `LDF_FEATURE_LDF` at the model's own samples
/// (`vertices` NULL, `n_vertices` 0), with geometry, no callback. NULL `out`:
/// `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_extract_params_default(out: *mut LdfExtractParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// Extracts features of `mesh`'s feature points with `model` (`params` NULL = the
/// defaults: local deep features at the model's own farthest point samples, with
/// geometry) into a new `*out`. The mesh's spectrum, descriptors, sampling and distance
/// fields are computed once and cached on the mesh, so a second extraction (another
/// kind, other points) costs only the bags and the network. Thread-safe: several
/// threads may extract with one model and one mesh at once.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (a handle that is not live, as far as
/// that code's comment says it is detected; `kind` or `geometry` not one of their
/// values, a vertex out of range or left out by cleaning, more than
/// `LDF_MAX_GEOMETRY_POINTS` points with geometry); `LDF_ERR_NUMERICAL` (an eigen-solve
/// failed); `LDF_ERR_CANCELLED`. `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_extract(
    model: *const LdfModel,
    mesh: *const LdfMesh,
    params: *const LdfExtractParams,
    out: *mut *mut LdfFeatures,
) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        let model = model_ref(model, "model")?;
        let mesh = mesh_ref(mesh, "mesh")?;
        // SAFETY: the caller promises a params struct or NULL.
        let p = unsafe { read_params(params, default_params())? };
        let ep = extract_params(&p)?;
        let points = if p.n_vertices == 0 {
            None
        } else {
            // SAFETY: the caller promises n_vertices ids at `vertices`.
            Some(unsafe {
                working_ids(mesh, p.vertices, p.n_vertices, "vertices", "feature point")?
            })
        };
        check_extract_memory(model, mesh, points.as_ref().map(Vec::len), &ep)?;
        let watch = Watched::new(p.progress, p.progress_user_data);
        let features = watch.finish(
            model.extract_with(mesh, points.as_deref(), &ep, &watch),
            "feature extraction",
        )?;
        let to_input = mesh.to_input();
        let input_vertices = features
            .vertices
            .iter()
            .map(|&v| to_input[v as usize])
            .collect();
        let boxed = Box::new(LdfFeatures {
            magic: LIVE,
            features,
            input_vertices,
            kind: p.kind,
        });
        // SAFETY: `out` was checked non-NULL and aligned before any work.
        unsafe { *out = Box::into_raw(boxed) };
        Ok(())
    })
}

/// Refuses, before any work, an extraction whose memory cannot be had: the points'
/// LGA-BoFs ([`super::codebook::lgabof_bytes`]; for local deep features also their
/// `n_points x ldf_model_feature_dim` floats) and, with geometry, their `n_points^2`
/// doubles of distances. `points`: the caller's count, or `None` for the model's own
/// samples (`min(samples, n)`).
fn check_extract_memory(
    model: &crate::model::Model,
    mesh: &crate::Mesh,
    points: Option<usize>,
    params: &ExtractParams,
) -> Result<()> {
    let n_points = points.unwrap_or_else(|| model.samples.min(mesh.vertex_count()));
    if params.geometry && n_points > crate::extract::MAX_GEOMETRY_POINTS {
        // Refused by the extraction itself, before any work, with its own message.
        return Ok(());
    }
    let rows = n_points as u128;
    let geometry = if params.geometry {
        rows.saturating_mul(rows).saturating_mul(8)
    } else {
        0
    };
    match params.kind {
        FeatureKind::Sihks => Ok(()),
        FeatureKind::LgaBof => super::codebook::check_lgabof_memory(
            n_points,
            mesh,
            &model.codebook,
            geometry,
            "extraction",
        ),
        FeatureKind::Ldf => {
            let out = rows
                .saturating_mul(model.feature_dim() as u128)
                .saturating_mul(4);
            super::codebook::check_lgabof_memory(
                n_points,
                mesh,
                &model.codebook,
                geometry.saturating_add(out),
                "extraction",
            )
        }
    }
}

/// Releases features. NULL is a no-op; a second free is caught in the common case (what
/// is and is not detected: `LDF_ERR_INVALID_ARG`).
/// Matches made from them stay valid (they hold copies of what they need).
#[no_mangle]
pub unsafe extern "C" fn ldf_features_free(features: *mut LdfFeatures) {
    guard_or_here((), || {
        if features.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from libldf; the tag check refuses the
        // commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*features).magic != LIVE {
                return;
            }
            (*features).magic = FREED;
            drop(Box::from_raw(features));
        }
    })
}

/// The number of feature points n (0 for NULL or a dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_count(features: *const LdfFeatures) -> usize {
    guard_or_here(0, || {
        features_ref(features, "features").map_or(0, |f| f.features.len())
    })
}

/// Values per feature point (0 for NULL or a dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_dim(features: *const LdfFeatures) -> usize {
    guard_or_here(0, || {
        features_ref(features, "features").map_or(0, |f| f.features.dim)
    })
}

/// The kind the features were extracted as, an `LDF_FEATURE_*` value (-1 for NULL or a
/// dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_kind(features: *const LdfFeatures) -> i32 {
    guard_or_here(-1, || {
        features_ref(features, "features").map_or(-1, |f| f.kind)
    })
}

/// The identity of the model that extracted the features: a 64-bit content hash of
/// the model (codebook, network, fine-tuned encoder, parameters), the same for a saved
/// and reloaded model, never 0; 0 for NULL or a dead handle. `ldf_match` refuses
/// features whose ids differ. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_model_id(features: *const LdfFeatures) -> u64 {
    guard_or_here(0, || {
        features_ref(features, "features").map_or(0, |f| f.features.model_id)
    })
}

/// 1 if the features were extracted with geometry (distances, diameter, positions,
/// normals), 0 if not or for NULL or a dead handle. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_has_geometry(features: *const LdfFeatures) -> i32 {
    guard_or_here(0, || {
        features_ref(features, "features").map_or(0, |f| i32::from(f.features.has_geometry()))
    })
}

/// 1 if the features carry the mesh's spectral basis (extracted with
/// `LdfExtractParams.basis = 1`, which ZoomOut matching needs), 0 if not or for NULL or
/// a dead handle. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_has_basis(features: *const LdfFeatures) -> i32 {
    guard_or_here(0, || {
        features_ref(features, "features").map_or(0, |f| i32::from(f.features.basis.is_some()))
    })
}

/// Copies the features, `ldf_features_count x ldf_features_dim` floats, row-major (row
/// `i` is point `i`, in the order of `ldf_features_vertices`), into `out`, which holds
/// `capacity` floats. Errors: `LDF_ERR_NULL`, `LDF_ERR_INVALID_ARG` (dead handle),
/// `LDF_ERR_BUFFER_TOO_SMALL` (nothing written). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_data(
    features: *const LdfFeatures,
    out: *mut f32,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let f = features_ref(features, "features")?;
        let data = &f.features.data;
        out_ptr(out, "out")?;
        capacity(data.len(), capacity_values, "out")?;
        // SAFETY: the caller promises capacity_values >= data.len() writable floats.
        unsafe { slice_mut(out, data.len(), "out")?.copy_from_slice(data) };
        Ok(())
    })
}

/// Copies the feature points, `ldf_features_count` vertex ids in the caller's numbering
/// of the mesh they came from, into `out` (`capacity` ids). Errors as
/// `ldf_features_data`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_vertices(
    features: *const LdfFeatures,
    out: *mut u32,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let f = features_ref(features, "features")?;
        let ids = &f.input_vertices;
        out_ptr(out, "out")?;
        capacity(ids.len(), capacity_values, "out")?;
        // SAFETY: the caller promises capacity_values >= ids.len() writable ids.
        unsafe { slice_mut(out, ids.len(), "out")?.copy_from_slice(ids) };
        Ok(())
    })
}

fn with_geometry<'a>(features: *const LdfFeatures) -> Result<&'a Features> {
    let f = features_ref(features, "features")?;
    if !f.features.has_geometry() {
        return Err(Error::InvalidArgument(
            "features were extracted without geometry (LdfExtractParams.geometry = 0): \
             no distances, diameter, positions or normals"
                .into(),
        ));
    }
    Ok(&f.features)
}

/// Writes the mesh's geodesic diameter estimate (in the mesh's units) to `*out`.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (dead handle, or features extracted
/// without geometry). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_diameter(
    features: *const LdfFeatures,
    out: *mut f64,
) -> LdfStatus {
    guard_here(|| {
        let f = with_geometry(features)?;
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = f.diameter };
        Ok(())
    })
}

/// Copies the points' geodesic distances, `n x n` doubles row-major (`n =
/// ldf_features_count`, in the mesh's units, symmetric: the mean of the heat-method
/// distance both ways; 0 on the diagonal), into `out` (`capacity` values). Errors as
/// `ldf_features_data`, and `LDF_ERR_INVALID_ARG` for features without geometry.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_distances(
    features: *const LdfFeatures,
    out: *mut f64,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let f = with_geometry(features)?;
        out_ptr(out, "out")?;
        capacity(f.distances.len(), capacity_values, "out")?;
        // SAFETY: the caller promises capacity_values >= n * n writable doubles.
        unsafe { slice_mut(out, f.distances.len(), "out")?.copy_from_slice(&f.distances) };
        Ok(())
    })
}

/// Copies the points' positions (`n x 3` doubles, row-major, the mesh's coordinates)
/// into `positions` and, unless NULL, their unit outward normals (`n x 3`; area-weighted
/// vertex normals, flipped when the mesh's triangles enclose a negative volume) into
/// `normals`; `capacity` is each array's length in values. Errors as
/// `ldf_features_distances`.
#[no_mangle]
pub unsafe extern "C" fn ldf_features_positions(
    features: *const LdfFeatures,
    positions: *mut f64,
    normals: *mut f64,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let f = with_geometry(features)?;
        let len = f.positions.len() * 3;
        out_ptr(positions, "positions")?;
        capacity(len, capacity_values, "positions")?;
        // SAFETY: the caller promises capacity_values >= n * 3 writable doubles at each.
        unsafe {
            let p = slice_mut(positions, len, "positions")?;
            for (dst, src) in p.chunks_exact_mut(3).zip(&f.positions) {
                dst.copy_from_slice(src);
            }
            if !normals.is_null() {
                let n = slice_mut(normals, len, "normals")?;
                for (dst, src) in n.chunks_exact_mut(3).zip(&f.normals) {
                    dst.copy_from_slice(src);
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
            extract_params(&default_params()).unwrap(),
            ExtractParams::default()
        );
        for kind in [FeatureKind::Ldf, FeatureKind::LgaBof, FeatureKind::Sihks] {
            let p = LdfExtractParams {
                kind: kind_code(kind),
                ..default_params()
            };
            assert_eq!(extract_params(&p).unwrap().kind, kind);
        }
        assert_eq!(LDF_MAX_GEOMETRY_POINTS, crate::extract::MAX_GEOMETRY_POINTS);
    }
}
