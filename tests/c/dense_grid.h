/* What the dense-map C programs (dense.c, collection_dense.c) share: their check
 * counters and macros, and the small bumpy grid they map, with unreferenced vertices in
 * front so that the caller's numbering differs from the working one. Each program is
 * its own executable, so everything here is static. */
#ifndef LDF_DENSE_GRID_H
#define LDF_DENSE_GRID_H

#include "ldf.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

static int failures = 0, checks = 0;

#define CHECK(cond)                                                                  \
    do {                                                                             \
        ++checks;                                                                    \
        if (!(cond)) {                                                               \
            ++failures;                                                              \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                            \
    } while (0)

/* The status must be `want`, and the thread's message must mention `word`. */
static void expect_err(LdfStatus got, LdfStatus want, const char *word, const char *file, int line,
                       const char *text) {
    char msg[512];
    size_t need = ldf_last_error(msg, sizeof msg);
    ++checks;
    if (got != want || need <= 1 || (word && !strstr(msg, word))) {
        ++failures;
        fprintf(stderr, "%s:%d: %s\n  got %s (want %s), message \"%s\" (want \"%s\")\n", file, line,
                text, ldf_status_name(got), ldf_status_name(want), msg, word ? word : "");
    }
}
#define EXPECT_ERR(call, want, word) expect_err((call), (want), (word), __FILE__, __LINE__, #call)

enum { NX = 14, PAD = 2, NV = PAD + NX * NX };

/* An NX x NX grid over the unit square, lifted by a smooth bump whose phase poses it,
 * after PAD unreferenced vertices. NULL if the library refuses it. */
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

/* A progress callback that counts its calls in *user_data and cancels at once. */
static int32_t cancel_now(double fraction, void *user_data) {
    (void)fraction;
    ++*(int *)user_data;
    return 1;
}

/* The small model both programs train on two grids. */
static void small_model_params(LdfModelParams *p) {
    p->codebook.n_words = 6;
    p->codebook.sihks.spectrum.k = 30;
    p->dbn.n_layers = 2;
    p->dbn.layer_sizes[0] = 16;
    p->dbn.layer_sizes[1] = 8;
    p->dbn.epochs = 2;
    p->dbn.batch_size = 10;
    p->samples = 30;
}

#endif
