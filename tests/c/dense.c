/* C test of the dense map (ldf_match_dense, ldf_dense_params_default, ldf_dense_map_*):
 * a small bumpy grid, with unreferenced vertices in front so that the caller's
 * numbering differs from the working one, mapped to itself (every vertex to itself,
 * the unreferenced ones marked), every accessor, every documented error path, and a
 * cancelled call that makes nothing. Its own program (tests/c_smoke.rs builds it). */
#include "dense_grid.h"

#include <stdlib.h>

int main(void) {
    static uint64_t fake[16];
    static uint32_t targets[NV], corners[3 * NV];
    static double confidence[NV], weights[3 * NV];
    LdfMesh *ma = bumpy_grid(0.0), *mb = bumpy_grid(0.4);
    const LdfMesh *meshes[2];
    LdfModelParams p;
    LdfModel *model = NULL;
    LdfFeatures *fa = NULL, *fb = NULL, *bare = NULL;
    LdfExtractParams ep;
    LdfDenseParams dp, bad;
    LdfDenseMap *map = NULL, *const SENTINEL = (LdfDenseMap *)fake, *untouched = SENTINEL;
    int calls = 0, right = 0, ok_conf = 1, ok_bary = 1;
    size_t i;
    CHECK(ma != NULL && mb != NULL);
    if (!ma || !mb) return 1;
    meshes[0] = ma;
    meshes[1] = mb;
    CHECK(ldf_model_params_default(&p) == LDF_OK);
    small_model_params(&p);
    CHECK(ldf_model_train(meshes, 2, &p, &model) == LDF_OK && model != NULL);
    CHECK(ldf_extract(model, ma, NULL, &fa) == LDF_OK);
    CHECK(ldf_extract(model, mb, NULL, &fb) == LDF_OK);
    CHECK(ldf_extract_params_default(&ep) == LDF_OK);
    ep.geometry = 0;
    CHECK(ldf_extract(model, mb, &ep, &bare) == LDF_OK);

    /* Defaults: raw seeds with the orientation test, k 20 -> 100. */
    CHECK(ldf_dense_params_default(&dp) == LDF_OK);
    CHECK(dp.seeds.method == LDF_MATCH_RAW && dp.seeds.orient == 1);
    CHECK(dp.k_start == 20 && dp.k_end == 100 && dp.step == 2 && dp.vertex_rounds == 1);
    CHECK(dp.barycentric == 0 && dp.progress == NULL && dp.progress_user_data == NULL);
    CHECK(dp.exact_search == 0 && dp.laplacian == LDF_LAPLACIAN_COTAN);
    EXPECT_ERR(ldf_dense_params_default(NULL), LDF_ERR_NULL, "out");

    /* The mesh to itself: every vertex to itself, in the caller's numbering. */
    dp.k_end = 40;
    dp.barycentric = 1;
    CHECK(ldf_match_dense(ma, fa, ma, fa, &dp, &map) == LDF_OK && map != NULL);
    CHECK(ldf_dense_map_count(map) == NV);
    CHECK(ldf_dense_map_count(NULL) == 0 && ldf_dense_map_count((const LdfDenseMap *)fake) == 0);
    CHECK(ldf_dense_map_get(map, targets, confidence, NV) == LDF_OK);
    CHECK(ldf_dense_map_get(map, NULL, NULL, NV) == LDF_OK);
    CHECK(ldf_dense_map_barycentric(map, corners, weights, NV) == LDF_OK);
    for (i = 0; i < PAD; ++i) {
        CHECK(targets[i] == LDF_DENSE_LEFT_OUT && isnan(confidence[i]));
        CHECK(corners[3 * i] == LDF_DENSE_LEFT_OUT && isnan(weights[3 * i]));
    }
    for (i = PAD; i < NV; ++i) {
        double s = weights[3 * i] + weights[3 * i + 1] + weights[3 * i + 2];
        right += targets[i] == i;
        if (!(confidence[i] > 0.0 && confidence[i] <= 1.0)) ok_conf = 0;
        if (fabs(s - 1.0) > 1e-9 || weights[3 * i] < 0 || weights[3 * i + 1] < 0 || weights[3 * i + 2] < 0)
            ok_bary = 0;
    }
    CHECK(right == NX * NX);
    CHECK(ok_conf && ok_bary);
    EXPECT_ERR(ldf_dense_map_get(map, targets, NULL, NV - 1), LDF_ERR_BUFFER_TOO_SMALL, "holds");
    EXPECT_ERR(ldf_dense_map_get(NULL, targets, NULL, NV), LDF_ERR_NULL, "map");
    EXPECT_ERR(ldf_dense_map_get((const LdfDenseMap *)fake, targets, NULL, NV), LDF_ERR_INVALID_ARG, "live");
    EXPECT_ERR(ldf_dense_map_barycentric(map, corners, weights, NV - 1), LDF_ERR_BUFFER_TOO_SMALL, "holds");
    ldf_dense_map_free(map);
    ldf_dense_map_free(NULL);

    /* The same on the intrinsic Delaunay Laplacian. */
    map = NULL;
    dp.laplacian = LDF_LAPLACIAN_INTRINSIC_DELAUNAY;
    CHECK(ldf_match_dense(ma, fa, ma, fa, &dp, &map) == LDF_OK && map != NULL);
    CHECK(ldf_dense_map_get(map, targets, confidence, NV) == LDF_OK);
    right = 0;
    for (i = PAD; i < NV; ++i) right += targets[i] == i;
    CHECK(right == NX * NX);
    ldf_dense_map_free(map);
    dp.laplacian = LDF_LAPLACIAN_COTAN;

    /* Another pose: a map, without triangle points. */
    map = NULL;
    CHECK(ldf_match_dense(ma, fa, mb, fb, NULL, &map) == LDF_OK && map != NULL);
    CHECK(ldf_dense_map_get(map, targets, confidence, NV) == LDF_OK);
    for (i = PAD; i < NV; ++i) CHECK(targets[i] >= PAD && targets[i] < NV && !isnan(confidence[i]));
    EXPECT_ERR(ldf_dense_map_barycentric(map, corners, weights, NV), LDF_ERR_INVALID_ARG, "barycentric");
    ldf_dense_map_free(map);

    /* Errors: nothing written. */
    EXPECT_ERR(ldf_match_dense(NULL, fa, mb, fb, NULL, &untouched), LDF_ERR_NULL, "a");
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, NULL, NULL, &untouched), LDF_ERR_NULL, "fb");
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, NULL, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_match_dense((const LdfMesh *)fake, fa, mb, fb, NULL, &untouched), LDF_ERR_INVALID_ARG, "live");
    EXPECT_ERR(ldf_match_dense(ma, fb, mb, fa, NULL, &untouched), LDF_ERR_INVALID_ARG, "not extracted");
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, bare, NULL, &untouched), LDF_ERR_INVALID_ARG, "geometry");
    bad = dp;
    bad.k_start = 0;
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, &bad, &untouched), LDF_ERR_INVALID_ARG, "k_start");
    bad = dp;
    bad.barycentric = 2;
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, &bad, &untouched), LDF_ERR_INVALID_ARG, "barycentric");
    bad = dp;
    bad.trim = -0.5;
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, &bad, &untouched), LDF_ERR_INVALID_ARG, "trim");
    bad = dp;
    bad.laplacian = 2;
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, &bad, &untouched), LDF_ERR_INVALID_ARG, "laplacian");
    bad = dp;
    bad.seeds.method = 7;
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, &bad, &untouched), LDF_ERR_INVALID_ARG, "method");
    bad = dp;
    bad.progress = cancel_now;
    bad.progress_user_data = &calls;
    EXPECT_ERR(ldf_match_dense(ma, fa, mb, fb, &bad, &untouched), LDF_ERR_CANCELLED, "cancel");
    CHECK(calls >= 1);
    CHECK(untouched == SENTINEL);

    ldf_features_free(fa);
    ldf_features_free(fb);
    ldf_features_free(bare);
    ldf_model_free(model);
    ldf_mesh_free(ma);
    ldf_mesh_free(mb);
    printf("dense: %d checks, %d failed\n", checks, failures);
    return failures != 0;
}
