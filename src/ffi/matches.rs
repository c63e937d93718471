//! The `LdfMatches` handle: correspondences between two shapes' features (raw, mutual,
//! spectral, with the optional orientation refinement) and symmetric pairs on one.

use super::args::{capacity, flag, read_params, slice_mut};
use super::features::{features_ref, LdfFeatures};
use super::status::{guard, guard_here, guard_or_here, LdfStatus};
use crate::error::{Error, Result};
use crate::matching::symmetry::symmetric_pairs;
use crate::matching::{
    match_points, Match, MatchMethod, MatchParams, OrientParams, SpectralParams, ZoomOutParams,
};

/// Matching: each point of the first shape to its nearest feature on the second
/// (confidence: how much nearer than the second nearest). Features alone. The default
/// (`ldf_match_params_default`), with the orientation refinement on.
pub const LDF_MATCH_RAW: i32 = 0;
/// Matching: the raw matches that are also each other's nearest feature (a subset).
/// Features alone.
pub const LDF_MATCH_MUTUAL: i32 = 1;
/// Matching: spectral matching (Leordeanu & Hebert) of the nearest candidates in feature
/// space by geodesic consistency, one-to-one (confidence: the assignment's eigenvector
/// entry over the largest). Needs geometry.
pub const LDF_MATCH_SPECTRAL: i32 = 2;

/// The most candidate assignments spectral matching takes (points of the first shape x
/// `candidates`): its dense affinity holds their square in doubles (288 MB at the cap).
// A literal, so cbindgen can emit it; a test ties it to the Rust constant.
pub const LDF_MAX_SPECTRAL_ASSIGNMENTS: usize = 6000;

/// The spectral matcher's parameters (`LdfMatchParams.spectral`); distances in units of
/// each shape's geodesic diameter.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfSpectralParams {
    /// Candidates per point of the first shape, its nearest points of the second in
    /// feature space; >= 1. The affinity matrix is `(n x candidates)^2` doubles, at most
    /// `LDF_MAX_SPECTRAL_ASSIGNMENTS` assignments (`LDF_ERR_TOO_LARGE` beyond). Default 4.
    pub candidates: usize,
    /// Width of the geodesic consistency term, > 0. Default 0.05.
    pub sigma: f64,
    /// Assignments whose eigenvector entry is below this fraction of the largest are not
    /// taken; in [0, 1). Default 1e-3.
    pub min_confidence: f64,
    /// 1 (default): points left without an assignment take their raw nearest match with
    /// confidence 0, so every point of the first shape has an image. 0: they are left
    /// out.
    pub fill_unmatched: i32,
}

/// The orientation refinement's parameters (`LdfMatchParams.orientation`): it breaks the
/// left-right ambiguity of intrinsic features by keeping the matches whose matched
/// neighbours turn the same way on both surfaces and re-matching every point by
/// geodesic consistency with those. Distances in units of each shape's diameter.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfOrientParams {
    /// Matched neighbours within this distance (on both shapes) enter a match's test;
    /// in (0, 1]. Default 0.25.
    pub radius: f64,
    /// At most this many of them, the nearest; >= 2. Default 20.
    pub neighbours: usize,
    /// A match is an anchor when its orientation score (in [-1, 1]) exceeds this; in
    /// [-1, 1). Default 0.2.
    pub threshold: f64,
    /// Candidates per point in the re-matching, nearest in feature space; >= 1.
    /// Default 32.
    pub candidates: usize,
    /// Width of the consistency term; in (0, 1]. Default 0.05.
    pub sigma: f64,
    /// Rounds of scoring and re-matching (fewer when the matches stop changing).
    /// Default 3.
    pub iterations: usize,
}

