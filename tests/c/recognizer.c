/* C test of the recognizer calls (ldf_recognizer_*, ldf_shape_descriptor,
 * ldf_shape_distance): every export and its documented error paths, as C sees them.
 * Two classes of small generated surfaces (a grid lifted by a smooth bump, or by fine
 * ripples), four phases each; a tiny model (6 words, a 21-16-8 network) extracts their
 * local deep features; a recognizer trained on two phases of each class classifies the
 * other two. Run by tests/c_smoke.rs with a scratch folder as its argument. */
#include "ldf.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0;
static int checks = 0;

#define CHECK(cond)                                                                 \
    do {                                                                            \
        ++checks;                                                                   \
        if (!(cond)) {                                                              \
            ++failures;                                                             \
            fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
        }                                                                           \
    } while (0)

#define EXPECT_ERR(call, want, word) expect_err((call), (want), (word), __LINE__, #call)

static void expect_err(LdfStatus got, LdfStatus want, const char *word, int line, const char *text) {
    char msg[512];
    size_t need = ldf_last_error(msg, sizeof msg);
    ++checks;
    if (got != want || need <= 1 || (word && !strstr(msg, word))) {
        ++failures;
        fprintf(stderr, "recognizer.c:%d: %s\n  got %s (want %s), message \"%s\" (want \"%s\")\n",
                line, text, ldf_status_name(got), ldf_status_name(want), msg, word ? word : "");
    }
}

enum { NX = 16, NV = NX * NX, NT = 2 * (NX - 1) * (NX - 1), PHASES = 4, SHAPES = 2 * PHASES };

/* Class 0: one smooth bump; class 1: fine ripples. `phase` moves them. */
static LdfMesh *surface(int cls, double phase) {
    static double xyz[3 * NV];
    static uint32_t tri[3 * NT];
    LdfMesh *m = NULL;
    int i, j, t = 0;
    for (j = 0; j < NX; ++j)
        for (i = 0; i < NX; ++i) {
            double x = (double)i / (NX - 1), y = (double)j / (NX - 1);
            double *p = xyz + 3 * (j * NX + i);
            p[0] = x;
            p[1] = y;
            p[2] = cls == 0 ? 0.25 * exp(-((x - 0.5 - 0.1 * phase) * (x - 0.5 - 0.1 * phase) +
                                           (y - 0.5) * (y - 0.5)) / 0.05)
                            : 0.06 * sin(14.0 * x + phase) * sin(14.0 * y);
        }
    for (j = 0; j + 1 < NX; ++j)
        for (i = 0; i + 1 < NX; ++i) {
            uint32_t a = (uint32_t)(j * NX + i), b = a + 1, c = a + NX, d = c + 1;
            tri[t++] = a; tri[t++] = b; tri[t++] = d;
            tri[t++] = a; tri[t++] = d; tri[t++] = c;
        }
    if (ldf_mesh_new(xyz, NV, tri, NT, &m) != LDF_OK) m = NULL;
    return m;
}

static int32_t cancel_now(double fraction, void *user_data) {
    (void)fraction;
    (void)user_data;
    return 1;
}

