/*
 * match_dense: the dense map from C -- every vertex of mesh A to a vertex of mesh B.
 *
 *   match_dense MODEL A_MESH B_MESH OUT_PREFIX   two meshes (OFF, PLY, OBJ) and a model
 *   match_dense                                a built-in pair (no files): a warped torus
 *                                              and a bent, renumbered copy of it, a small
 *                                              model trained on the spot, the map scored
 *
 * It extracts the model's features on both meshes (ldf_extract), grows their matches
 * into a dense map (ldf_match_dense, with a progress line), and writes
 *   OUT_PREFIX_map.txt   line i: the vertex of B that vertex i of A maps to, -1 if none
 *   OUT_PREFIX_a.ply     A coloured by position
 *   OUT_PREFIX_b.ply     B coloured through its own dense map to A: corresponding points
 *                        share a colour (open both in MeshLab side by side)
 * Meshes in your own arrays go to ldf_mesh_new (the built-in pair does that); files go to
 * ldf_mesh_read, and ldf_mesh_positions / ldf_mesh_kept_triangles give their arrays back
 * (to write the coloured PLYs).
 *
 * Build: examples/c/CMakeLists.txt (find_package(ldf), ldf::ldf), or
 *   cc -std=c99 match_dense.c $(pkg-config --cflags --libs ldf) -lm -o match_dense
 */
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ldf.h>

static const double PI = 3.14159265358979323846;

static int report_failure(const char *call, LdfStatus status) {
    char msg[512];
    ldf_last_error(msg, sizeof msg);
    fprintf(stderr, "match_dense: %s failed: %s: %s\n", call, ldf_status_name(status), msg);
    return 1;
}

