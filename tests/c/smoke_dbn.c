/* C smoke test of the DBN calls (ldf_dbn_*): every export, every documented error path.
 * Part of the smoke test binary: smoke.c's main calls test_dbn(dir). */
#include "smoke.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

void test_dbn(const char *dir);

enum { ROWS = 40, COLS = 12 };

static int progress_calls = 0;
static int epoch_calls = 0;
static int bad_reports = 0;

static int32_t count_progress(double fraction, void *user) {
    (void)user;
    ++progress_calls;
    if (!(fraction >= 0 && fraction <= 1)) ++bad_reports;
    return 0;
}

static int32_t count_epochs(const LdfDbnEpochReport *r, void *user) {
    int *stop_after = (int *)user;
    ++epoch_calls;
    if (r->n_layers != 2 || r->epoch < 1 || r->epoch > r->epochs || !(r->train_error >= 0)) ++bad_reports;
    return stop_after && epoch_calls >= *stop_after;
}

static int32_t stop_at_half(double fraction, void *user) {
    (void)user;
    return fraction >= 0.5;
}

/* Two latent classes of binary rows: class c switches on columns of parity c, mostly. */
static void make_data(float *x) {
    uint32_t s = 12345;
    size_t r, c;
    for (r = 0; r < ROWS; ++r)
        for (c = 0; c < COLS; ++c) {
            float p = (c % 2 == r % 2) ? 0.9f : 0.1f;
            s = s * 1664525u + 1013904223u;
            x[r * COLS + c] = ((s >> 8) / 16777216.0f) < p ? 1.0f : 0.0f;
        }
}

static void small_params(LdfDbnParams *p) {
    CHECK(ldf_dbn_params_default(p) == LDF_OK);
    p->n_layers = 2;
    p->layer_sizes[0] = 8;
    p->layer_sizes[1] = 4;
    p->epochs = 3;
    p->batch_size = 10;
}

size_t file_size(const char *path) {
    FILE *f = fopen(path, "rb");
    long n;
    if (!f) return 0;
    fseek(f, 0, SEEK_END);
    n = ftell(f);
    fclose(f);
    return n > 0 ? (size_t)n : 0;
}

int copy_prefix(const char *from, const char *to, size_t len, size_t flip) {
    FILE *in = fopen(from, "rb"), *out = fopen(to, "wb");
    size_t i;
    int ok = in && out;
    for (i = 0; ok && i < len; ++i) {
        int ch = fgetc(in);
        if (ch == EOF) break;
        if (i == flip) ch ^= 0x20;
        fputc(ch, out);
    }
    if (in) fclose(in);
    if (out) fclose(out);
    return ok;
}

