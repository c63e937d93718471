//! Matching over a collection of shapes (`ldf_match_collection`): each listed pair's
//! map picked among ZoomOut's candidates by cycle consistency with the others
//! (`crate::matching::cycle`); and a collection's dense maps voted through its cycles
//! (`ldf_match_collection_dense`).

use std::ffi::c_void;

use super::args::{read_params, slice, slice_mut};
use super::dense::{boxed_dense_map, default_params as default_dense, dense_params, LdfDenseMap};
use super::features::features_ref;
use super::matches::{boxed_matches, default_params, match_params, need_geometry, LdfMatches};
use super::mesh::mesh_ref;
use super::progress::{LdfProgressFn, Watched};
use super::status::{guard, guard_here, LdfStatus};
use crate::error::{Error, Result};
use crate::matching::cycle::{match_collection, match_collection_dense, CycleParams};

/// The parameters of the cycle-consistent pick (`ldf_match_collection`).
#[repr(C)]
#[derive(Clone, Copy)]
pub struct LdfCycleParams {
    /// Two images agree within this geodesic distance, a fraction of the target shape's
    /// diameter; > 0. Default 0.08.
    pub tolerance: f64,
    /// At most this many rounds (each visits every pair once); >= 1. Default 8.
    pub rounds: usize,
    /// Rounds of the pointwise vote after the picks: each point of `x` takes, among its
    /// images directly and through every listed `x -> c -> y`, the one most agree with
    /// (the direct one counting twice and winning ties; kept where fewer than three are
    /// known). 0: none, the
    /// picked maps as they are. At most `LDF_MAX_VOTE_ROUNDS`. Default 1.
    pub vote_rounds: usize,
}

/// The most rounds of the pointwise vote (`LdfCycleParams.vote_rounds`).
// A literal, so cbindgen can emit it; a test ties it to the Rust constant.
pub const LDF_MAX_VOTE_ROUNDS: usize = 16;

fn cycle_params(c: &LdfCycleParams) -> CycleParams {
    CycleParams {
        tolerance: c.tolerance,
        rounds: c.rounds,
        vote_rounds: c.vote_rounds,
    }
}

fn default_cycle() -> LdfCycleParams {
    let d = CycleParams::default();
    LdfCycleParams {
        tolerance: d.tolerance,
        rounds: d.rounds,
        vote_rounds: d.vote_rounds,
    }
}

/// Fills `*out` with the defaults (the Rust `CycleParams::default()`). NULL `out`:
/// `LDF_ERR_NULL`.
#[no_mangle]
pub unsafe extern "C" fn ldf_cycle_params_default(out: *mut LdfCycleParams) -> LdfStatus {
    guard_here(|| {
        // SAFETY: checked non-NULL and aligned; the caller promises it is writable.
        unsafe { slice_mut(out, 1, "out")?[0] = default_cycle() };
        Ok(())
    })
}