#define TRY(call)                                       \
    do {                                                \
        LdfStatus status_ = (call);                     \
        if (status_ != LDF_OK) {                        \
            exit_code = report_failure(#call, status_); \
            goto cleanup;                               \
        }                                               \
    } while (0)

/* A triangle mesh in plain arrays, the form ldf_mesh_new takes. */
typedef struct {
    double *xyz;  /* 3 per vertex */
    uint32_t *tri; /* 3 per triangle */
    size_t nv, nt;
} Arrays;

static void arrays_free(Arrays *m) {
    free(m->xyz);
    free(m->tri);
    m->xyz = NULL;
    m->tri = NULL;
}

static int arrays_alloc(Arrays *m, size_t nv, size_t nt) {
    m->nv = nv;
    m->nt = nt;
    m->xyz = malloc(3 * nv * sizeof *m->xyz);
    m->tri = malloc(3 * nt * sizeof *m->tri);
    return m->xyz && m->tri;
}

/* The mesh as libldf keeps it, in the caller's numbering (what ldf_mesh_read parsed);
 * 0 on failure, reported. */
static int arrays_of(const LdfMesh *mesh, Arrays *m) {
    LdfMeshReport rep;
    LdfStatus st;
    size_t i;
    if ((st = ldf_mesh_report(mesh, &rep, sizeof rep)) != LDF_OK)
        return !report_failure("ldf_mesh_report", st);
    if (!arrays_alloc(m, ldf_mesh_vertex_count(mesh), (size_t)rep.triangles)) {
        fprintf(stderr, "match_dense: out of memory\n");
        return 0;
    }
    if ((st = ldf_mesh_positions(mesh, m->xyz, 3 * m->nv)) != LDF_OK)
        return !report_failure("ldf_mesh_positions", st);
    if ((st = ldf_mesh_kept_triangles(mesh, m->tri, 3 * m->nt)) != LDF_OK)
        return !report_failure("ldf_mesh_kept_triangles", st);
    /* A vertex the cleaning left out (NaN) is in no kept triangle; 0 keeps the PLY valid. */
    for (i = 0; i < 3 * m->nv; ++i)
        if (isnan(m->xyz[i])) m->xyz[i] = 0;
    return 1;
}

/* The built-in pair. A: a torus warped so that it has no symmetry (a shape with one has
 * no unique map to itself). B: A bent (z += 0.15 x^2, close to an isometry), turned 90
 * degrees about z, and numbered backwards, so the true map is i -> nv - 1 - i. */
static int builtin_pair(Arrays *a, Arrays *b) {
    const size_t nu = 48, nw = 24, nv = nu * nw, nt = 2 * nu * nw;
    size_t i, j;
    if (!arrays_alloc(a, nv, nt) || !arrays_alloc(b, nv, nt)) return 0;
    for (i = 0; i < nu; ++i)
        for (j = 0; j < nw; ++j) {
            const double u = 2 * PI * i / nu, w = 2 * PI * j / nw;
            const double x = (1 + 0.35 * cos(w)) * cos(u), y = (1 + 0.35 * cos(w)) * sin(u),
                         z = 0.35 * sin(w);
            double *p = &a->xyz[3 * (i * nw + j)];
            p[0] = x * (1 + 0.25 * y);
            p[1] = y + 0.2 * x * x;
            p[2] = z * (1 + 0.3 * x) + 0.1 * x * y;
        }
    for (i = 0; i < nu; ++i)
        for (j = 0; j < nw; ++j) {
            const uint32_t v00 = (uint32_t)(i * nw + j), v10 = (uint32_t)(((i + 1) % nu) * nw + j),
                           v01 = (uint32_t)(i * nw + (j + 1) % nw),
                           v11 = (uint32_t)(((i + 1) % nu) * nw + (j + 1) % nw);
            uint32_t *t = &a->tri[6 * (i * nw + j)];
            t[0] = v00, t[1] = v10, t[2] = v11;
            t[3] = v00, t[4] = v11, t[5] = v01;
        }
    for (i = 0; i < nv; ++i) {
        const double *p = &a->xyz[3 * i];
        double *q = &b->xyz[3 * (nv - 1 - i)];
        q[0] = -p[1];
        q[1] = p[0];
        q[2] = p[2] + 0.15 * p[0] * p[0];
    }
    for (i = 0; i < 3 * nt; ++i) b->tri[i] = (uint32_t)(nv - 1 - a->tri[i]);
    return 1;
}

/* What the progress callback prints: a label and the last tenth shown. */
typedef struct {
    const char *label;
    int tenths;
} Progress;

/* Prints the progress of a call every tenth, on one line; returning non-zero would
 * cancel it (LDF_ERR_CANCELLED, nothing made). libldf never calls it from two threads
 * at once, so the plain struct is safe. */
static int32_t show_progress(double fraction, void *user_data) {
    Progress *p = user_data;
    const int tenths = (int)(10 * fraction);
    if (tenths > p->tenths) {
        p->tenths = tenths;
        fprintf(stderr, "\r%s %3d%%", p->label, 10 * tenths);
        if (tenths >= 10) fputc('\n', stderr);
    }
    return 0;
}

/* A vertex's position in its mesh's bounding box [lo, hi] as red, green, blue. */
static void position_colour(const double *p, const double lo[3], const double hi[3], unsigned char rgb[3]) {
    int k;
    for (k = 0; k < 3; ++k) {
        const double t = hi[k] > lo[k] ? (p[k] - lo[k]) / (hi[k] - lo[k]) : 0.5;
        rgb[k] = (unsigned char)(40 + 215 * t);
    }
}

/* colour_of[v] is the vertex of `source` whose colour vertex v of `m` takes (LEFT_OUT: grey). */
static int write_ply(const char *path, const Arrays *m, const Arrays *source, const uint32_t *colour_of) {
    FILE *f = fopen(path, "w");
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    size_t i;
    int k;
    if (!f) return 0;
    for (i = 0; i < source->nv; ++i)
        for (k = 0; k < 3; ++k) {
            lo[k] = fmin(lo[k], source->xyz[3 * i + k]);
            hi[k] = fmax(hi[k], source->xyz[3 * i + k]);
        }
    fprintf(f, "ply\nformat ascii 1.0\nelement vertex %zu\nproperty double x\nproperty double y\n"
               "property double z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\n"
               "element face %zu\nproperty list uchar uint vertex_indices\nend_header\n",
            m->nv, m->nt);
    for (i = 0; i < m->nv; ++i) {
        unsigned char rgb[3] = {128, 128, 128};
        if (colour_of[i] != LDF_DENSE_LEFT_OUT) position_colour(&source->xyz[3 * colour_of[i]], lo, hi, rgb);
        fprintf(f, "%.9g %.9g %.9g %u %u %u\n", m->xyz[3 * i], m->xyz[3 * i + 1], m->xyz[3 * i + 2],
                rgb[0], rgb[1], rgb[2]);
    }
    for (i = 0; i < m->nt; ++i)
        fprintf(f, "3 %" PRIu32 " %" PRIu32 " %" PRIu32 "\n", m->tri[3 * i], m->tri[3 * i + 1],
                m->tri[3 * i + 2]);
    return fclose(f) == 0;
}

int main(int argc, char **argv) {
    int exit_code = 0, builtin = argc == 1;
    const char *prefix = builtin ? "match_dense" : argv[argc - 1];
    char path[4096];
    Arrays a = {0}, b = {0};
    LdfMesh *ma = NULL, *mb = NULL;
    LdfModel *model = NULL;
    LdfFeatures *fa = NULL, *fb = NULL;
    LdfDenseMap *ab = NULL, *ba = NULL;
    uint32_t *to_b = NULL, *to_a = NULL, *identity = NULL;
    LdfDenseParams dp;
    Progress forward = {"dense map A -> B", -1}, backward = {"dense map B -> A", -1};
    size_t i;
    FILE *out;

    if (argc != 1 && argc != 5) {
        fprintf(stderr, "usage: %s [MODEL A.off B.off OUT_PREFIX]\n", argv[0]);
        return 2;
    }
    if (ldf_abi_version() != LDF_ABI_VERSION) {
        fprintf(stderr, "match_dense: built for libldf ABI %d, running with ABI %" PRIu32 "\n",
                LDF_ABI_VERSION, ldf_abi_version());
        return 1;
    }
    if (builtin) {
        if (!builtin_pair(&a, &b)) {
            fprintf(stderr, "match_dense: out of memory\n");
            exit_code = 1;
            goto cleanup;
        }
        TRY(ldf_mesh_new(a.xyz, a.nv, a.tri, a.nt, &ma));
        TRY(ldf_mesh_new(b.xyz, b.nv, b.tri, b.nt, &mb));
    } else {
        TRY(ldf_mesh_read(argv[2], &ma));
        TRY(ldf_mesh_read(argv[3], &mb));
        if (!arrays_of(ma, &a) || !arrays_of(mb, &b)) {
            exit_code = 1;
            goto cleanup;
        }
    }

    if (builtin) {
        /* A small model, trained in seconds on the pair itself. For real shapes, train one
         * on a collection (ldf_model_train) once and load it, as the MODEL argument does. */
        const LdfMesh *both[2] = {ma, mb};
        LdfModelParams p;
        TRY(ldf_model_params_default(&p));
        p.codebook.n_words = 16;
        p.codebook.sihks.spectrum.k = 40;
        p.dbn.n_layers = 2;
        p.dbn.layer_sizes[0] = 32;
        p.dbn.layer_sizes[1] = 16;
        p.dbn.epochs = 5;
        p.dbn.batch_size = 20;
        p.samples = 120;
        fprintf(stderr, "training a small model on the built-in pair (%zu vertices each)\n", a.nv);
        TRY(ldf_model_train(both, 2, &p, &model));
    } else {
        TRY(ldf_model_load(argv[1], &model));
    }

    /* The model's features (LDF) at its sample points of each mesh. */
    TRY(ldf_extract(model, ma, NULL, &fa));
    TRY(ldf_extract(model, mb, NULL, &fb));

    /* Both ways: A -> B is the map written out, B -> A colours B. */
    TRY(ldf_dense_params_default(&dp));
    dp.progress = show_progress;
    dp.progress_user_data = &forward;
    TRY(ldf_match_dense(ma, fa, mb, fb, &dp, &ab));
    dp.progress_user_data = &backward;
    TRY(ldf_match_dense(mb, fb, ma, fa, &dp, &ba));

    to_b = malloc(a.nv * sizeof *to_b);
    to_a = malloc(b.nv * sizeof *to_a);
    identity = malloc(a.nv * sizeof *identity);
    if (!to_b || !to_a || !identity) {
        fprintf(stderr, "match_dense: out of memory\n");
        exit_code = 1;
        goto cleanup;
    }
    /* One entry per vertex in the caller's numbering, LDF_DENSE_LEFT_OUT where cleaning
     * left a vertex out (an unreferenced one, say). */
    TRY(ldf_dense_map_get(ab, to_b, NULL, a.nv));
    TRY(ldf_dense_map_get(ba, to_a, NULL, b.nv));
    for (i = 0; i < a.nv; ++i) identity[i] = (uint32_t)i;

    snprintf(path, sizeof path, "%s_map.txt", prefix);
    out = fopen(path, "w");
    if (!out) {
        fprintf(stderr, "match_dense: cannot write %s\n", path);
        exit_code = 1;
        goto cleanup;
    }
    for (i = 0; i < a.nv; ++i) {
        if (to_b[i] == LDF_DENSE_LEFT_OUT)
            fputs("-1\n", out);
        else
            fprintf(out, "%" PRIu32 "\n", to_b[i]);
    }
    if (fclose(out) != 0) {
        fprintf(stderr, "match_dense: cannot write %s\n", path);
        exit_code = 1;
        goto cleanup;
    }
    printf("wrote %s\n", path);
    snprintf(path, sizeof path, "%s_a.ply", prefix);
    if (!write_ply(path, &a, &a, identity)) goto write_failed;
    printf("wrote %s\n", path);
    snprintf(path, sizeof path, "%s_b.ply", prefix);
    if (!write_ply(path, &b, &a, to_a)) goto write_failed;
    printf("wrote %s\n", path);

    if (builtin) {
        /* The true image of vertex i is nv - 1 - i; score by distance in B over B's
         * bounding-box diagonal (the built-in pair has no geodesic ground truth file). */
        double lo[3], hi[3], diag = 0, sum = 0;
        size_t exact = 0, close = 0;
        TRY(ldf_mesh_bounding_box(mb, lo, hi));
        for (i = 0; i < 3; ++i) diag += (hi[i] - lo[i]) * (hi[i] - lo[i]);
        diag = sqrt(diag);
        for (i = 0; i < a.nv; ++i) {
            const size_t truth = a.nv - 1 - i;
            double d = 0;
            int k;
            for (k = 0; k < 3; ++k) {
                const double e = b.xyz[3 * to_b[i] + k] - b.xyz[3 * truth + k];
                d += e * e;
            }
            d = sqrt(d) / diag;
            sum += d;
            exact += to_b[i] == truth;
            close += d <= 0.05;
        }
        printf("built-in pair: %zu vertices; %.1f%% mapped to their true vertex, %.1f%% within "
               "0.05 of the diagonal, mean error %.4f of the diagonal\n",
               a.nv, 100.0 * exact / a.nv, 100.0 * close / a.nv, sum / a.nv);
        if (close < a.nv * 9 / 10) {
            fprintf(stderr, "match_dense: fewer than 90%% of the vertices are within 0.05\n");
            exit_code = 1;
        }
    }
    goto cleanup;

write_failed:
    fprintf(stderr, "match_dense: cannot write %s\n", path);
    exit_code = 1;
cleanup:
    free(to_b);
    free(to_a);
    free(identity);
    ldf_dense_map_free(ab); /* every _free takes NULL */
    ldf_dense_map_free(ba);
    ldf_features_free(fa);
    ldf_features_free(fb);
    ldf_model_free(model);
    ldf_mesh_free(ma);
    ldf_mesh_free(mb);
    arrays_free(&a);
    arrays_free(&b);
    return exit_code;
}
