/* C smoke test of the model, extraction and matching calls (ldf_model_*, ldf_extract,
 * ldf_features_*, ldf_match, ldf_symmetry, ldf_matches_*): every export, every
 * documented error path. Part of the smoke test binary: smoke.c's main calls
 * test_model(dir). Kept fast: two small bumpy grids, a 6-word codebook, a 21-16-8
 * network trained for 2 epochs, 30 feature points per shape. */
#include "smoke.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

void test_model(const char *dir);
void test_tuning(const char *dir);

enum { NX = 14, PAD = 2, NV = PAD + NX * NX, WORDS = 6, BOF = WORDS * (WORDS + 1) / 2, DIM = 8, SAMPLES = 30 };

/* An NX x NX grid on [0,1]^2 lifted by a bump, with PAD unreferenced vertices in front,
 * so the caller's numbering (grid vertex v is PAD + v) differs from the working one. */
static LdfMesh *bumpy_grid(double phase) {
    static double xyz[3 * NV];
    static uint32_t tri[6 * (NX - 1) * (NX - 1)];
    LdfMesh *m = NULL;
    int i, j, t = 0;
    for (i = 0; i < 3 * PAD; ++i) xyz[i] = 5.0 + i; /* unreferenced */
    for (j = 0; j < NX; ++j)
        for (i = 0; i < NX; ++i) {
            double x = (double)i / (NX - 1), y = (double)j / (NX - 1);
            double *p = xyz + 3 * (PAD + j * NX + i);
            p[0] = x;
            p[1] = y;
            p[2] = 0.15 * sin(3.0 * x + phase) * cos(2.0 * y + 0.5 * phase) + 0.05 * x * y;
        }
    for (j = 0; j + 1 < NX; ++j)
        for (i = 0; i + 1 < NX; ++i) {
            uint32_t a = (uint32_t)(PAD + j * NX + i), b = a + 1, c = a + NX, d = c + 1;
            tri[t++] = a; tri[t++] = b; tri[t++] = d;
            tri[t++] = a; tri[t++] = d; tri[t++] = c;
        }
    if (ldf_mesh_new(xyz, NV, tri, (size_t)t / 3, &m) != LDF_OK) m = NULL;
    return m;
}

struct progress_log { int calls; double last; int monotone; int cancel_at_call; };

static int32_t log_progress(double fraction, void *user_data) {
    struct progress_log *log = user_data;
    if (fraction < log->last || fraction < 0 || fraction > 1) log->monotone = 0;
    log->last = fraction;
    log->calls++;
    return log->cancel_at_call > 0 && log->calls >= log->cancel_at_call;
}

/* Cancels at the last report only, after the work is done: still LDF_ERR_CANCELLED. */
static int32_t stop_at_end(double fraction, void *user_data) {
    (void)user_data;
    return fraction >= 1.0;
}

static void small_params(LdfModelParams *p) {
    CHECK(ldf_model_params_default(p) == LDF_OK);
    p->codebook.n_words = WORDS;
    p->codebook.sihks.spectrum.k = 30;
    p->dbn.n_layers = 2;
    p->dbn.layer_sizes[0] = 16;
    p->dbn.layer_sizes[1] = DIM;
    p->dbn.epochs = 2;
    p->dbn.batch_size = 10;
    p->samples = SAMPLES;
}


/* The features' values and vertices, copied out (caller frees). */
static float *features_of(const LdfFeatures *f, uint32_t **vertices) {
    size_t n = ldf_features_count(f), d = ldf_features_dim(f);
    float *data = malloc(sizeof(float) * (n * d + 1));
    *vertices = malloc(sizeof(uint32_t) * (n + 1));
    CHECK(ldf_features_data(f, data, n * d) == LDF_OK);
    CHECK(ldf_features_vertices(f, *vertices, n) == LDF_OK);
    return data;
}

static int same_features(const LdfFeatures *x, const LdfFeatures *y) {
    size_t n = ldf_features_count(x), d = ldf_features_dim(x);
    uint32_t *vx, *vy;
    float *fx, *fy;
    int same;
    if (n != ldf_features_count(y) || d != ldf_features_dim(y)) return 0;
    fx = features_of(x, &vx);
    fy = features_of(y, &vy);
    same = memcmp(fx, fy, sizeof(float) * n * d) == 0 && memcmp(vx, vy, sizeof(uint32_t) * n) == 0;
    free(fx); free(fy); free(vx); free(vy);
    return same;
}

static void check_geometry(const LdfFeatures *f) {
    size_t n = ldf_features_count(f), i, j;
    double *d = malloc(sizeof(double) * n * n), *pos = malloc(sizeof(double) * 3 * n),
           *nrm = malloc(sizeof(double) * 3 * n), diameter = -1;
    uint32_t *v = malloc(sizeof(uint32_t) * n);
    int sym = 1, pos_ok = 1, unit = 1;
    CHECK(ldf_features_has_geometry(f) == 1);
    CHECK(ldf_features_diameter(f, &diameter) == LDF_OK && diameter > 1.0 && diameter < 2.0);
    CHECK(ldf_features_distances(f, d, n * n) == LDF_OK);
    CHECK(ldf_features_positions(f, pos, nrm, 3 * n) == LDF_OK);
    CHECK(ldf_features_positions(f, pos, NULL, 3 * n) == LDF_OK);
    CHECK(ldf_features_vertices(f, v, n) == LDF_OK);
    for (i = 0; i < n; ++i) {
        uint32_t g = v[i] - PAD;
        double len = sqrt(nrm[3 * i] * nrm[3 * i] + nrm[3 * i + 1] * nrm[3 * i + 1] + nrm[3 * i + 2] * nrm[3 * i + 2]);
        if (d[i * n + i] != 0) sym = 0;
        for (j = 0; j < n; ++j)
            if (d[i * n + j] != d[j * n + i] || d[i * n + j] < 0 || d[i * n + j] > diameter * 1.2) sym = 0;
        if (v[i] < PAD || v[i] >= NV) pos_ok = 0;
        else if (fabs(pos[3 * i] - (double)(g % NX) / (NX - 1)) > 1e-12 ||
                 fabs(pos[3 * i + 1] - (double)(g / NX) / (NX - 1)) > 1e-12) pos_ok = 0;
        if (fabs(len - 1) > 1e-9) unit = 0;
    }
    CHECK(sym && pos_ok && unit);
    free(d); free(pos); free(nrm); free(v);
}