int main(int argc, char **argv) {
    const char *dir = argc > 1 ? argv[1] : ".";
    char path[1024], bad_path[1024], name[64];
    LdfMesh *meshes[SHAPES];
    LdfFeatures *feats[SHAPES], *sihks = NULL;
    LdfModelParams mp;
    LdfModel *model = NULL;
    LdfExtractParams ep;
    LdfRecognizerParams rp;
    LdfRecognizer *rec = NULL, *back = NULL, *from_meshes = NULL, *untouched = (LdfRecognizer *)0;
    const char *names[2] = {"bump", "ripples"};
    const LdfFeatures *train[4];
    const LdfMesh *train_meshes[4];
    uint32_t labels[4] = {0, 0, 1, 1}, label = 99;
    double scores[2], desc_a[64], desc_b[64], d = -1;
    size_t i, words;
    int k;

    for (k = 0; k < SHAPES; ++k) {
        meshes[k] = surface(k / PHASES, 0.15 * (k % PHASES));
        CHECK(meshes[k] != NULL);
    }
    CHECK(ldf_model_params_default(&mp) == LDF_OK);
    mp.codebook.n_words = 6;
    mp.codebook.sihks.spectrum.k = 30;
    mp.dbn.n_layers = 2;
    mp.dbn.layer_sizes[0] = 16;
    mp.dbn.layer_sizes[1] = 8;
    mp.dbn.epochs = 2;
    mp.dbn.batch_size = 10;
    mp.samples = 40;
    {
        const LdfMesh *two[2];
        two[0] = meshes[0];
        two[1] = meshes[PHASES];
        CHECK(ldf_model_train(two, 2, &mp, &model) == LDF_OK);
    }
    CHECK(ldf_extract_params_default(&ep) == LDF_OK);
    ep.geometry = 0;
    for (k = 0; k < SHAPES; ++k) CHECK(ldf_extract(model, meshes[k], &ep, &feats[k]) == LDF_OK);
    ep.kind = LDF_FEATURE_SIHKS;
    CHECK(ldf_extract(model, meshes[0], &ep, &sihks) == LDF_OK);

    /* Defaults, then training on phases 0 and 1 of each class. */
    CHECK(ldf_recognizer_params_default(&rp) == LDF_OK);
    CHECK(rp.words == 64 && rp.classifier == LDF_CLASSIFIER_LOGISTIC && rp.metric == LDF_DISTANCE_CHI2);
    rp.words = 8;
    train[0] = feats[0]; train[1] = feats[1];
    train[2] = feats[PHASES]; train[3] = feats[PHASES + 1];
    CHECK(ldf_recognizer_train(train, labels, 4, names, 2, &rp, &rec) == LDF_OK);
    CHECK(ldf_recognizer_class_count(rec) == 2);
    CHECK(ldf_recognizer_words(rec) == 8);
    CHECK(ldf_recognizer_feature_kind(rec) == LDF_FEATURE_LDF);
    CHECK(ldf_recognizer_class_name(rec, 1, name, sizeof name) == 8 && strcmp(name, "ripples") == 0);
    CHECK(ldf_recognizer_class_name(rec, 0, NULL, 0) == 5);
    CHECK(ldf_recognizer_class_name(rec, 0, name, 3) == 5 && strcmp(name, "bu") == 0);
    CHECK(ldf_recognizer_class_name(rec, 2, name, sizeof name) == 0);
    CHECK(ldf_recognizer_class_name(NULL, 0, name, sizeof name) == 0);

    /* The held-out phases are recognized; scores are a distribution. */
    for (k = 0; k < SHAPES; ++k) {
        if (k % PHASES < 2) continue;
        label = 99;
        CHECK(ldf_recognizer_classify(rec, feats[k], &label, scores, 2) == LDF_OK);
        CHECK(label == (uint32_t)(k / PHASES));
        if (label != (uint32_t)(k / PHASES))
            fprintf(stderr, "shape %d: label %u, scores %g %g\n", k, (unsigned)label, scores[0], scores[1]);
        CHECK(fabs(scores[0] + scores[1] - 1.0) < 1e-9 && scores[label] >= 0.5);
    }
    CHECK(ldf_recognizer_classify(rec, feats[2], &label, NULL, 0) == LDF_OK && label == 0);

    /* Descriptors and distances. */
    words = ldf_recognizer_words(rec);
    CHECK(ldf_shape_descriptor(rec, feats[2], desc_a, 64) == LDF_OK);
    CHECK(ldf_shape_descriptor(rec, feats[PHASES + 2], desc_b, words) == LDF_OK);
    {
        double s = 0;
        for (i = 0; i < words; ++i) s += desc_a[i];
        CHECK(fabs(s - 1.0) < 1e-9);
    }
    CHECK(ldf_shape_distance(rec, desc_a, desc_a, words, &d) == LDF_OK && d == 0.0);
    CHECK(ldf_shape_distance(rec, desc_a, desc_b, words, &d) == LDF_OK && d > 0.0 && d <= 1.0);
    EXPECT_ERR(ldf_shape_distance(rec, desc_a, desc_b, words + 1, &d), LDF_ERR_INVALID_ARG, "len");
    EXPECT_ERR(ldf_shape_distance(rec, desc_a, NULL, words, &d), LDF_ERR_NULL, "b");
    EXPECT_ERR(ldf_shape_descriptor(rec, feats[2], desc_a, words - 1), LDF_ERR_BUFFER_TOO_SMALL, "out");
    EXPECT_ERR(ldf_shape_descriptor(rec, sihks, desc_a, 64), LDF_ERR_INVALID_ARG, "SI-HKS");

    /* Classification errors; outputs untouched on failure. */
    label = 77;
    EXPECT_ERR(ldf_recognizer_classify(rec, feats[2], &label, scores, 1), LDF_ERR_BUFFER_TOO_SMALL, "scores");
    EXPECT_ERR(ldf_recognizer_classify(rec, sihks, &label, scores, 2), LDF_ERR_INVALID_ARG, "SI-HKS");
    EXPECT_ERR(ldf_recognizer_classify(NULL, feats[2], &label, scores, 2), LDF_ERR_NULL, "rec");
    EXPECT_ERR(ldf_recognizer_classify(rec, NULL, &label, scores, 2), LDF_ERR_NULL, "features");
    EXPECT_ERR(ldf_recognizer_classify(rec, feats[2], NULL, scores, 2), LDF_ERR_NULL, "label");
    CHECK(label == 77);

    /* Training errors, *out untouched. */
    {
        uint32_t out_of_range[4] = {0, 0, 1, 2}, one_class[4] = {0, 0, 0, 0};
        const char *dup[2] = {"same", "same"};
        EXPECT_ERR(ldf_recognizer_train(train, labels, 0, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "no training shapes");
        EXPECT_ERR(ldf_recognizer_train(train, out_of_range, 4, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "out of range");
        EXPECT_ERR(ldf_recognizer_train(train, one_class, 4, names, 1, &rp, &untouched), LDF_ERR_INVALID_ARG, "at least 2 classes");
        EXPECT_ERR(ldf_recognizer_train(train, one_class, 4, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "no training shape");
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, dup, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "same name");
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, names, 2, &rp, NULL), LDF_ERR_NULL, "out");
        EXPECT_ERR(ldf_recognizer_train(NULL, labels, 4, names, 2, &rp, &untouched), LDF_ERR_NULL, "features");
        train[3] = sihks;
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "one kind");
        train[3] = feats[PHASES + 1];
        rp.classifier = 7;
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "classifier");
        rp.classifier = LDF_CLASSIFIER_NEAREST;
        rp.metric = -1;
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "metric");
        rp.metric = LDF_DISTANCE_CHI2;
        rp.words = 1;
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, names, 2, &rp, &untouched), LDF_ERR_INVALID_ARG, "words");
        rp.words = 8;
        rp.progress = cancel_now;
        EXPECT_ERR(ldf_recognizer_train(train, labels, 4, names, 2, &rp, &untouched), LDF_ERR_CANCELLED, "cancel");
        rp.progress = NULL;
        CHECK(untouched == NULL);
    }

    /* NULL names: class0, class1; the logistic classifier; the L1 metric. */
    {
        LdfRecognizer *r2 = NULL;
        rp.classifier = LDF_CLASSIFIER_LOGISTIC;
        rp.metric = LDF_DISTANCE_L1;
        CHECK(ldf_recognizer_train(train, labels, 4, NULL, 2, &rp, &r2) == LDF_OK);
        CHECK(ldf_recognizer_class_name(r2, 1, name, sizeof name) == 7 && strcmp(name, "class1") == 0);
        CHECK(ldf_recognizer_classify(r2, feats[3], &label, scores, 2) == LDF_OK && label == 0);
        CHECK(ldf_recognizer_classify(r2, feats[PHASES + 3], &label, scores, 2) == LDF_OK && label == 1);
        CHECK(ldf_shape_distance(r2, desc_a, desc_a, words, &d) == LDF_OK && d == 0.0);
        ldf_recognizer_free(r2);
        rp.classifier = LDF_CLASSIFIER_NEAREST;
        rp.metric = LDF_DISTANCE_CHI2;
    }

    /* From meshes in one call: the same recognizer as from the same features. */
    train_meshes[0] = meshes[0]; train_meshes[1] = meshes[1];
    train_meshes[2] = meshes[PHASES]; train_meshes[3] = meshes[PHASES + 1];
    CHECK(ldf_recognizer_train_meshes(model, train_meshes, labels, 4, names, 2, LDF_FEATURE_LDF, &rp, &from_meshes) == LDF_OK);
    CHECK(ldf_shape_descriptor(from_meshes, feats[2], desc_b, 64) == LDF_OK);
    CHECK(memcmp(desc_a, desc_b, sizeof(double) * words) == 0);
    EXPECT_ERR(ldf_recognizer_train_meshes(model, train_meshes, labels, 4, names, 2, 9, &rp, &untouched), LDF_ERR_INVALID_ARG, "kind");
    EXPECT_ERR(ldf_recognizer_train_meshes(NULL, train_meshes, labels, 4, names, 2, 0, &rp, &untouched), LDF_ERR_NULL, "model");

    /* The file round trip, and damaged files. */
    snprintf(path, sizeof path, "%s/recognizer.ldfr", dir);
    snprintf(bad_path, sizeof bad_path, "%s/recognizer-truncated.ldfr", dir);
    CHECK(ldf_recognizer_save(rec, path) == LDF_OK);
    CHECK(ldf_recognizer_load(path, &back) == LDF_OK);
    CHECK(ldf_recognizer_class_name(back, 0, name, sizeof name) == 5 && strcmp(name, "bump") == 0);
    CHECK(ldf_recognizer_classify(back, feats[PHASES + 3], &label, scores, 2) == LDF_OK && label == 1);
    CHECK(ldf_shape_descriptor(back, feats[2], desc_b, 64) == LDF_OK);
    CHECK(memcmp(desc_a, desc_b, sizeof(double) * words) == 0);
    {
        FILE *in = fopen(path, "rb"), *out = fopen(bad_path, "wb");
        char buf[4096];
        size_t got = in ? fread(buf, 1, sizeof buf, in) : 0;
        CHECK(in && out && got > 100);
        if (out) fwrite(buf, 1, got / 2, out);
        if (in) fclose(in);
        if (out) fclose(out);
    }
    EXPECT_ERR(ldf_recognizer_load(bad_path, &untouched), LDF_ERR_FORMAT, NULL);
    snprintf(bad_path, sizeof bad_path, "%s/no-such-recognizer.ldfr", dir);
    EXPECT_ERR(ldf_recognizer_load(bad_path, &untouched), LDF_ERR_IO, NULL);
    snprintf(bad_path, sizeof bad_path, "%s/model-not-recognizer.ldf", dir);
    CHECK(ldf_model_save(model, bad_path) == LDF_OK);
    EXPECT_ERR(ldf_recognizer_load(bad_path, &untouched), LDF_ERR_FORMAT, "not a 'recognizer'");
    EXPECT_ERR(ldf_recognizer_load(NULL, &untouched), LDF_ERR_NULL, "path");
    EXPECT_ERR(ldf_recognizer_save(NULL, path), LDF_ERR_NULL, "rec");
    CHECK(untouched == NULL);

    /* Frees: NULL is a no-op, a second free is caught. */
    ldf_recognizer_free(NULL);
    ldf_recognizer_free(back);
    ldf_recognizer_free(from_meshes);
    ldf_recognizer_free(rec);
    for (k = 0; k < SHAPES; ++k) {
        ldf_features_free(feats[k]);
        ldf_mesh_free(meshes[k]);
    }
    ldf_features_free(sihks);
    ldf_model_free(model);
    printf("recognizer: %d checks, %d failed\n", checks, failures);
    return failures != 0;
}