/// The ZoomOut refinement's parameters (`LdfMatchParams.zoomout_params`): a smooth
/// dense map between the shapes, seeded by the matches so far, grown in their spectral
/// bases one function at a time from `k_start` to `k_end`.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfZoomOutParams {
    /// The basis size of the fit to the seed matches; >= 1. Default 6.
    pub k_start: usize,
    /// The final basis size; >= `k_start`, at most the features' basis width (the
    /// model's spectrum size). Default 40.
    pub k_end: usize,
    /// Basis functions added per round; >= 1. Default 1.
    pub step: usize,
    /// Vertices per shape used in the rounds; >= 1. Default 1000.
    pub samples: usize,
    /// 0: ZoomOut from the one start map. `f` in 1..=6, below `k_start`: from `2^f`
    /// starts (the start map's columns 1..=f with their signs flipped every way),
    /// keeping the result whose matches are orientation-consistent and least distort
    /// the local geodesic distances; `2^f` times the cost, and the features need their
    /// geometry (`LdfExtractParams.geometry = 1`, the default). Default 0; 3 gains up to
    /// 5.5 points on SCAPE but loses about 10 on TOSCA (README, "ZoomOut").
    pub flips: usize,
}

/// How `ldf_match` works. Fill with `ldf_match_params_default`; `params == NULL` means
/// the defaults.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfMatchParams {
    /// `LDF_MATCH_RAW` (default: with `orient`, it ends better than spectral matching
    /// does, at a third of the cost), `LDF_MATCH_SPECTRAL` or `LDF_MATCH_MUTUAL`.
    pub method: i32,
    /// Used by `LDF_MATCH_SPECTRAL` only.
    pub spectral: LdfSpectralParams,
    /// 1: refine the method's matches with the orientation test, which breaks the
    /// left-right ambiguity (needs geometry; every point of the first shape then gets
    /// an image, confidence `1 - second / best` of the consistency scores; of the
    /// method's matches and each round's, the map of best consistency among
    /// orientation-consistent matches is returned). 0: no refinement (set it to match
    /// features extracted without geometry by raw or mutual matching). Default 1.
    pub orient: i32,
    /// Used when `orient` is 1.
    pub orientation: LdfOrientParams,
    /// 1: then refine by ZoomOut: every point of the first shape is matched again, to
    /// the point of the second nearest to its image under a smooth dense map seeded by
    /// the matches so far (confidence `1 - d1 / d2` of the spectral embedding
    /// distances). Needs both features extracted with `LdfExtractParams.basis = 1`.
    /// It helps near-isometric pairs only (strict accuracy after the orientation test:
    /// SCAPE +4 to +7 points for LDF and LGA-BoF, TOSCA -1.5 to 0, FAUST across
    /// people -7 to +0.4). 0: no ZoomOut (the default).
    pub zoomout: i32,
    /// Used when `zoomout` is 1.
    pub zoomout_params: LdfZoomOutParams,
}

fn spectral_c(s: &SpectralParams) -> LdfSpectralParams {
    LdfSpectralParams {
        candidates: s.candidates,
        sigma: s.sigma,
        min_confidence: s.min_confidence,
        fill_unmatched: i32::from(s.fill_unmatched),
    }
}

fn orient_c(o: &OrientParams) -> LdfOrientParams {
    LdfOrientParams {
        radius: o.radius,
        neighbours: o.neighbours,
        threshold: o.threshold,
        candidates: o.candidates,
        sigma: o.sigma,
        iterations: o.iterations,
    }
}

fn zoomout_c(z: &ZoomOutParams) -> LdfZoomOutParams {
    LdfZoomOutParams {
        k_start: z.k_start,
        k_end: z.k_end,
        step: z.step,
        samples: z.samples,
        flips: z.flips,
    }
}

fn method_code(m: MatchMethod) -> i32 {
    match m {
        MatchMethod::Raw => LDF_MATCH_RAW,
        MatchMethod::Mutual => LDF_MATCH_MUTUAL,
        MatchMethod::Spectral => LDF_MATCH_SPECTRAL,
    }
}

/// The C defaults, built from the Rust ones.
pub(super) fn default_params() -> LdfMatchParams {
    let d = MatchParams::default();
    LdfMatchParams {
        method: method_code(d.method),
        spectral: spectral_c(&d.spectral),
        orient: i32::from(d.orient.is_some()),
        orientation: orient_c(&d.orient.unwrap_or_default()),
        zoomout: i32::from(d.zoomout.is_some()),
        zoomout_params: zoomout_c(&d.zoomout.unwrap_or_default()),
    }
}