void test_dbn(const char *dir) {
    static float data[ROWS * COLS], bad[ROWS * COLS];
    static float out[ROWS * 4], again[ROWS * 4], loaded_out[ROWS * 4];
    LdfDbnParams p, q;
    LdfDbn *dbn = NULL, *twin = NULL, *loaded = NULL;
    LdfDbn *const SENTINEL = (LdfDbn *)&p;
    LdfDbn *untouched = SENTINEL;
    char path[1024], broken[1024];
    size_t i, n;
    int stop_after = 2;
    make_data(data);

    /* Defaults. */
    CHECK(ldf_dbn_params_default(&p) == LDF_OK);
    CHECK(p.n_layers == 3 && p.layer_sizes[0] == 1000 && p.layer_sizes[1] == 800 && p.layer_sizes[2] == 400);
    CHECK(p.visible == LDF_DBN_BERNOULLI && p.cd_k == 1 && p.batch_size == 100 && p.epochs == 30);
    CHECK(fabsf(p.learning_rate - 0.1f) < 1e-7f && fabsf(p.final_momentum - 0.9f) < 1e-7f);
    CHECK(p.initial_momentum == 0.5f && p.momentum_epochs == 5 && p.patience == 5);
    CHECK(p.progress == NULL && p.on_epoch == NULL && LDF_DBN_MAX_LAYERS == 8);
    EXPECT_ERR(ldf_dbn_params_default(NULL), LDF_ERR_NULL, "out");

    /* Train, with both callbacks. */
    small_params(&p);
    p.progress = count_progress;
    p.on_epoch = count_epochs;
    CHECK(ldf_dbn_train(data, ROWS, COLS, &p, &dbn) == LDF_OK && dbn != NULL);
    CHECK(epoch_calls == 6 && progress_calls > 0 && bad_reports == 0);
    CHECK(ldf_dbn_input_dim(dbn) == COLS && ldf_dbn_output_dim(dbn) == 4);
    CHECK(ldf_dbn_input_dim(NULL) == 0 && ldf_dbn_output_dim(NULL) == 0);
    CHECK(ldf_dbn_forward(dbn, data, ROWS, COLS, out) == LDF_OK);
    for (i = 0; i < ROWS * 4; ++i) CHECK(out[i] > 0 && out[i] < 1);
    /* Same seed, same bits. */
    p.progress = NULL;
    p.on_epoch = NULL;
    CHECK(ldf_dbn_train(data, ROWS, COLS, &p, &twin) == LDF_OK);
    CHECK(ldf_dbn_forward(twin, data, ROWS, COLS, again) == LDF_OK);
    CHECK(memcmp(out, again, sizeof out) == 0);
    ldf_dbn_free(twin);
    /* NULL params: the defaults (one 1000-800-400 net on tiny data: too slow here, so
     * only check that NULL is accepted as far as validation, with a bad input). */
    EXPECT_ERR(ldf_dbn_train(data, 0, COLS, NULL, &untouched), LDF_ERR_INVALID_ARG, "rows");

    /* Save, load, forward again. */
    snprintf(path, sizeof path, "%s/smoke.ldfdbn", dir);
    CHECK(ldf_dbn_save(dbn, path) == LDF_OK);
    CHECK(ldf_dbn_load(path, &loaded) == LDF_OK && loaded != NULL);
    CHECK(ldf_dbn_forward(loaded, data, ROWS, COLS, loaded_out) == LDF_OK);
    CHECK(memcmp(out, loaded_out, sizeof out) == 0);
    ldf_dbn_free(loaded);

    /* Bad files. */
    n = file_size(path);
    CHECK(n > 100);
    snprintf(broken, sizeof broken, "%s/broken.ldfdbn", dir);
    CHECK(copy_prefix(path, broken, n / 2, n));
    EXPECT_ERR(ldf_dbn_load(broken, &untouched), LDF_ERR_FORMAT, "");
    CHECK(copy_prefix(path, broken, n, n - 3));
    EXPECT_ERR(ldf_dbn_load(broken, &untouched), LDF_ERR_FORMAT, "checksum");
    CHECK(copy_prefix(path, broken, 0, n));
    EXPECT_ERR(ldf_dbn_load(broken, &untouched), LDF_ERR_FORMAT, "");
    snprintf(broken, sizeof broken, "%s/no/such/dir/x.ldfdbn", dir);
    EXPECT_ERR(ldf_dbn_load(broken, &untouched), LDF_ERR_IO, "");
    EXPECT_ERR(ldf_dbn_save(dbn, broken), LDF_ERR_IO, "");
    EXPECT_ERR(ldf_dbn_load(NULL, &untouched), LDF_ERR_NULL, "path");
    EXPECT_ERR(ldf_dbn_load(path, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_dbn_save(NULL, path), LDF_ERR_NULL, "dbn");
    EXPECT_ERR(ldf_dbn_save(dbn, NULL), LDF_ERR_NULL, "path");

    /* Forward errors; the output is left alone. */
    memcpy(again, out, sizeof out);
    EXPECT_ERR(ldf_dbn_forward(NULL, data, ROWS, COLS, again), LDF_ERR_NULL, "dbn");
    EXPECT_ERR(ldf_dbn_forward(dbn, NULL, ROWS, COLS, again), LDF_ERR_NULL, "data");
    EXPECT_ERR(ldf_dbn_forward(dbn, data, ROWS, COLS, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_dbn_forward(dbn, data, ROWS, COLS - 1, again), LDF_ERR_INVALID_ARG, "columns");
    EXPECT_ERR(ldf_dbn_forward(dbn, data, 0, COLS, again), LDF_ERR_INVALID_ARG, "rows");
    EXPECT_ERR(ldf_dbn_forward(dbn, data, SIZE_MAX / 2, COLS, again), LDF_ERR_TOO_LARGE, "");
    memcpy(bad, data, sizeof data);
    bad[17] = NAN;
    EXPECT_ERR(ldf_dbn_forward(dbn, bad, ROWS, COLS, again), LDF_ERR_INVALID_ARG, "finite");
    bad[17] = 1.5f;
    EXPECT_ERR(ldf_dbn_forward(dbn, bad, ROWS, COLS, again), LDF_ERR_INVALID_ARG, "[0, 1]");
    CHECK(memcmp(out, again, sizeof out) == 0);

    /* Training errors; *out is left alone. */
    EXPECT_ERR(ldf_dbn_train(NULL, ROWS, COLS, &p, &untouched), LDF_ERR_NULL, "data");
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &p, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_dbn_train(data, 0, COLS, &p, &untouched), LDF_ERR_INVALID_ARG, "rows");
    EXPECT_ERR(ldf_dbn_train(data, ROWS, 0, &p, &untouched), LDF_ERR_INVALID_ARG, "columns");
    EXPECT_ERR(ldf_dbn_train(data, SIZE_MAX / 2, COLS, &p, &untouched), LDF_ERR_TOO_LARGE, "");
    bad[17] = INFINITY;
    EXPECT_ERR(ldf_dbn_train(bad, ROWS, COLS, &p, &untouched), LDF_ERR_INVALID_ARG, "finite");
    bad[17] = -0.5f;
    EXPECT_ERR(ldf_dbn_train(bad, ROWS, COLS, &p, &untouched), LDF_ERR_INVALID_ARG, "[0, 1]");
    q = p;
    q.layer_sizes[1] = 0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "size 0");
    q = p;
    q.n_layers = 0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "n_layers");
    q.n_layers = LDF_DBN_MAX_LAYERS + 1;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "n_layers");
    q = p;
    q.visible = 7;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "visible");
    q = p;
    q.learning_rate = 0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "learning_rate");
    q.learning_rate = NAN;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "learning_rate");
    q = p;
    q.batch_size = 0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "batch_size");
    q = p;
    q.final_momentum = 1.0f;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "momentum");
    q = p;
    q.epochs = 0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "epochs");
    q = p;
    q.cd_k = 0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "cd_k");
    q = p;
    q.holdout_fraction = 1.0;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_INVALID_ARG, "holdout");
    q = p;
    q.layer_sizes[0] = SIZE_MAX / 4;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_TOO_LARGE, "");
    /* Cancelled, by either callback. */
    q = p;
    q.progress = stop_at_half;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_CANCELLED, "cancel");
    q = p;
    epoch_calls = 0;
    q.on_epoch = count_epochs;
    q.on_epoch_user_data = &stop_after;
    EXPECT_ERR(ldf_dbn_train(data, ROWS, COLS, &q, &untouched), LDF_ERR_CANCELLED, "cancel");
    CHECK(epoch_calls == 2);
    CHECK(untouched == SENTINEL);

    /* Gaussian visible units take unscaled values. */
    q = p;
    q.visible = LDF_DBN_GAUSSIAN;
    q.learning_rate = 0.01f;
    for (i = 0; i < ROWS * COLS; ++i) bad[i] = 3.0f * data[i] - 1.5f;
    CHECK(ldf_dbn_train(bad, ROWS, COLS, &q, &twin) == LDF_OK);
    CHECK(ldf_dbn_forward(twin, bad, ROWS, COLS, again) == LDF_OK);
    ldf_dbn_free(twin);

    ldf_dbn_free(dbn);
    ldf_dbn_free(NULL);
}