static void test_extract(const LdfModel *model, LdfMesh *m, LdfMesh *m2) {
    static uint64_t fake[16];
    LdfExtractParams ep, q;
    LdfFeatures *f = NULL, *g = NULL, *raw_a = NULL;
    LdfFeatures *const SENTINEL = (LdfFeatures *)fake;
    LdfFeatures *untouched = SENTINEL;
    uint32_t pts[3] = {PAD + 0, PAD + 97, PAD + 150}, back[3], bad_pts[2] = {PAD + 3, NV + 4};
    uint32_t left_out = 1;
    float vals[SAMPLES * BOF];
    double diameter = 0, dist[9];
    struct progress_log log = {0, 0.0, 1, 0};
    size_t i;
    int ok;

    CHECK(ldf_extract_params_default(&ep) == LDF_OK);
    CHECK(ep.kind == LDF_FEATURE_LDF && ep.vertices == NULL && ep.n_vertices == 0 && ep.geometry == 1);
    CHECK(ep.progress == NULL && ep.progress_user_data == NULL && ep.basis == 0);
    EXPECT_ERR(ldf_extract_params_default(NULL), LDF_ERR_NULL, "out");

    /* The model's own samples, NULL params. */
    CHECK(ldf_extract(model, m, NULL, &f) == LDF_OK && f != NULL);
    CHECK(ldf_features_count(f) == SAMPLES && ldf_features_dim(f) == DIM);
    CHECK(ldf_features_kind(f) == LDF_FEATURE_LDF);
    CHECK(ldf_features_data(f, vals, SAMPLES * DIM) == LDF_OK);
    for (i = 0, ok = 1; i < SAMPLES * DIM; ++i) if (!(vals[i] > 0 && vals[i] < 1)) ok = 0;
    CHECK(ok);
    check_geometry(f);
    /* The same with the defaults spelled out, with a progress log. */
    ep.progress = log_progress;
    ep.progress_user_data = &log;
    CHECK(ldf_extract(model, m, &ep, &g) == LDF_OK);
    CHECK(same_features(f, g) && log.monotone && log.last == 1.0);
    ldf_features_free(g);

    /* Caller points, in the caller's numbering. */
    ep.vertices = pts;
    ep.n_vertices = 3;
    CHECK(ldf_extract(model, m, &ep, &g) == LDF_OK);
    CHECK(ldf_features_count(g) == 3 && ldf_features_vertices(g, back, 3) == LDF_OK);
    CHECK(memcmp(back, pts, sizeof pts) == 0);
    check_geometry(g);
    CHECK(ldf_features_distances(g, dist, 9) == LDF_OK && dist[1] > 0.3 && dist[2] > 0.3);
    ldf_features_free(g);

    /* Other kinds; without geometry. */
    q = ep;
    q.kind = LDF_FEATURE_LGABOF;
    q.geometry = 0;
    CHECK(ldf_extract(model, m, &q, &g) == LDF_OK);
    CHECK(ldf_features_dim(g) == BOF && ldf_features_kind(g) == LDF_FEATURE_LGABOF && ldf_features_has_geometry(g) == 0);
    CHECK(ldf_features_data(g, vals, 3 * BOF) == LDF_OK);
    for (i = 0, ok = 1; i < 3; ++i) {
        float top = 0;
        size_t k;
        for (k = 0; k < BOF; ++k) if (vals[i * BOF + k] > top) top = vals[i * BOF + k];
        if (top != 1.0f) ok = 0;
    }
    CHECK(ok);
    EXPECT_ERR(ldf_features_diameter(g, &diameter), LDF_ERR_INVALID_ARG, "without geometry");
    EXPECT_ERR(ldf_features_distances(g, dist, 9), LDF_ERR_INVALID_ARG, "without geometry");
    EXPECT_ERR(ldf_features_positions(g, dist, NULL, 9), LDF_ERR_INVALID_ARG, "without geometry");
    CHECK(diameter == 0);
    ldf_features_free(g);
    q.kind = LDF_FEATURE_SIHKS;
    CHECK(ldf_extract(model, m, &q, &g) == LDF_OK);
    CHECK(ldf_features_dim(g) == 6 && ldf_features_kind(g) == LDF_FEATURE_SIHKS);
    ldf_features_free(g);
    q.kind = LDF_FEATURE_LDF;
    q.vertices = NULL;
    q.n_vertices = 0;
    CHECK(ldf_extract(model, m2, &q, &raw_a) == LDF_OK && ldf_features_count(raw_a) == SAMPLES);

    /* Refused arguments; *out untouched. */
    EXPECT_ERR(ldf_extract(NULL, m, NULL, &untouched), LDF_ERR_NULL, "model");
    EXPECT_ERR(ldf_extract(model, NULL, NULL, &untouched), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_extract(model, m, NULL, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_extract((const LdfModel *)fake, m, NULL, &untouched), LDF_ERR_INVALID_ARG, "live LdfModel");
    EXPECT_ERR(ldf_extract(model, (const LdfMesh *)fake, NULL, &untouched), LDF_ERR_INVALID_ARG, "live LdfMesh");
    q = ep;
    q.kind = 3;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "kind");
    q.kind = -1;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "kind");
    q = ep;
    q.geometry = 2;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "geometry");
    q = ep;
    q.basis = -1;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "basis");
    q = ep;
    q.vertices = NULL;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_NULL, "vertices");
    q.vertices = bad_pts;
    q.n_vertices = 2;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "out of range");
    q.vertices = &left_out;
    q.n_vertices = 1;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "left out");
    {
        /* Geometry for at most LDF_MAX_GEOMETRY_POINTS points (refused before any work). */
        uint32_t *many = malloc(sizeof(uint32_t) * (LDF_MAX_GEOMETRY_POINTS + 1));
        for (i = 0; i <= LDF_MAX_GEOMETRY_POINTS; ++i) many[i] = PAD + (uint32_t)(i % (NX * NX));
        q.vertices = many;
        q.n_vertices = LDF_MAX_GEOMETRY_POINTS + 1;
        EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_INVALID_ARG, "without geometry");
        free(many);
    }
    /* Cancelled: on a fresh mesh, at the first report. */
    {
        LdfMesh *fresh = bumpy_grid(0.7);
        q = ep;
        log.calls = 0; log.last = 0; log.cancel_at_call = 1;
        q.progress = log_progress;
        q.progress_user_data = &log;
        EXPECT_ERR(ldf_extract(model, fresh, &q, &untouched), LDF_ERR_CANCELLED, "cancel");
        q.vertices = NULL;
        q.n_vertices = 0;
        log.calls = 0; log.last = 0;
        EXPECT_ERR(ldf_extract(model, fresh, &q, &untouched), LDF_ERR_CANCELLED, "cancel");
        ldf_mesh_free(fresh);
    }
    /* ... and at the very end, on a mesh whose geometry is cached. */
    q = ep;
    q.progress = stop_at_end;
    EXPECT_ERR(ldf_extract(model, m, &q, &untouched), LDF_ERR_CANCELLED, "cancel");
    CHECK(untouched == SENTINEL);

    /* Copy-out errors. */
    EXPECT_ERR(ldf_features_data(f, vals, SAMPLES * DIM - 1), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_features_data(f, NULL, SAMPLES * DIM), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_features_data(NULL, vals, SAMPLES * DIM), LDF_ERR_NULL, "features");
    EXPECT_ERR(ldf_features_data((const LdfFeatures *)fake, vals, SAMPLES * DIM), LDF_ERR_INVALID_ARG, "live");
    EXPECT_ERR(ldf_features_vertices(f, back, SAMPLES - 1), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_features_vertices(f, NULL, SAMPLES), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_features_diameter(f, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_features_diameter(NULL, &diameter), LDF_ERR_NULL, "features");
    EXPECT_ERR(ldf_features_distances(f, dist, 9), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_features_distances(f, NULL, SAMPLES * SAMPLES), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_features_positions(f, dist, NULL, 9), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_features_positions(f, NULL, NULL, 3 * SAMPLES), LDF_ERR_NULL, "positions");
    CHECK(ldf_features_count(NULL) == 0 && ldf_features_dim(NULL) == 0);
    CHECK(ldf_features_kind(NULL) == -1 && ldf_features_has_geometry(NULL) == 0);
    CHECK(ldf_features_count((const LdfFeatures *)fake) == 0);

    ldf_features_free(raw_a);
    ldf_features_free(f);
    ldf_features_free(NULL);
}