pub(super) fn match_params(p: &LdfMatchParams) -> Result<MatchParams> {
    let method = match p.method {
        LDF_MATCH_RAW => MatchMethod::Raw,
        LDF_MATCH_MUTUAL => MatchMethod::Mutual,
        LDF_MATCH_SPECTRAL => MatchMethod::Spectral,
        other => {
            return Err(Error::InvalidArgument(format!(
                "method is {other}: use LDF_MATCH_RAW (0), LDF_MATCH_MUTUAL (1) or \
                 LDF_MATCH_SPECTRAL (2)"
            )))
        }
    };
    let s = &p.spectral;
    let spectral = SpectralParams {
        candidates: s.candidates,
        sigma: s.sigma,
        min_confidence: s.min_confidence,
        fill_unmatched: flag(s.fill_unmatched, "spectral.fill_unmatched")?,
    };
    let o = &p.orientation;
    let orientation = OrientParams {
        radius: o.radius,
        neighbours: o.neighbours,
        threshold: o.threshold,
        candidates: o.candidates,
        sigma: o.sigma,
        iterations: o.iterations,
    };
    // `match_points` checks the spectral fields whatever the method, and the orientation
    // fields when the refinement runs; these are checked here with `orient = 0` too,
    // since a bad value is a caller's bug that should not wait for `orient = 1`.
    orientation.validate()?;
    let orient = flag(p.orient, "orient")?.then_some(orientation);
    let z = &p.zoomout_params;
    let zoom = ZoomOutParams {
        k_start: z.k_start,
        k_end: z.k_end,
        step: z.step,
        samples: z.samples,
        flips: z.flips,
    };
    zoom.validate()?;
    let zoomout = flag(p.zoomout, "zoomout")?.then_some(zoom);
    Ok(MatchParams {
        method,
        spectral,
        orient,
        zoomout,
    })
}

/// Correspondences (or symmetric pairs): for each, the point indices into both
/// features, the vertices in each mesh's caller numbering, and a confidence in [0, 1].
/// Made by `ldf_match` or `ldf_symmetry`; released by `ldf_matches_free`. Immutable and
/// self-contained (the features may be freed first).
pub struct LdfMatches {
    magic: u64,
    matches: Vec<Match>,
    source_vertices: Vec<u32>,
    target_vertices: Vec<u32>,
}

const LIVE: u64 = 0x4c44_464d_4154_4348; // "LDFMATCH"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

fn matches_ref<'a>(matches: *const LdfMatches) -> Result<&'a LdfMatches> {
    if matches.is_null() {
        return Err(Error::Null("matches is NULL".into()));
    }
    // SAFETY: non-NULL; the caller promises it came from libldf; the tag check catches
    // the common case of a freed or foreign handle.
    let handle = unsafe { &*matches };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(
            "matches is not a live LdfMatches (already freed, or not matches)".into(),
        ));
    }
    Ok(handle)
}

fn hand_out(matches: Vec<Match>, source: &[u32], target: &[u32], out: *mut *mut LdfMatches) {
    // SAFETY: `out` was checked non-NULL and aligned before any work.
    unsafe { *out = boxed_matches(matches, source, target) };
}

/// A new `LdfMatches` handle, the vertices in the callers' numbering.
pub(super) fn boxed_matches(
    matches: Vec<Match>,
    source: &[u32],
    target: &[u32],
) -> *mut LdfMatches {
    let boxed = Box::new(LdfMatches {
        magic: LIVE,
        source_vertices: matches.iter().map(|m| source[m.source as usize]).collect(),
        target_vertices: matches.iter().map(|m| target[m.target as usize]).collect(),
        matches,
    });
    Box::into_raw(boxed)
}

pub(super) fn need_geometry(f: &LdfFeatures, name: &str, what: &str) -> Result<()> {
    if f.features.has_geometry() {
        return Ok(());
    }
    Err(Error::InvalidArgument(format!(
        "{name} was extracted without geometry (LdfExtractParams.geometry = 0): {what} \
         needs the points' geodesic distances; extract with geometry = 1, or match with \
         LDF_MATCH_RAW or LDF_MATCH_MUTUAL and orient = 0"
    )))
}