/// Matches `pair_count` ordered pairs of a collection of `count` features (`features`,
/// an array of handles; `pairs`, `2 x pair_count` indices into it, pair `i` from
/// `pairs[2i]` to `pairs[2i + 1]`) by `params` (NULL: the defaults; features extracted
/// with geometry). With ZoomOut from several starts (`zoomout = 1`,
/// `zoomout_params.flips >= 1`, features extracted with the basis) it picks each pair's
/// map among the starts' results by agreement with the maps composed through the other
/// shapes (`x -> c -> y` where both are listed), with `cycle` (NULL: the defaults);
/// otherwise each pair has its one map. Then `cycle.vote_rounds` rounds of a pointwise
/// vote through the same triangles correct the maps point by point (two points may
/// then share an image). List the pairs that close such triangles: every ordered pair
/// of a few shapes, or each shape to and from a few hub shapes; a pair in none keeps
/// its own map. The picks suit near-isometric collections (one body in many poses;
/// SCAPE: 79.3% -> 89.0% within 0.08 D, 92.9% with the vote); on TOSCA and FAUST they
/// harm, and one start with the vote is better (TOSCA 92.4% -> 93.2% within 0.125 D,
/// FAUST 76.4% -> 84.3% within 0.08 D; README, "Evaluation"). `out` receives `pair_count` new
/// handles, pair `i`'s matches in `out[i]` (free each with `ldf_matches_free`), written
/// only on success. Cost: `2^flips` ZoomOuts per pair, in parallel over pairs; `progress`
/// (NULL: none) hears the share of pairs matched and may cancel (`LDF_ERR_CANCELLED`,
/// nothing written). Thread-safe; the same result whatever the thread count.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (dead handles, an index out of range,
/// a pair from a shape to itself or listed twice, features of different models or kinds
/// (all must be of one model and kind), features of different dimensions or
/// without geometry, without the basis where ZoomOut is asked for, any parameter outside
/// its domain); `LDF_ERR_TOO_LARGE` (as `ldf_match`); `LDF_ERR_CANCELLED`.
#[no_mangle]
pub unsafe extern "C" fn ldf_match_collection(
    features: *const *const super::features::LdfFeatures,
    count: usize,
    pairs: *const usize,
    pair_count: usize,
    params: *const super::matches::LdfMatchParams,
    cycle: *const LdfCycleParams,
    progress: LdfProgressFn,
    progress_user_data: *mut c_void,
    out: *mut *mut LdfMatches,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller promises `pair_count` writable pointers, or NULL.
        let out = unsafe { slice_mut(out, pair_count, "out")? };
        // SAFETY: the caller promises `count` handles and `2 x pair_count` indices.
        let handles = unsafe { slice(features, count, "features")? };
        let list = unsafe { pair_list(pairs, pair_count)? };
        let shapes = handles
            .iter()
            .enumerate()
            .map(|(i, &f)| {
                let name = format!("features[{i}]");
                let f = features_ref(f, &name)?;
                need_geometry(f, &name, "cycle-consistent matching")?;
                Ok(f)
            })
            .collect::<Result<Vec<_>>>()?;
        let all: Vec<&crate::extract::Features> = shapes.iter().map(|f| &f.features).collect();
        crate::matching::cycle::check_collection(&all)?;
        // SAFETY: the caller promises a params struct or NULL.
        let p = unsafe { read_params(params, default_params())? };
        let mp = match_params(&p)?;
        // SAFETY: as above.
        let c = unsafe { read_params(cycle, default_cycle())? };
        let sets: Vec<_> = shapes.iter().map(|f| f.features.point_set()).collect();
        let watched = Watched::new(progress, progress_user_data);
        let found = watched.finish(
            match_collection(&sets, &list, &mp, &cycle_params(&c), &watched),
            "cycle-consistent matching",
        )?;
        for ((slot, m), &(x, y)) in out.iter_mut().zip(found.maps).zip(&list) {
            *slot = boxed_matches(m, &shapes[x].input_vertices, &shapes[y].input_vertices);
        }
        Ok(())
    })
}

/// The `2 x pair_count` indices at `pairs` as ordered pairs.
///
/// # Safety
/// `pairs` is NULL or points to `2 x pair_count` readable indices.
unsafe fn pair_list(pairs: *const usize, pair_count: usize) -> Result<Vec<(usize, usize)>> {
    let len = pair_count
        .checked_mul(2)
        .ok_or_else(|| Error::InvalidArgument(format!("pair_count {pair_count} is absurd")))?;
    // SAFETY: the caller's promise, passed on.
    let flat = unsafe { slice(pairs, len, "pairs")? };
    Ok(flat.chunks_exact(2).map(|p| (p[0], p[1])).collect())
}