static void test_match(const LdfModel *model, LdfMesh *ma, LdfMesh *mb) {
    static uint64_t fake[16];
    LdfMatchParams mp, q;
    LdfExtractParams plain;
    LdfFeatures *a = NULL, *b = NULL, *a_plain = NULL, *b_plain = NULL, *a_sihks = NULL;
    LdfMatches *mt = NULL, *again = NULL;
    LdfMatches *const SENTINEL = (LdfMatches *)fake;
    LdfMatches *untouched = SENTINEL;
    uint32_t va[SAMPLES], vb[SAMPLES], src[SAMPLES], dst[SAMPLES], sp[SAMPLES], tp[SAMPLES];
    double conf[SAMPLES], conf2[SAMPLES];
    size_t n, i;
    int ok;

    CHECK(ldf_match_params_default(&mp) == LDF_OK);
    /* The values are the library's (built from its Rust defaults); check they are sane. */
    CHECK(mp.method == LDF_MATCH_RAW && mp.orient == 1);
    CHECK(mp.spectral.candidates >= 1 && mp.spectral.sigma > 0 && mp.spectral.fill_unmatched == 1);
    CHECK(mp.spectral.min_confidence >= 0 && mp.spectral.min_confidence < 1);
    CHECK(mp.orientation.radius > 0 && mp.orientation.radius <= 1 && mp.orientation.neighbours >= 2);
    CHECK(mp.orientation.candidates >= 1 && mp.orientation.sigma > 0 && mp.orientation.iterations >= 1);
    CHECK(mp.zoomout == 0 && mp.zoomout_params.k_start >= 1 && mp.zoomout_params.k_end >= mp.zoomout_params.k_start);
    CHECK(mp.zoomout_params.step >= 1 && mp.zoomout_params.samples >= 1);
    EXPECT_ERR(ldf_match_params_default(NULL), LDF_ERR_NULL, "out");

    CHECK(ldf_extract(model, ma, NULL, &a) == LDF_OK && ldf_extract(model, mb, NULL, &b) == LDF_OK);
    CHECK(ldf_features_vertices(a, va, SAMPLES) == LDF_OK && ldf_features_vertices(b, vb, SAMPLES) == LDF_OK);
    CHECK(ldf_extract_params_default(&plain) == LDF_OK);
    plain.geometry = 0;
    CHECK(ldf_extract(model, ma, &plain, &a_plain) == LDF_OK && ldf_extract(model, mb, &plain, &b_plain) == LDF_OK);
    plain.kind = LDF_FEATURE_SIHKS;
    CHECK(ldf_extract(model, ma, &plain, &a_sihks) == LDF_OK);

    /* Raw matches refined by orientation, the defaults: every point of a gets an image. */
    CHECK(ldf_match(a, b, NULL, &mt) == LDF_OK && mt != NULL);
    n = ldf_matches_count(mt);
    CHECK(n == SAMPLES);
    CHECK(ldf_matches_get(mt, src, dst, conf, n) == LDF_OK);
    CHECK(ldf_matches_points(mt, sp, tp, n) == LDF_OK);
    for (i = 0, ok = 1; i < n; ++i) {
        if (sp[i] >= SAMPLES || tp[i] >= SAMPLES || src[i] != va[sp[i]] || dst[i] != vb[tp[i]]) ok = 0;
        if (!(conf[i] >= 0 && conf[i] <= 1)) ok = 0;
        if (i > 0 && sp[i] <= sp[i - 1]) ok = 0; /* sorted by source */
    }
    CHECK(ok);
    /* NULL outputs are skipped; the defaults spelled out give the same matches. */
    CHECK(ldf_matches_get(mt, NULL, NULL, NULL, n) == LDF_OK);
    CHECK(ldf_matches_get(mt, NULL, NULL, conf2, n) == LDF_OK && memcmp(conf, conf2, sizeof conf) == 0);
    CHECK(ldf_matches_points(mt, NULL, tp, n) == LDF_OK);
    CHECK(ldf_match(a, b, &mp, &again) == LDF_OK && ldf_matches_count(again) == n);
    CHECK(ldf_matches_get(again, NULL, NULL, conf2, n) == LDF_OK && memcmp(conf, conf2, sizeof conf) == 0);
    ldf_matches_free(again);
    /* Spectral then refined: every point of a gets an image too (fill_unmatched). */
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    CHECK(ldf_match(a, b, &q, &again) == LDF_OK && ldf_matches_count(again) == SAMPLES);
    ldf_matches_free(again);

    /* ZoomOut after the orientation test: needs both shapes' bases. */
    {
        LdfExtractParams with_basis;
        LdfFeatures *a_basis = NULL, *b_basis = NULL;
        CHECK(ldf_extract_params_default(&with_basis) == LDF_OK);
        with_basis.basis = 1;
        CHECK(ldf_extract(model, ma, &with_basis, &a_basis) == LDF_OK && ldf_extract(model, mb, &with_basis, &b_basis) == LDF_OK);
        CHECK(ldf_features_has_basis(a_basis) == 1 && ldf_features_has_basis(a) == 0 && ldf_features_has_basis(NULL) == 0);
        CHECK(same_features(a, a_basis));
        q = mp;
        q.zoomout = 1;
        q.zoomout_params.k_end = 20; /* the smoke model's spectrum is small */
        CHECK(ldf_match(a_basis, b_basis, &q, &again) == LDF_OK && ldf_matches_count(again) == SAMPLES);
        CHECK(ldf_matches_get(again, NULL, NULL, conf2, SAMPLES) == LDF_OK);
        for (i = 0, ok = 1; i < SAMPLES; ++i) if (!(conf2[i] >= 0 && conf2[i] <= 1)) ok = 0;
        CHECK(ok);
        ldf_matches_free(again);
        EXPECT_ERR(ldf_match(a, b_basis, &q, &untouched), LDF_ERR_INVALID_ARG, "basis");
        q.zoomout_params.step = 0;
        EXPECT_ERR(ldf_match(a_basis, b_basis, &q, &untouched), LDF_ERR_INVALID_ARG, "step");
        q.zoomout_params.step = 1;
        q.zoomout_params.k_end = 100000;
        EXPECT_ERR(ldf_match(a_basis, b_basis, &q, &untouched), LDF_ERR_INVALID_ARG, "eigenvectors");
        q.zoomout_params.k_end = 20;
        q.zoomout = 2;
        EXPECT_ERR(ldf_match(a_basis, b_basis, &q, &untouched), LDF_ERR_INVALID_ARG, "zoomout");
        ldf_features_free(a_basis);
        ldf_features_free(b_basis);
    }

    /* The refinement is on by default and needs geometry: features without it say so. */
    q = mp;
    q.method = LDF_MATCH_RAW;
    CHECK(q.orient == 1);
    EXPECT_ERR(ldf_match(a_plain, a_plain, &q, &untouched), LDF_ERR_INVALID_ARG, "orient");
    /* A shape against itself by raw matching: every point finds itself. */
    q.orient = 0;
    CHECK(ldf_match(a_plain, a_plain, &q, &again) == LDF_OK && ldf_matches_count(again) == SAMPLES);
    CHECK(ldf_matches_points(again, sp, tp, SAMPLES) == LDF_OK);
    CHECK(ldf_matches_get(again, src, dst, NULL, SAMPLES) == LDF_OK);
    for (i = 0, ok = 1; i < SAMPLES; ++i) if (sp[i] != i || tp[i] != i || src[i] != va[i] || dst[i] != va[i]) ok = 0;
    CHECK(ok);
    ldf_matches_free(again);
    /* Raw and mutual on features without geometry; mutual is a subset. */
    CHECK(ldf_match(a_plain, b_plain, &q, &again) == LDF_OK && ldf_matches_count(again) == SAMPLES);
    ldf_matches_free(again);
    q.method = LDF_MATCH_MUTUAL;
    CHECK(ldf_match(a_plain, b_plain, &q, &again) == LDF_OK && ldf_matches_count(again) <= SAMPLES);
    ldf_matches_free(again);
    /* Spectral with the orientation refinement: one image per point. */
    q = mp;
    q.orient = 1;
    CHECK(ldf_match(a, b, &q, &again) == LDF_OK && ldf_matches_count(again) == SAMPLES);
    CHECK(ldf_matches_get(again, src, dst, conf2, SAMPLES) == LDF_OK);
    for (i = 0, ok = 1; i < SAMPLES; ++i) if (!(conf2[i] >= 0 && conf2[i] <= 1) || dst[i] < PAD || dst[i] >= NV) ok = 0;
    CHECK(ok);
    ldf_matches_free(again);
    /* Spectral alone without fill_unmatched: no confidence-0 filler. */
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    q.orient = 0;
    q.spectral.fill_unmatched = 0;
    CHECK(ldf_match(a, b, &q, &again) == LDF_OK && ldf_matches_count(again) <= SAMPLES);
    ldf_matches_free(again);

    /* Refused: geometry needed, bad enums and parameters, NULLs; *out untouched. */
    EXPECT_ERR(ldf_match(a_plain, b, NULL, &untouched), LDF_ERR_INVALID_ARG, "without geometry");
    EXPECT_ERR(ldf_match(a, b_plain, NULL, &untouched), LDF_ERR_INVALID_ARG, "orient");
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    q.orient = 0;
    EXPECT_ERR(ldf_match(a, b_plain, &q, &untouched), LDF_ERR_INVALID_ARG, "spectral");
    q = mp;
    q.method = LDF_MATCH_RAW;
    q.orient = 1;
    EXPECT_ERR(ldf_match(a_plain, b_plain, &q, &untouched), LDF_ERR_INVALID_ARG, "orientation");
    q = mp;
    q.method = 3;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "method");
    q.method = -1;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "method");
    q = mp;
    q.orient = 2;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "orient");
    /* Every parameter is checked whichever method runs: bad spectral values with raw
     * matching, bad orientation values with orient = 0. */
    q = mp;
    q.spectral.sigma = -1;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "sigma");
    q = mp;
    q.orient = 0;
    q.orientation.candidates = 0;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "candidates");
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    q.spectral.fill_unmatched = 5;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "fill_unmatched");
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    q.spectral.candidates = 0;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "candidates");
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    q.spectral.sigma = 0;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "sigma");
    q = mp;
    q.method = LDF_MATCH_SPECTRAL;
    q.spectral.min_confidence = 1;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "min_confidence");
    q = mp;
    q.orient = 1;
    q.orientation.radius = 0;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "radius");
    q.orientation.radius = mp.orientation.radius;
    q.orientation.neighbours = 1;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "neighbours");
    q.orientation.neighbours = mp.orientation.neighbours;
    q.orientation.threshold = 1;
    EXPECT_ERR(ldf_match(a, b, &q, &untouched), LDF_ERR_INVALID_ARG, "threshold");
    q = mp;
    q.method = LDF_MATCH_RAW;
    q.orient = 0;
    EXPECT_ERR(ldf_match(a_plain, a_sihks, &q, &untouched), LDF_ERR_INVALID_ARG, "columns");
    EXPECT_ERR(ldf_match(NULL, b, NULL, &untouched), LDF_ERR_NULL, "a");
    EXPECT_ERR(ldf_match(a, NULL, NULL, &untouched), LDF_ERR_NULL, "b");
    EXPECT_ERR(ldf_match(a, b, NULL, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_match(a, (const LdfFeatures *)fake, NULL, &untouched), LDF_ERR_INVALID_ARG, "live");
    {
        /* More than LDF_MAX_SPECTRAL_ASSIGNMENTS candidate assignments (points repeated). */
        size_t count = LDF_MAX_SPECTRAL_ASSIGNMENTS / mp.spectral.candidates + 1;
        uint32_t *many = malloc(sizeof(uint32_t) * count);
        LdfExtractParams ep;
        LdfFeatures *big = NULL;
        for (i = 0; i < count; ++i) many[i] = va[i % SAMPLES];
        CHECK(ldf_extract_params_default(&ep) == LDF_OK);
        ep.vertices = many;
        ep.n_vertices = count;
        CHECK(ldf_extract(model, ma, &ep, &big) == LDF_OK && ldf_features_count(big) == count);
        q = mp;
        q.method = LDF_MATCH_SPECTRAL;
        EXPECT_ERR(ldf_match(big, b, &q, &untouched), LDF_ERR_TOO_LARGE, "assignments");
        ldf_features_free(big);
        free(many);
    }

    /* Copy-out errors. */
    EXPECT_ERR(ldf_matches_get(mt, src, NULL, NULL, n - 1), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_matches_points(mt, sp, NULL, n - 1), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_matches_get(NULL, src, dst, conf, n), LDF_ERR_NULL, "matches");
    EXPECT_ERR(ldf_matches_points(NULL, sp, tp, n), LDF_ERR_NULL, "matches");
    EXPECT_ERR(ldf_matches_get((const LdfMatches *)fake, src, dst, conf, n), LDF_ERR_INVALID_ARG, "live");
    CHECK(ldf_matches_count(NULL) == 0 && ldf_matches_count((const LdfMatches *)fake) == 0);
    ldf_matches_free(mt);

    /* Symmetry on one shape: pairs source < target, both on a. */
    CHECK(ldf_symmetry(a, 0.08, &mt) == LDF_OK);
    n = ldf_matches_count(mt);
    CHECK(n <= SAMPLES / 2);
    CHECK(ldf_matches_points(mt, sp, tp, SAMPLES) == LDF_OK && ldf_matches_get(mt, src, dst, conf, SAMPLES) == LDF_OK);
    for (i = 0, ok = 1; i < n; ++i)
        if (sp[i] >= tp[i] || tp[i] >= SAMPLES || src[i] != va[sp[i]] || dst[i] != va[tp[i]] || !(conf[i] >= 0 && conf[i] <= 1)) ok = 0;
    CHECK(ok);
    ldf_matches_free(mt);
    EXPECT_ERR(ldf_symmetry(a_plain, 0.08, &untouched), LDF_ERR_INVALID_ARG, "without geometry");
    EXPECT_ERR(ldf_symmetry(a, 1.0, &untouched), LDF_ERR_INVALID_ARG, "exclusion");
    EXPECT_ERR(ldf_symmetry(a, -0.1, &untouched), LDF_ERR_INVALID_ARG, "exclusion");
    EXPECT_ERR(ldf_symmetry(NULL, 0.08, &untouched), LDF_ERR_NULL, "features");
    EXPECT_ERR(ldf_symmetry(a, 0.08, NULL), LDF_ERR_NULL, "out");
    CHECK(untouched == SENTINEL);

    /* Matching over a collection: refusals with a reason, nothing written. */
    {
        const LdfFeatures *two[2];
        const LdfFeatures *dead[2];
        size_t pairs[4] = {0, 1, 1, 0};
        size_t far[2] = {0, 2};
        LdfMatches *outs[2];
        LdfCycleParams cp;
        LdfMatchParams zp;
        two[0] = a;
        two[1] = b;
        dead[0] = a;
        dead[1] = (const LdfFeatures *)fake;
        CHECK(ldf_cycle_params_default(&cp) == LDF_OK && cp.tolerance == 0.08 && cp.rounds == 8 && cp.vote_rounds == 1);
        EXPECT_ERR(ldf_cycle_params_default(NULL), LDF_ERR_NULL, "out");
        CHECK(ldf_match_params_default(&zp) == LDF_OK);
        zp.zoomout = 1;
        zp.zoomout_params.flips = 2;
        outs[0] = outs[1] = (LdfMatches *)SENTINEL;
        EXPECT_ERR(ldf_match_collection(NULL, 2, pairs, 2, &zp, &cp, NULL, NULL, outs), LDF_ERR_NULL, "features");
        EXPECT_ERR(ldf_match_collection(two, 2, NULL, 2, &zp, &cp, NULL, NULL, outs), LDF_ERR_NULL, "pairs");
        EXPECT_ERR(ldf_match_collection(two, 2, pairs, 2, &zp, &cp, NULL, NULL, NULL), LDF_ERR_NULL, "out");
        EXPECT_ERR(ldf_match_collection(dead, 2, pairs, 2, &zp, &cp, NULL, NULL, outs), LDF_ERR_INVALID_ARG, "live");
        EXPECT_ERR(ldf_match_collection(two, 2, far, 1, &zp, &cp, NULL, NULL, outs), LDF_ERR_INVALID_ARG, "out of range");
        /* Features without the basis: ZoomOut cannot run. */
        EXPECT_ERR(ldf_match_collection(two, 2, pairs, 2, &zp, &cp, NULL, NULL, outs), LDF_ERR_INVALID_ARG, "bases");
        /* Without ZoomOut: each pair's own map (no basis needed), then the vote (too few
           images with two shapes: the maps as they are). */
        zp.zoomout = 0;
        CHECK(ldf_match_collection(two, 2, pairs, 2, &zp, &cp, NULL, NULL, outs) == LDF_OK);
        CHECK(outs[0] != (LdfMatches *)SENTINEL && ldf_matches_count(outs[0]) > 0 &&
              ldf_matches_count(outs[1]) > 0);
        ldf_matches_free(outs[0]);
        ldf_matches_free(outs[1]);
        outs[0] = outs[1] = (LdfMatches *)SENTINEL;
        zp.zoomout = 1;
        cp.tolerance = -1.0;
        EXPECT_ERR(ldf_match_collection(two, 2, pairs, 2, &zp, &cp, NULL, NULL, outs), LDF_ERR_INVALID_ARG, "tolerance");
        cp.tolerance = 0.08;
        cp.vote_rounds = LDF_MAX_VOTE_ROUNDS + 1;
        EXPECT_ERR(ldf_match_collection(two, 2, pairs, 2, &zp, &cp, NULL, NULL, outs), LDF_ERR_INVALID_ARG, "vote_rounds");
        CHECK(outs[0] == (LdfMatches *)SENTINEL && outs[1] == (LdfMatches *)SENTINEL);
    }

    ldf_matches_free(NULL);
    ldf_features_free(a_sihks);
    ldf_features_free(b_plain);
    ldf_features_free(a_plain);
    ldf_features_free(b);
    ldf_features_free(a);
}