/// Fills `*out` with the defaults, taken from the library's own (the Rust
/// `MatchParams::default()` and `OrientParams::default()`; each field's comment gives
/// today's value): raw matching (`LDF_MATCH_RAW`) with the orientation refinement on
/// (`orient = 1`), no ZoomOut, and the spectral matcher's and the orientation
/// refinement's parameters filled in whether or not they are used. NULL `out`:
/// `LDF_ERR_NULL`. Thread-safe; writes only `*out`.
#[no_mangle]
pub unsafe extern "C" fn ldf_match_params_default(out: *mut LdfMatchParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_params() };
        Ok(())
    })
}

/// Matches the feature points of `a` (first shape, the sources) to those of `b`
/// (second shape, the targets) by `params->method` (`params` NULL = the defaults),
/// refined by the orientation test when `params->orient` is 1, into a new `*out`.
/// Matches come sorted by source point. Both features must come from the same model
/// (the same content, `ldf_features_model_id`: a saved and reloaded model is the same
/// model) and be of the same kind; features of two models, even of the same width, or
/// of two kinds are refused. Cost: raw and mutual `n_a x n_b` feature distances;
/// spectral also an `L x L` affinity, `L = n_a x candidates` (20 MB at 400 points and
/// 4 candidates), and its power iteration. Thread-safe.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (dead handles, different dimensions,
/// "features of different models", "features of different kinds", `method`, `orient`
/// or `fill_unmatched` not one of their values, parameters outside their domains (every
/// field is checked, whichever method runs), spectral matching or the orientation test
/// on features extracted without geometry); `LDF_ERR_TOO_LARGE` (more than
/// `LDF_MAX_SPECTRAL_ASSIGNMENTS` spectral assignments).
/// `*out` is written only on success.
#[no_mangle]
pub unsafe extern "C" fn ldf_match(
    a: *const LdfFeatures,
    b: *const LdfFeatures,
    params: *const LdfMatchParams,
    out: *mut *mut LdfMatches,
) -> LdfStatus {
    guard(|| {
        super::args::out_ptr(out, "out")?;
        let (fa, fb) = (features_ref(a, "a")?, features_ref(b, "b")?);
        crate::matching::check_same_source(&fa.features, &fb.features)?;
        // SAFETY: the caller promises a params struct or NULL.
        let p = unsafe { read_params(params, default_params())? };
        let mp = match_params(&p)?;
        if mp.method == MatchMethod::Spectral {
            need_geometry(fa, "a", "spectral matching")?;
            need_geometry(fb, "b", "spectral matching")?;
        }
        if mp.orient.is_some() {
            need_geometry(fa, "a", "the orientation test (orient = 1)")?;
            need_geometry(fb, "b", "the orientation test (orient = 1)")?;
        }
        let matches = match_points(&fa.features.point_set(), &fb.features.point_set(), &mp)?;
        hand_out(matches, &fa.input_vertices, &fb.input_vertices, out);
        Ok(())
    })
}

/// Intrinsic symmetry on one shape: pairs of feature points of `features` that are each
/// other's nearest feature among the points farther than `exclusion` (a fraction of the
/// geodesic diameter, in [0, 1); 0.08, the LGA-BoF ball radius, is the natural choice)
/// from themselves, as matches `source < target` (point indices; both vertices in the
/// same mesh's caller numbering), sorted by source, confidence against the next
/// candidate. Needs features extracted with geometry. Errors: `LDF_ERR_NULL`;
/// `LDF_ERR_INVALID_ARG` (dead handle, no geometry, `exclusion` outside [0, 1)).
/// `*out` is written only on success. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_symmetry(
    features: *const LdfFeatures,
    exclusion: f64,
    out: *mut *mut LdfMatches,
) -> LdfStatus {
    guard(|| {
        super::args::out_ptr(out, "out")?;
        let f = features_ref(features, "features")?;
        need_geometry(f, "features", "symmetry")?;
        let pairs = symmetric_pairs(&f.features.point_set(), exclusion)?;
        hand_out(pairs, &f.input_vertices, &f.input_vertices, out);
        Ok(())
    })
}