/// The dense map of every listed ordered pair of a collection, corrected by its cycles:
/// `meshes` and `features` are `count` handles each (`features[i]` extracted from
/// `meshes[i]` with geometry, all by one model and of one kind), `pairs` `2 x
/// pair_count` indices into them (pair `i` from `pairs[2i]` to `pairs[2i + 1]`). Each
/// pair is first mapped as `ldf_match_dense` maps it with `params` (NULL: the
/// defaults); each map is then read on the source's feature points, those point maps
/// are voted through the listed triangles `x -> c -> y` (`cycle.vote_rounds` rounds, as
/// in `ldf_match_collection`), and each pair whose vote moved at least 15% of its
/// feature points is mapped again from its voted points; the others keep their map. The
/// vote and remake repeat on the maps made until a round changes none (at most 4
/// rounds).
/// List pairs that close triangles (every ordered pair of a few shapes, or each shape to
/// and from a few hubs). On five posed tubes, 3 of 5 wrong maps of 20 were mended and
/// none made worse (docs/dense.md, "A collection from dense maps"). `out` receives
/// `pair_count` new dense maps (free each with `ldf_dense_map_free`) and `moved`, when
/// not NULL, `pair_count` counts of the feature points whose image the collection
/// changed (0: the pair kept its own map); both written only on success. `progress` (NULL: none) hears the share done and may cancel
/// (`LDF_ERR_CANCELLED`, nothing written); `params->progress` must be NULL (the
/// collection reports through `progress`). Cost: one dense map per pair and one more per
/// pair the vote changes, in parallel over pairs. Thread-safe; the same result whatever
/// the thread count.
/// Errors: `LDF_ERR_NULL`; `LDF_ERR_INVALID_ARG` (dead handles, features not of their
/// mesh, of different models or kinds, or without geometry, an index out of range, a
/// pair from a shape to itself or listed twice, `params->progress` set, a parameter
/// outside its domain); `LDF_ERR_NUMERICAL`; `LDF_ERR_CANCELLED`.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn ldf_match_collection_dense(
    meshes: *const *const super::mesh::LdfMesh,
    features: *const *const super::features::LdfFeatures,
    count: usize,
    pairs: *const usize,
    pair_count: usize,
    params: *const super::dense::LdfDenseParams,
    cycle: *const LdfCycleParams,
    progress: LdfProgressFn,
    progress_user_data: *mut c_void,
    out: *mut *mut LdfDenseMap,
    moved: *mut usize,
) -> LdfStatus {
    guard(|| {
        // SAFETY: the caller promises `pair_count` writable pointers, or NULL.
        let out = unsafe { slice_mut(out, pair_count, "out")? };
        // SAFETY: the caller promises `count` handles in each array and `2 x
        // pair_count` indices.
        let (mesh_handles, feature_handles, list) = unsafe {
            (
                slice(meshes, count, "meshes")?,
                slice(features, count, "features")?,
                pair_list(pairs, pair_count)?,
            )
        };
        let moved = if moved.is_null() {
            None
        } else {
            // SAFETY: non-NULL; the caller promises `pair_count` writable counts.
            Some(unsafe { slice_mut(moved, pair_count, "moved")? })
        };
        let ms = mesh_handles
            .iter()
            .enumerate()
            .map(|(i, &m)| mesh_ref(m, &format!("meshes[{i}]")))
            .collect::<Result<Vec<_>>>()?;
        let fs = feature_handles
            .iter()
            .enumerate()
            .map(|(i, &f)| {
                let name = format!("features[{i}]");
                let f = features_ref(f, &name)?;
                need_geometry(f, &name, "the collection's dense maps")?;
                Ok(&f.features)
            })
            .collect::<Result<Vec<_>>>()?;
        // SAFETY: the caller promises a params struct or NULL.
        let p = unsafe { read_params(params, default_dense())? };
        if p.progress.is_some() {
            return Err(Error::InvalidArgument(
                "params->progress is set: the collection reports through its own \
                 progress argument (leave params->progress NULL)"
                    .into(),
            ));
        }
        let dp = dense_params(&p)?;
        // SAFETY: as above.
        let c = unsafe { read_params(cycle, default_cycle())? };
        let watched = Watched::new(progress, progress_user_data);
        let made = watched.finish(
            match_collection_dense(&ms, &fs, &list, &dp, &cycle_params(&c), &watched),
            "the collection's dense maps",
        )?;
        if let Some(moved) = moved {
            moved.copy_from_slice(&made.voted);
        }
        for (slot, map) in out.iter_mut().zip(made.maps) {
            *slot = boxed_dense_map(map);
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_c_defaults_are_the_rust_defaults() {
        let c = default_cycle();
        let d = CycleParams::default();
        assert_eq!(
            (c.tolerance, c.rounds, c.vote_rounds),
            (d.tolerance, d.rounds, d.vote_rounds)
        );
        assert_eq!(LDF_MAX_VOTE_ROUNDS, crate::matching::cycle::MAX_VOTE_ROUNDS);
    }
}