void test_model(const char *dir) {
    static uint64_t fake[16];
    static float rows[40 * 10];
    LdfMesh *ma = bumpy_grid(0.0), *mb = bumpy_grid(0.4);
    const LdfMesh *meshes[2];
    LdfModelParams p, q;
    LdfModel *model = NULL, *loaded = NULL, *parts = NULL;
    LdfModel *const SENTINEL = (LdfModel *)fake;
    LdfModel *untouched = SENTINEL;
    LdfCodebook *cb = NULL, *small_cb = NULL, *custom = NULL;
    LdfCodebookParams cp;
    LdfDbn *net = NULL, *other_net = NULL;
    LdfDbnParams dp;
    LdfLgaBofParams lp;
    LdfFeatures *f = NULL, *g = NULL;
    struct progress_log log = {0, 0.0, 1, 0};
    char path[1024], broken[1024], cb_path[1024], dbn_path[1024];
    const double *blocks[1];
    double cols[NX * NX * 3];
    size_t n_rows[1] = {NX * NX}, size, i;
    CHECK(ma != NULL && mb != NULL);
    if (!ma || !mb) return;
    meshes[0] = ma;
    meshes[1] = mb;

    /* Defaults: the parts' own, 400 samples, seed 0. */
    CHECK(ldf_model_params_default(&p) == LDF_OK);
    CHECK(p.codebook.n_words == 100 && p.codebook.descriptor == LDF_DESCRIPTOR_SIHKS_AGD);
    CHECK(p.dbn.n_layers == 3 && p.dbn.layer_sizes[2] == 400 && p.lgabof.radius == 0.08);
    CHECK(p.samples == 400 && p.seed == 0 && p.progress == NULL && p.progress_user_data == NULL);
    EXPECT_ERR(ldf_model_params_default(NULL), LDF_ERR_NULL, "out");

    /* Cancelled at the first report: nothing made. */
    small_params(&p);
    p.progress = log_progress;
    p.progress_user_data = &log;
    log.cancel_at_call = 1;
    EXPECT_ERR(ldf_model_train(meshes, 2, &p, &untouched), LDF_ERR_CANCELLED, "cancel");
    CHECK(untouched == SENTINEL && log.calls == 1);
    q = p;
    q.progress = stop_at_end;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_CANCELLED, "cancel");
    CHECK(untouched == SENTINEL);
    /* Trained, with a monotone progress ending at 1. */
    log.calls = 0; log.last = 0; log.cancel_at_call = 0;
    CHECK(ldf_model_train(meshes, 2, &p, &model) == LDF_OK && model != NULL);
    CHECK(log.monotone && log.last == 1.0 && log.calls > 2);
    CHECK(ldf_model_feature_dim(model) == DIM && ldf_model_samples(model) == SAMPLES);
    CHECK(ldf_model_feature_dim(NULL) == 0 && ldf_model_samples(NULL) == 0);
    CHECK(ldf_model_feature_dim((const LdfModel *)fake) == 0);
    p.progress = NULL;

    /* Training refused: NULLs, no meshes, bad parameters and enums anywhere inside. */
    EXPECT_ERR(ldf_model_train(NULL, 2, &p, &untouched), LDF_ERR_NULL, "meshes");
    EXPECT_ERR(ldf_model_train(meshes, 2, &p, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_model_train(meshes, 0, &p, &untouched), LDF_ERR_INVALID_ARG, "no training");
    {
        const LdfMesh *with_null[2] = {ma, NULL};
        const LdfMesh *with_fake[2] = {ma, (const LdfMesh *)fake};
        EXPECT_ERR(ldf_model_train(with_null, 2, &p, &untouched), LDF_ERR_NULL, "meshes[1]");
        EXPECT_ERR(ldf_model_train(with_fake, 2, &p, &untouched), LDF_ERR_INVALID_ARG, "meshes[1]");
    }
    q = p;
    q.samples = 0;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "samples");
    q = p;
    q.codebook.descriptor = 9;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "descriptor");
    q = p;
    q.codebook.method = 7;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "method");
    q = p;
    q.codebook.n_words = 1;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "2 words");
    q = p;
    q.dbn.visible = 4;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "visible");
    q = p;
    q.dbn.n_layers = 0;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "n_layers");
    q = p;
    q.dbn.epochs = 0;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "epochs");
    q = p;
    q.lgabof.weighting = 3;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "weighting");
    q = p;
    q.lgabof.radius = 1.5;
    EXPECT_ERR(ldf_model_train(meshes, 2, &q, &untouched), LDF_ERR_INVALID_ARG, "radius");
    CHECK(untouched == SENTINEL);

    test_extract(model, ma, mb);
    test_match(model, ma, mb);

    /* The parts: copies, and a model made from them extracts the same bits. */
    CHECK(ldf_model_codebook(model, &cb) == LDF_OK && ldf_codebook_size(cb) == WORDS);
    CHECK(ldf_model_dbn(model, &net) == LDF_OK && ldf_dbn_input_dim(net) == BOF && ldf_dbn_output_dim(net) == DIM);
    EXPECT_ERR(ldf_model_codebook(NULL, &cb), LDF_ERR_NULL, "model");
    EXPECT_ERR(ldf_model_codebook(model, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_model_dbn(NULL, &net), LDF_ERR_NULL, "model");
    EXPECT_ERR(ldf_model_dbn(model, NULL), LDF_ERR_NULL, "out");
    CHECK(ldf_lgabof_params_default(&lp) == LDF_OK);
    CHECK(ldf_model_from_parts(cb, net, SAMPLES, 0, NULL, &parts) == LDF_OK);
    CHECK(ldf_model_samples(parts) == SAMPLES && ldf_model_feature_dim(parts) == DIM);
    CHECK(ldf_extract(model, ma, NULL, &f) == LDF_OK && ldf_extract(parts, ma, NULL, &g) == LDF_OK);
    CHECK(same_features(f, g));
    ldf_features_free(g);
    ldf_model_free(parts);
    parts = NULL;
    CHECK(ldf_model_from_parts(cb, net, 12, 3, &lp, &parts) == LDF_OK && ldf_model_samples(parts) == 12);
    ldf_model_free(parts);
    /* Parts that do not fit: a network on other inputs, a custom codebook. */
    CHECK(ldf_dbn_params_default(&dp) == LDF_OK);
    dp.n_layers = 1;
    dp.layer_sizes[0] = 4;
    dp.epochs = 1;
    dp.batch_size = 10;
    for (i = 0; i < 40 * 10; ++i) rows[i] = (float)((i * 7) % 3 == 0);
    CHECK(ldf_dbn_train(rows, 40, 10, &dp, &other_net) == LDF_OK);
    EXPECT_ERR(ldf_model_from_parts(cb, other_net, SAMPLES, 0, NULL, &untouched), LDF_ERR_INVALID_ARG, "inputs");
    CHECK(ldf_codebook_params_default(&cp) == LDF_OK);
    cp.n_words = 4;
    cp.sihks.spectrum.k = 30;
    CHECK(ldf_codebook_train(meshes, 1, &cp, &small_cb) == LDF_OK);
    EXPECT_ERR(ldf_model_from_parts(small_cb, net, SAMPLES, 0, NULL, &untouched), LDF_ERR_INVALID_ARG, "inputs");
    for (i = 0; i < NX * NX * 3; ++i) cols[i] = (double)((i * 13) % 11);
    blocks[0] = cols;
    CHECK(ldf_codebook_train_descriptors(blocks, n_rows, 1, 3, &cp, &custom) == LDF_OK);
    EXPECT_ERR(ldf_model_from_parts(custom, other_net, SAMPLES, 0, NULL, &untouched), LDF_ERR_INVALID_ARG, "custom");
    EXPECT_ERR(ldf_model_from_parts(cb, net, 0, 0, NULL, &untouched), LDF_ERR_INVALID_ARG, "samples");
    lp.weighting = 2;
    EXPECT_ERR(ldf_model_from_parts(cb, net, SAMPLES, 0, &lp, &untouched), LDF_ERR_INVALID_ARG, "weighting");
    lp.weighting = LDF_BOF_AREA;
    lp.nodes_per_ball = 0;
    CHECK(ldf_model_from_parts(cb, net, SAMPLES, 0, &lp, &parts) == LDF_OK); /* 0 = the exact sum */
    ldf_model_free(parts);
    EXPECT_ERR(ldf_model_from_parts(NULL, net, SAMPLES, 0, NULL, &untouched), LDF_ERR_NULL, "codebook");
    EXPECT_ERR(ldf_model_from_parts(cb, NULL, SAMPLES, 0, NULL, &untouched), LDF_ERR_NULL, "dbn");
    EXPECT_ERR(ldf_model_from_parts(cb, net, SAMPLES, 0, NULL, NULL), LDF_ERR_NULL, "out");
    CHECK(untouched == SENTINEL);

    /* Save, load: the same features bit for bit. */
    snprintf(path, sizeof path, "%s/smoke.ldfmodel", dir);
    CHECK(ldf_model_save(model, path) == LDF_OK);
    CHECK(ldf_model_load(path, &loaded) == LDF_OK && loaded != NULL);
    CHECK(ldf_extract(loaded, ma, NULL, &g) == LDF_OK && same_features(f, g));
    CHECK(ldf_model_samples(loaded) == SAMPLES && ldf_model_feature_dim(loaded) == DIM);
    ldf_features_free(g);
    ldf_model_free(loaded);

    /* Refused files: truncated, flipped, empty, missing, a codebook or network file. */
    size = file_size(path);
    CHECK(size > 200);
    snprintf(broken, sizeof broken, "%s/broken.ldfmodel", dir);
    CHECK(copy_prefix(path, broken, size / 2, size));
    EXPECT_ERR(ldf_model_load(broken, &untouched), LDF_ERR_FORMAT, "");
    CHECK(copy_prefix(path, broken, size - 1, size));
    EXPECT_ERR(ldf_model_load(broken, &untouched), LDF_ERR_FORMAT, "");
    CHECK(copy_prefix(path, broken, size, size - 3));
    EXPECT_ERR(ldf_model_load(broken, &untouched), LDF_ERR_FORMAT, "checksum");
    CHECK(copy_prefix(path, broken, 0, size));
    EXPECT_ERR(ldf_model_load(broken, &untouched), LDF_ERR_FORMAT, "");
    snprintf(cb_path, sizeof cb_path, "%s/smoke_model_words.safetensors", dir);
    CHECK(ldf_codebook_save(cb, cb_path) == LDF_OK);
    EXPECT_ERR(ldf_model_load(cb_path, &untouched), LDF_ERR_FORMAT, "'codebook' file, not a 'model'");
    snprintf(dbn_path, sizeof dbn_path, "%s/smoke_model_net.ldfdbn", dir);
    CHECK(ldf_dbn_save(net, dbn_path) == LDF_OK);
    EXPECT_ERR(ldf_model_load(dbn_path, &untouched), LDF_ERR_FORMAT, "'dbn' file, not a 'model'");
    /* ... and the other way round: a model file is neither a codebook nor a network. */
    {
        LdfCodebook *no_cb = NULL;
        LdfDbn *no_dbn = NULL;
        EXPECT_ERR(ldf_codebook_load(path, &no_cb), LDF_ERR_FORMAT, "'model' file");
        EXPECT_ERR(ldf_dbn_load(path, &no_dbn), LDF_ERR_FORMAT, "'model' file");
        CHECK(no_cb == NULL && no_dbn == NULL);
    }
    snprintf(broken, sizeof broken, "%s/no/such/dir/x.ldfmodel", dir);
    EXPECT_ERR(ldf_model_load(broken, &untouched), LDF_ERR_IO, "cannot read");
    EXPECT_ERR(ldf_model_save(model, broken), LDF_ERR_IO, "cannot write");
    EXPECT_ERR(ldf_model_load(NULL, &untouched), LDF_ERR_NULL, "path");
    EXPECT_ERR(ldf_model_load(path, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_model_save(NULL, path), LDF_ERR_NULL, "model");
    EXPECT_ERR(ldf_model_save(model, NULL), LDF_ERR_NULL, "path");
    EXPECT_ERR(ldf_model_save((const LdfModel *)fake, path), LDF_ERR_INVALID_ARG, "live LdfModel");
    CHECK(untouched == SENTINEL);

    ldf_features_free(f);
    ldf_codebook_free(custom);
    ldf_codebook_free(small_cb);
    ldf_codebook_free(cb);
    ldf_dbn_free(other_net);
    ldf_dbn_free(net);
    ldf_model_free(model);
    ldf_model_free(NULL);
    ldf_mesh_free(mb);
    ldf_mesh_free(ma);
}

/* Fine-tuning from C: the defaults, a supervised model trained in one call on the two
 * grids (shared numbering: the identity, padding vertices without a template index),
 * its training record through a file, an existing model fine-tuned, and the refusals
 * (nothing written). */
void test_tuning(const char *dir) {
    static uint64_t fake[16];
    static uint32_t ids[NV], none[NV];
    LdfMesh *ma = bumpy_grid(0.0), *mb = bumpy_grid(0.4);
    const LdfMesh *meshes[2];
    const uint32_t *corr[2] = {ids, ids}, *one[2] = {ids, NULL}, *empty[2] = {ids, none};
    uint32_t groups[2] = {0, 0}, split[2] = {0, 1};
    LdfModelParams p;
    LdfTuningParams t, u;
    LdfModel *tuned = NULL, *base = NULL, *again = NULL, *loaded = NULL;
    LdfModel *const SENTINEL = (LdfModel *)fake;
    LdfModel *untouched = SENTINEL;
    int32_t mode = -1;
    size_t shapes = 0, rounds = 0, i;
    char path[1024];
    CHECK(ma != NULL && mb != NULL);
    if (!ma || !mb) return;
    meshes[0] = ma;
    meshes[1] = mb;
    for (i = 0; i < NV; ++i) {
        ids[i] = i < PAD ? UINT32_MAX : (uint32_t)i;
        none[i] = UINT32_MAX;
    }

    CHECK(ldf_tuning_params_default(&t) == LDF_OK);
    CHECK(t.mode == LDF_TRAINING_UNSUPERVISED && t.steps == 1500 && t.head == 64);
    CHECK(t.points_per_step == 128 && t.targets_per_step == 256 && t.rounds == 2 && t.partners == 8 && t.seed == 0);
    CHECK(fabs(t.learning_rate - 1e-3f) < 1e-9 && fabs(t.sigma - 0.02) < 1e-12);
    EXPECT_ERR(ldf_tuning_params_default(NULL), LDF_ERR_NULL, "out");

    small_params(&p);
    t.mode = LDF_TRAINING_SUPERVISED;
    t.steps = 30;
    t.head = 5;
    t.points_per_step = 20;
    CHECK(ldf_model_train_tuned(meshes, 2, &p, &t, corr, groups, &tuned) == LDF_OK && tuned);
    CHECK(ldf_model_feature_dim(tuned) == 5);
    CHECK(ldf_model_training(tuned, &mode, &shapes, &rounds) == LDF_OK);
    CHECK(mode == LDF_TRAINING_SUPERVISED && shapes == 2 && rounds == 1);
    CHECK(ldf_model_training(tuned, NULL, NULL, NULL) == LDF_OK);
    snprintf(path, sizeof path, "%s/tuned.ldf", dir);
    CHECK(ldf_model_save(tuned, path) == LDF_OK);
    CHECK(ldf_model_load(path, &loaded) == LDF_OK && loaded);
    mode = -1;
    CHECK(ldf_model_training(loaded, &mode, NULL, NULL) == LDF_OK && mode == LDF_TRAINING_SUPERVISED);
    CHECK(ldf_model_feature_dim(loaded) == 5);

    /* The same fine-tuning on a model trained before: the same encoder. */
    CHECK(ldf_model_train(meshes, 2, &p, &base) == LDF_OK && base);
    mode = -1;
    CHECK(ldf_model_training(base, &mode, &shapes, &rounds) == LDF_OK);
    CHECK(mode == LDF_TRAINING_UNSUPERVISED && shapes == 0 && rounds == 0);
    CHECK(ldf_model_fine_tune(base, meshes, 2, &t, corr, NULL, NULL, NULL, &again) == LDF_OK);
    {
        LdfFeatures *fa = NULL, *fb = NULL;
        float xa[SAMPLES * 5], xb[SAMPLES * 5];
        CHECK(ldf_extract(tuned, ma, NULL, &fa) == LDF_OK && ldf_extract(again, ma, NULL, &fb) == LDF_OK);
        CHECK(ldf_features_data(fa, xa, SAMPLES * 5) == LDF_OK && ldf_features_data(fb, xb, SAMPLES * 5) == LDF_OK);
        CHECK(memcmp(xa, xb, sizeof xa) == 0);
        ldf_features_free(fa);
        ldf_features_free(fb);
    }
    /* Self-supervised: no correspondences. */
    u = t;
    u.mode = LDF_TRAINING_SELF;
    u.rounds = 1;
    ldf_model_free(again);
    again = NULL;
    CHECK(ldf_model_fine_tune(base, meshes, 2, &u, NULL, groups, NULL, NULL, &again) == LDF_OK);
    mode = -1;
    CHECK(ldf_model_training(again, &mode, NULL, &rounds) == LDF_OK && mode == LDF_TRAINING_SELF && rounds == 1);

    /* Refused, nothing written. */
    EXPECT_ERR(ldf_model_train_tuned(meshes, 2, &p, &t, one, NULL, &untouched), LDF_ERR_INVALID_ARG, "at least two meshes");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &t, empty, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "at least two meshes");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &t, NULL, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "entry per mesh");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &t, corr, split, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "template group");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &u, corr, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "supervised");
    u = t;
    u.mode = 7;
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &u, corr, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "LDF_TRAINING_SELF");
    u = t;
    u.temperature = 0.0f;
    EXPECT_ERR(ldf_model_train_tuned(meshes, 2, &p, &u, corr, NULL, &untouched), LDF_ERR_INVALID_ARG, "temperature");
    u = t;
    u.steps = 0;
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &u, corr, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "steps");
    EXPECT_ERR(ldf_model_fine_tune(NULL, meshes, 2, &t, corr, NULL, NULL, NULL, &untouched), LDF_ERR_NULL, "model");
    EXPECT_ERR(ldf_model_fine_tune((const LdfModel *)fake, meshes, 2, &t, corr, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "live LdfModel");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &t, corr, NULL, NULL, NULL, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_model_fine_tune(base, NULL, 2, &t, corr, NULL, NULL, NULL, &untouched), LDF_ERR_NULL, "meshes");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 0, &t, corr, NULL, NULL, NULL, &untouched), LDF_ERR_INVALID_ARG, "no meshes");
    EXPECT_ERR(ldf_model_fine_tune(base, meshes, 2, &t, corr, NULL, stop_at_end, NULL, &untouched), LDF_ERR_CANCELLED, "cancel");
    EXPECT_ERR(ldf_model_training(NULL, &mode, NULL, NULL), LDF_ERR_NULL, "model");
    EXPECT_ERR(ldf_model_training((const LdfModel *)fake, &mode, NULL, NULL), LDF_ERR_INVALID_ARG, "live LdfModel");
    CHECK(untouched == SENTINEL);

    ldf_model_free(again);
    ldf_model_free(base);
    ldf_model_free(loaded);
    ldf_model_free(tuned);
    ldf_mesh_free(mb);
    ldf_mesh_free(ma);
}
