/* C test of a collection's dense maps (ldf_match_collection_dense): three copies of one
 * bumpy grid (with unreferenced vertices in front, so that the caller's numbering
 * differs from the working one) map each to each exactly and the vote moves nothing;
 * three poses give a map per pair in the caller's numbering; every documented error
 * path, and a cancelled call that writes nothing. Its own program (tests/c_smoke.rs
 * builds it). */
#include "dense_grid.h"

#include <stdlib.h>

enum { SHAPES = 3, PAIRS = SHAPES * (SHAPES - 1) };

/* Every pair's map: PAD vertices left out, the others in range with a finite
 * confidence; returns how many vertices went to their own number. */
static int check_maps(LdfDenseMap *const *maps) {
    static uint32_t targets[NV];
    static double confidence[NV];
    int p, same = 0;
    size_t i;
    for (p = 0; p < PAIRS; ++p) {
        CHECK(maps[p] != NULL && ldf_dense_map_count(maps[p]) == NV);
        CHECK(ldf_dense_map_get(maps[p], targets, confidence, NV) == LDF_OK);
        for (i = 0; i < PAD; ++i) CHECK(targets[i] == LDF_DENSE_LEFT_OUT && isnan(confidence[i]));
        for (i = PAD; i < NV; ++i) {
            CHECK(targets[i] >= PAD && targets[i] < NV && !isnan(confidence[i]));
            same += targets[i] == i;
        }
    }
    return same;
}

static void free_maps(LdfDenseMap **maps) {
    int p;
    for (p = 0; p < PAIRS; ++p) {
        ldf_dense_map_free(maps[p]);
        maps[p] = NULL;
    }
}

int main(void) {
    static uint64_t fake[16];
    const double phases[SHAPES] = {0.0, 0.4, 0.8};
    LdfMesh *copies[SHAPES], *poses[SHAPES];
    LdfFeatures *fc[SHAPES], *fp[SHAPES], *bare = NULL;
    const LdfMesh *mc[SHAPES], *mp[SHAPES], *dead_mesh[SHAPES];
    const LdfFeatures *xc[SHAPES], *xp[SHAPES], *swapped[SHAPES], *no_geometry[SHAPES];
    size_t pairs[2 * PAIRS], moved[PAIRS], self_pair[2] = {1, 1}, far_pair[2] = {0, SHAPES};
    LdfModelParams p;
    LdfModel *model = NULL;
    LdfExtractParams ep;
    LdfDenseParams dp, bad;
    LdfCycleParams cp, bad_cycle;
    LdfDenseMap *maps[PAIRS], *const SENTINEL = (LdfDenseMap *)fake, *untouched[PAIRS];
    int i, j, k = 0, calls = 0, ok = 1;
    for (i = 0; i < SHAPES; ++i) {
        copies[i] = bumpy_grid(0.0);
        poses[i] = bumpy_grid(phases[i]);
        CHECK(copies[i] != NULL && poses[i] != NULL);
        if (!copies[i] || !poses[i]) return 1;
        mc[i] = copies[i];
        mp[i] = poses[i];
        for (j = 0; j < SHAPES; ++j)
            if (j != i) {
                pairs[k++] = (size_t)i;
                pairs[k++] = (size_t)j;
            }
    }
    for (i = 0; i < PAIRS; ++i) maps[i] = NULL, untouched[i] = SENTINEL;
    CHECK(ldf_model_params_default(&p) == LDF_OK);
    small_model_params(&p);
    CHECK(ldf_model_train(mp, 2, &p, &model) == LDF_OK && model != NULL);
    for (i = 0; i < SHAPES; ++i) {
        CHECK(ldf_extract(model, copies[i], NULL, &fc[i]) == LDF_OK);
        CHECK(ldf_extract(model, poses[i], NULL, &fp[i]) == LDF_OK);
        xc[i] = fc[i];
        xp[i] = fp[i];
    }
    CHECK(ldf_extract_params_default(&ep) == LDF_OK);
    ep.geometry = 0;
    CHECK(ldf_extract(model, poses[2], &ep, &bare) == LDF_OK);
    CHECK(ldf_dense_params_default(&dp) == LDF_OK);
    dp.k_end = 40;
    CHECK(ldf_cycle_params_default(&cp) == LDF_OK);

    /* Three copies of one mesh: every map is the identity, and the vote moves nothing. */
    CHECK(ldf_match_collection_dense(mc, xc, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, maps, moved) == LDF_OK);
    CHECK(check_maps(maps) == PAIRS * NX * NX);
    for (i = 0; i < PAIRS; ++i) ok &= moved[i] == 0;
    CHECK(ok);
    free_maps(maps);

    /* Three poses, the defaults for the cycle and no counts asked for: a map per pair. */
    CHECK(ldf_match_collection_dense(mp, xp, SHAPES, pairs, PAIRS, &dp, NULL, NULL, NULL, maps, NULL) == LDF_OK);
    check_maps(maps);
    free_maps(maps);

    /* Errors: nothing written. */
    for (i = 0; i < SHAPES; ++i) {
        dead_mesh[i] = i == 1 ? (const LdfMesh *)fake : mp[i];
        swapped[i] = xp[(i + 1) % SHAPES];
        no_geometry[i] = i == 2 ? bare : xp[i];
    }
    EXPECT_ERR(ldf_match_collection_dense(NULL, xp, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_NULL, "meshes");
    EXPECT_ERR(ldf_match_collection_dense(mp, NULL, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_NULL, "features");
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, NULL, PAIRS, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_NULL, "pairs");
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, NULL, NULL),
               LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_match_collection_dense(dead_mesh, xp, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "live");
    EXPECT_ERR(ldf_match_collection_dense(mp, swapped, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "extracted");
    EXPECT_ERR(ldf_match_collection_dense(mp, no_geometry, SHAPES, pairs, PAIRS, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "geometry");
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, self_pair, 1, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "itself");
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, far_pair, 1, &dp, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "range");
    bad = dp;
    bad.k_start = 0;
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, pairs, PAIRS, &bad, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "k_start");
    bad = dp;
    bad.progress = cancel_now;
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, pairs, PAIRS, &bad, &cp, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "progress");
    bad_cycle = cp;
    bad_cycle.tolerance = -1.0;
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, pairs, PAIRS, &dp, &bad_cycle, NULL, NULL, untouched, NULL),
               LDF_ERR_INVALID_ARG, "tolerance");
    EXPECT_ERR(ldf_match_collection_dense(mp, xp, SHAPES, pairs, PAIRS, &dp, &cp, cancel_now, &calls, untouched, moved),
               LDF_ERR_CANCELLED, "cancel");
    CHECK(calls >= 1);
    ok = 1;
    for (i = 0; i < PAIRS; ++i) ok &= untouched[i] == SENTINEL;
    CHECK(ok);

    for (i = 0; i < SHAPES; ++i) {
        ldf_features_free(fc[i]);
        ldf_features_free(fp[i]);
        ldf_mesh_free(copies[i]);
        ldf_mesh_free(poses[i]);
    }
    ldf_features_free(bare);
    ldf_model_free(model);
    printf("collection_dense: %d checks, %d failed\n", checks, failures);
    return failures != 0;
}