/// Releases matches. NULL is a no-op; a second free is caught in the common case (what
/// is and is not detected: `LDF_ERR_INVALID_ARG`).
#[no_mangle]
pub unsafe extern "C" fn ldf_matches_free(matches: *mut LdfMatches) {
    guard_or_here((), || {
        if matches.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from libldf; the tag check refuses the
        // commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*matches).magic != LIVE {
                return;
            }
            (*matches).magic = FREED;
            drop(Box::from_raw(matches));
        }
    })
}

/// The number of matches (0 for NULL or a dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_matches_count(matches: *const LdfMatches) -> usize {
    guard_or_here(0, || matches_ref(matches).map_or(0, |m| m.matches.len()))
}

/// Copies the matches, one entry per match in the same order in each array: the source
/// vertex (in the first mesh's caller numbering) into `source_vertices`, the target
/// vertex (the second mesh's caller numbering; for `ldf_symmetry` the same mesh) into
/// `target_vertices`, the confidence in [0, 1] into `confidence`. Any of the three may
/// be NULL (not written); each non-NULL one holds `capacity` values, which must be at
/// least `ldf_matches_count` (else `LDF_ERR_BUFFER_TOO_SMALL`, nothing written).
/// Errors: `LDF_ERR_NULL` (matches), `LDF_ERR_INVALID_ARG` (dead handle). Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_matches_get(
    matches: *const LdfMatches,
    source_vertices: *mut u32,
    target_vertices: *mut u32,
    confidence: *mut f64,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let m = matches_ref(matches)?;
        let n = m.matches.len();
        capacity(n, capacity_values, "each output")?;
        // SAFETY: the caller promises capacity_values >= n writable values at each
        // non-NULL pointer.
        unsafe {
            if !source_vertices.is_null() {
                slice_mut(source_vertices, n, "source_vertices")?
                    .copy_from_slice(&m.source_vertices);
            }
            if !target_vertices.is_null() {
                slice_mut(target_vertices, n, "target_vertices")?
                    .copy_from_slice(&m.target_vertices);
            }
            if !confidence.is_null() {
                let c = slice_mut(confidence, n, "confidence")?;
                for (dst, x) in c.iter_mut().zip(&m.matches) {
                    *dst = x.confidence;
                }
            }
        }
        Ok(())
    })
}

/// As `ldf_matches_get`, but the point indices: row `i` of the first features (the
/// order of `ldf_features_vertices`) into `source_points`, row of the second into
/// `target_points`. Either may be NULL; each non-NULL one holds `capacity` values.
#[no_mangle]
pub unsafe extern "C" fn ldf_matches_points(
    matches: *const LdfMatches,
    source_points: *mut u32,
    target_points: *mut u32,
    capacity_values: usize,
) -> LdfStatus {
    guard_here(|| {
        let m = matches_ref(matches)?;
        let n = m.matches.len();
        capacity(n, capacity_values, "each output")?;
        // SAFETY: as in ldf_matches_get.
        unsafe {
            if !source_points.is_null() {
                let s = slice_mut(source_points, n, "source_points")?;
                for (dst, x) in s.iter_mut().zip(&m.matches) {
                    *dst = x.source;
                }
            }
            if !target_points.is_null() {
                let t = slice_mut(target_points, n, "target_points")?;
                for (dst, x) in t.iter_mut().zip(&m.matches) {
                    *dst = x.target;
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
        let c = default_params();
        assert_eq!(match_params(&c).unwrap(), MatchParams::default());
        let mut on = c;
        on.orient = 1;
        assert_eq!(
            match_params(&on).unwrap().orient,
            Some(MatchParams::default().orient.unwrap_or_default())
        );
        assert_eq!(
            LDF_MAX_SPECTRAL_ASSIGNMENTS,
            crate::matching::spectral::MAX_ASSIGNMENTS
        );
    }
}
