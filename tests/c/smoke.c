/* C smoke test of libldf's C ABI, compiled by the `cc` crate inside `cargo test`
 * (tests/c_smoke.rs) and linked against the built libldf.so and libldf.a in turn.
 * Every export is called; every documented error path is hit.
 * Usage: smoke <scratch directory for malformed files>                        */
#include "ldf.h"
#include "ldf.h" /* a second inclusion must be harmless */

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "smoke.h"

int failures = 0;
int checks = 0;

void expect_err(LdfStatus got, LdfStatus want, const char *word, const char *file, int line,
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

/* In other files of the smoke test. */
void test_dbn(const char *dir);
void test_model(const char *dir);
void test_tuning(const char *dir);

/* A regular octahedron with unit-distance vertices: area 4 * sqrt(3). */
static const double OCTA_XYZ[] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
static const uint32_t OCTA_TRI[] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4,
                                    2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};

static void test_version(void) {
    CHECK(ldf_version() == LDF_VERSION_NUMBER);
    CHECK(ldf_abi_version() == LDF_ABI_VERSION);
    CHECK(strcmp(ldf_version_string(), LDF_VERSION_STRING) == 0);
    CHECK(strcmp(ldf_status_name(LDF_OK), "LDF_OK") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_NULL), "LDF_ERR_NULL") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_INVALID_ARG), "LDF_ERR_INVALID_ARG") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_INVALID_MESH), "LDF_ERR_INVALID_MESH") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_TOO_LARGE), "LDF_ERR_TOO_LARGE") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_BUFFER_TOO_SMALL), "LDF_ERR_BUFFER_TOO_SMALL") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_IO), "LDF_ERR_IO") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_FORMAT), "LDF_ERR_FORMAT") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_NUMERICAL), "LDF_ERR_NUMERICAL") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_CANCELLED), "LDF_ERR_CANCELLED") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_PANIC), "LDF_ERR_PANIC") == 0);
    CHECK(strcmp(ldf_status_name(LDF_ERR_UNSUPPORTED_VERSION), "LDF_ERR_UNSUPPORTED_VERSION") == 0);
    CHECK(strcmp(ldf_status_name(-3), "LDF_ERR_UNKNOWN") == 0);
    CHECK(strcmp(ldf_status_name(12345), "LDF_ERR_UNKNOWN") == 0);
}

static void test_last_error_copy_out(void) {
    LdfMesh *m = NULL;
    char small[8];
    size_t need;
    EXPECT_ERR(ldf_mesh_new(NULL, 3, OCTA_TRI, 1, &m), LDF_ERR_NULL, "xyz");
    need = ldf_last_error(NULL, 0);
    CHECK(need > sizeof small);
    memset(small, 'x', sizeof small);
    CHECK(ldf_last_error(small, sizeof small) == need);
    CHECK(small[sizeof small - 1] == '\0' && strlen(small) == sizeof small - 1);
    CHECK(ldf_last_error(small, 1) == need && small[0] == '\0');
    /* Success leaves the message alone. */
    CHECK(ldf_mesh_new(OCTA_XYZ, 6, OCTA_TRI, 8, &m) == LDF_OK);
    CHECK(ldf_last_error(NULL, 0) == need);
    ldf_mesh_free(m);
}

/* Checks L and M of a mesh whose every vertex is kept. */
static void check_operators(const LdfMesh *m, double area) {
    size_t n = ldf_mesh_vertex_count(m), nnz = 0, i, k;
    size_t *row_ptr = calloc(n + 1, sizeof *row_ptr);
    uint32_t *col;
    double *val, *mass = calloc(n, sizeof *mass), mass_sum = 0;
    CHECK(ldf_mesh_stiffness_nnz(m, &nnz) == LDF_OK && nnz > n);
    col = calloc(nnz, sizeof *col);
    val = calloc(nnz, sizeof *val);
    EXPECT_ERR(ldf_mesh_stiffness_csr(m, row_ptr, n + 1, col, val, nnz - 1), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_mesh_stiffness_csr(m, row_ptr, n, col, val, nnz), LDF_ERR_BUFFER_TOO_SMALL, "row_ptr");
    CHECK(ldf_mesh_stiffness_csr(m, row_ptr, n + 1, col, val, nnz) == LDF_OK);
    CHECK(row_ptr[0] == 0 && row_ptr[n] == nnz);
    for (i = 0; i < n; ++i) {
        double row_sum = 0, diag = -1;
        for (k = row_ptr[i]; k < row_ptr[i + 1]; ++k) {
            size_t j = col[k], kk;
            int found = 0;
            row_sum += val[k];
            if (j == i) diag = val[k];
            if (k > row_ptr[i]) CHECK(col[k - 1] < col[k]);
            for (kk = row_ptr[j]; kk < row_ptr[j + 1]; ++kk)
                if (col[kk] == i) found = (val[kk] == val[k]);
            CHECK(found); /* symmetric */
        }
        CHECK(fabs(row_sum) < 1e-12);
        CHECK(diag > 0);
    }
    EXPECT_ERR(ldf_mesh_mass(m, mass, n - 1), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    CHECK(ldf_mesh_mass(m, mass, n) == LDF_OK);
    for (i = 0; i < n; ++i) mass_sum += mass[i];
    CHECK(fabs(mass_sum - area) < 1e-12 * area);
    EXPECT_ERR(ldf_mesh_stiffness_nnz(m, NULL), LDF_ERR_NULL, "nnz");
    EXPECT_ERR(ldf_mesh_stiffness_csr(m, NULL, n + 1, col, val, nnz), LDF_ERR_NULL, "row_ptr");
    EXPECT_ERR(ldf_mesh_stiffness_csr(m, row_ptr, n + 1, NULL, val, nnz), LDF_ERR_NULL, "col_idx");
    EXPECT_ERR(ldf_mesh_stiffness_csr(m, row_ptr, n + 1, col, NULL, nnz), LDF_ERR_NULL, "values");
    EXPECT_ERR(ldf_mesh_mass(m, NULL, n), LDF_ERR_NULL, "out");
    free(row_ptr);
    free(col);
    free(val);
    free(mass);
}

static void test_octahedron(void) {
    float xyz32[18];
    LdfMesh *m = NULL, *m32 = NULL;
    LdfMeshReport r;
    double area = 0, area32 = 0, mel = 0, lo[3], hi[3], tri_area[8];
    uint8_t vs[6], ts[8];
    int i;
    for (i = 0; i < 18; ++i) xyz32[i] = (float)OCTA_XYZ[i];
    CHECK(ldf_mesh_new(OCTA_XYZ, 6, OCTA_TRI, 8, &m) == LDF_OK && m != NULL);
    CHECK(ldf_mesh_new_f32(xyz32, 6, OCTA_TRI, 8, &m32) == LDF_OK && m32 != NULL);
    CHECK(ldf_mesh_vertex_count(m) == 6 && ldf_mesh_triangle_count(m) == 8);
    memset(&r, 0xff, sizeof r);
    CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK);
    CHECK(r.input_vertices == 6 && r.vertices == 6 && r.triangles == 8 && r.edges == 12);
    CHECK(r.components == 1 && r.boundary_edges == 0 && r.boundary_loops == 0);
    CHECK(r.nonmanifold_edges == 0 && r.nonmanifold_vertices == 0);
    CHECK(r.inconsistently_oriented_edges == 0 && r.euler_characteristic == 2);
    CHECK(r.repeated_index_triangles == 0 && r.zero_area_triangles == 0 && r.duplicate_triangles == 0);
    CHECK(r.unreferenced_vertices == 0 && r.dropped_component_vertices == 0);
    CHECK(ldf_mesh_area(m, &area) == LDF_OK && fabs(area - 4 * sqrt(3.0)) < 1e-12);
    CHECK(ldf_mesh_area(m32, &area32) == LDF_OK && fabs(area32 - area) < 1e-6);
    CHECK(ldf_mesh_mean_edge_length(m, &mel) == LDF_OK && fabs(mel - sqrt(2.0)) < 1e-12);
    CHECK(ldf_mesh_bounding_box(m, lo, hi) == LDF_OK);
    CHECK(lo[0] == -1 && lo[1] == -1 && lo[2] == -1 && hi[0] == 1 && hi[1] == 1 && hi[2] == 1);
    CHECK(ldf_mesh_vertex_status(m, vs, 6) == LDF_OK);
    CHECK(ldf_mesh_triangle_status(m, ts, 8) == LDF_OK);
    for (i = 0; i < 6; ++i) CHECK(vs[i] == LDF_VERTEX_KEPT);
    for (i = 0; i < 8; ++i) CHECK(ts[i] == LDF_TRIANGLE_KEPT);
    CHECK(ldf_mesh_triangle_areas(m, tri_area, 8) == LDF_OK);
    for (i = 0; i < 8; ++i) CHECK(fabs(tri_area[i] - sqrt(3.0) / 2) < 1e-12);
    check_operators(m, area);
    check_operators(m32, area32);

    /* Every NULL and every undersized buffer. */
    EXPECT_ERR(ldf_mesh_report(NULL, &r, sizeof r), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_report(m, NULL, sizeof r), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_report(m, &r, 0), LDF_ERR_INVALID_ARG, "report_size");
    EXPECT_ERR(ldf_mesh_report(m, &r, 7), LDF_ERR_INVALID_ARG, "report_size");
    {
        /* An older caller's smaller struct gets only its prefix. */
        uint64_t prefix[3] = {0, 0, 0};
        CHECK(ldf_mesh_report(m, (LdfMeshReport *)(void *)prefix, 2 * sizeof(uint64_t)) == LDF_OK);
        CHECK(prefix[0] == 6 && prefix[1] == 8 && prefix[2] == 0);
    }
    EXPECT_ERR(ldf_mesh_vertex_status(m, vs, 5), LDF_ERR_BUFFER_TOO_SMALL, "6");
    EXPECT_ERR(ldf_mesh_vertex_status(m, NULL, 6), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_vertex_status(NULL, vs, 6), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_triangle_status(m, ts, 7), LDF_ERR_BUFFER_TOO_SMALL, "8");
    EXPECT_ERR(ldf_mesh_triangle_status(m, NULL, 8), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_triangle_status(NULL, ts, 8), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_triangle_areas(m, tri_area, 7), LDF_ERR_BUFFER_TOO_SMALL, "8");
    EXPECT_ERR(ldf_mesh_triangle_areas(m, NULL, 8), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_triangle_areas(NULL, tri_area, 8), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_area(NULL, &area), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_area(m, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_mean_edge_length(NULL, &mel), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_mean_edge_length(m, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_bounding_box(NULL, lo, hi), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_bounding_box(m, NULL, hi), LDF_ERR_NULL, "min");
    EXPECT_ERR(ldf_mesh_bounding_box(m, lo, NULL), LDF_ERR_NULL, "max");
    EXPECT_ERR(ldf_mesh_stiffness_nnz(NULL, NULL), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_stiffness_csr(NULL, NULL, 0, NULL, NULL, 0), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_mass(NULL, NULL, 0), LDF_ERR_NULL, "mesh");
    CHECK(ldf_mesh_vertex_count(NULL) == 0 && ldf_mesh_triangle_count(NULL) == 0);
    {
        /* Misaligned output pointer. */
        double buf[2];
        EXPECT_ERR(ldf_mesh_area(m, (double *)(void *)((char *)buf + 1)), LDF_ERR_INVALID_ARG, "aligned");
    }
    ldf_mesh_free(m);
    ldf_mesh_free(m32);
    ldf_mesh_free(NULL); /* no-op */
}

static void test_refused_inputs(void) {
    LdfMesh *m = (LdfMesh *)(void *)&failures; /* must stay untouched on failure */
    LdfMesh *const sentinel = m;
    double xyz[18];
    uint32_t tri[24];
    memcpy(xyz, OCTA_XYZ, sizeof xyz);
    memcpy(tri, OCTA_TRI, sizeof tri);

    EXPECT_ERR(ldf_mesh_new(OCTA_XYZ, 6, OCTA_TRI, 8, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_new(NULL, 6, OCTA_TRI, 8, &m), LDF_ERR_NULL, "xyz");
    EXPECT_ERR(ldf_mesh_new(OCTA_XYZ, 6, NULL, 8, &m), LDF_ERR_NULL, "triangles");
    EXPECT_ERR(ldf_mesh_new_f32(NULL, 6, OCTA_TRI, 8, &m), LDF_ERR_NULL, "xyz");
    EXPECT_ERR(ldf_mesh_new_f32((const float *)(const void *)OCTA_XYZ, 6, NULL, 8, &m), LDF_ERR_NULL, "triangles");
    EXPECT_ERR(ldf_mesh_new_f32((const float *)(const void *)OCTA_XYZ, 6, OCTA_TRI, 8, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_new(OCTA_XYZ, 0, OCTA_TRI, 8, &m), LDF_ERR_INVALID_MESH, "no vertices");
    EXPECT_ERR(ldf_mesh_new(OCTA_XYZ, 6, OCTA_TRI, 0, &m), LDF_ERR_INVALID_MESH, "no triangles");
    EXPECT_ERR(ldf_mesh_new_f32((const float *)(const void *)OCTA_XYZ, 0, OCTA_TRI, 8, &m), LDF_ERR_INVALID_MESH, "no vertices");

    xyz[7] = NAN;
    EXPECT_ERR(ldf_mesh_new(xyz, 6, tri, 8, &m), LDF_ERR_INVALID_MESH, "vertex 2");
    xyz[7] = INFINITY;
    EXPECT_ERR(ldf_mesh_new(xyz, 6, tri, 8, &m), LDF_ERR_INVALID_MESH, "non-finite");
    {
        float f[18];
        int i;
        for (i = 0; i < 18; ++i) f[i] = (float)OCTA_XYZ[i];
        f[17] = -INFINITY;
        EXPECT_ERR(ldf_mesh_new_f32(f, 6, tri, 8, &m), LDF_ERR_INVALID_MESH, "vertex 5");
    }
    xyz[7] = 1;
    tri[10] = 6;
    EXPECT_ERR(ldf_mesh_new(xyz, 6, tri, 8, &m), LDF_ERR_INVALID_MESH, "triangle 3");
    tri[10] = 0xffffffffu;
    EXPECT_ERR(ldf_mesh_new(xyz, 6, tri, 8, &m), LDF_ERR_INVALID_MESH, "below 6");
    tri[10] = 0;

    /* Counts whose byte size overflows: refused before any memory is touched. */
    EXPECT_ERR(ldf_mesh_new(xyz, SIZE_MAX / 2, tri, 8, &m), LDF_ERR_TOO_LARGE, "vertices");
    EXPECT_ERR(ldf_mesh_new(xyz, 6, tri, SIZE_MAX / 3 + 1, &m), LDF_ERR_TOO_LARGE, "triangles");
    EXPECT_ERR(ldf_mesh_new(xyz, SIZE_MAX / 24 + 1, tri, 8, &m), LDF_ERR_TOO_LARGE, "overflow");
    EXPECT_ERR(ldf_mesh_new_f32((const float *)(const void *)xyz, SIZE_MAX / 12 + 1, tri, 8, &m), LDF_ERR_TOO_LARGE, "overflow");

    {
        /* All triangles degenerate: (i, i, j) and collinear. */
        const double line[] = {0, 0, 0, 1, 0, 0, 2, 0, 0};
        const uint32_t bad[] = {0, 0, 1, 0, 1, 2, 2, 2, 2};
        EXPECT_ERR(ldf_mesh_new(line, 3, bad, 3, &m), LDF_ERR_INVALID_MESH, "no usable triangle");
    }
    CHECK(m == sentinel);
}

static void test_cleaning(void) {
    LdfMesh *m = NULL;
    LdfMeshReport r;
    /* Octahedron + a repeated-index triangle + a duplicate (flipped) + an unreferenced
     * vertex + a second, smaller piece (a single triangle far away). */
    double xyz[3 * 10];
    uint32_t tri[3 * 11];
    uint8_t vs[10], ts[11];
    double mass[10], area = 0, sum = 0;
    int i;
    memcpy(xyz, OCTA_XYZ, sizeof OCTA_XYZ);
    memcpy(tri, OCTA_TRI, sizeof OCTA_TRI);
    xyz[18] = 5; xyz[19] = 5; xyz[20] = 5;                  /* vertex 6: unreferenced */
    xyz[21] = 10; xyz[22] = 0; xyz[23] = 0;                 /* 7, 8, 9: small piece */
    xyz[24] = 10.1; xyz[25] = 0; xyz[26] = 0;
    xyz[27] = 10; xyz[28] = 0.1; xyz[29] = 0;
    tri[24] = 0; tri[25] = 0; tri[26] = 2;                  /* triangle 8: repeated index */
    tri[27] = 4; tri[28] = 2; tri[29] = 0;                  /* 9: duplicate of 0, flipped */
    tri[30] = 7; tri[31] = 8; tri[32] = 9;                  /* 10: other component */
    CHECK(ldf_mesh_new(xyz, 10, tri, 11, &m) == LDF_OK);
    CHECK(ldf_mesh_vertex_count(m) == 10 && ldf_mesh_triangle_count(m) == 11);
    CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK);
    CHECK(r.vertices == 6 && r.triangles == 8 && r.components == 2);
    CHECK(r.repeated_index_triangles == 1 && r.duplicate_triangles == 1);
    CHECK(r.unreferenced_vertices == 1 && r.dropped_component_vertices == 3);
    CHECK(r.dropped_component_triangles == 1);
    CHECK(ldf_mesh_vertex_status(m, vs, 10) == LDF_OK);
    for (i = 0; i < 6; ++i) CHECK(vs[i] == LDF_VERTEX_KEPT);
    CHECK(vs[6] == LDF_VERTEX_UNREFERENCED);
    for (i = 7; i < 10; ++i) CHECK(vs[i] == LDF_VERTEX_OTHER_COMPONENT);
    CHECK(ldf_mesh_triangle_status(m, ts, 11) == LDF_OK);
    CHECK(ts[8] == LDF_TRIANGLE_REPEATED_INDEX && ts[9] == LDF_TRIANGLE_DUPLICATE);
    CHECK(ts[10] == LDF_TRIANGLE_OTHER_COMPONENT && ts[0] == LDF_TRIANGLE_KEPT);
    CHECK(ldf_mesh_mass(m, mass, 10) == LDF_OK);
    CHECK(ldf_mesh_area(m, &area) == LDF_OK);
    for (i = 0; i < 6; ++i) sum += mass[i];
    for (i = 6; i < 10; ++i) CHECK(isnan(mass[i]));
    CHECK(fabs(sum - area) < 1e-12);
    {
        size_t nnz = 0, row_ptr[11];
        uint32_t col[64];
        double val[64];
        CHECK(ldf_mesh_stiffness_nnz(m, &nnz) == LDF_OK && nnz == 6 + 2 * 12);
        CHECK(ldf_mesh_stiffness_csr(m, row_ptr, 11, col, val, 64) == LDF_OK);
        for (i = 6; i < 10; ++i) CHECK(row_ptr[i] == row_ptr[i + 1]); /* left-out rows empty */
    }
    ldf_mesh_free(m);

    /* A single triangle: one boundary loop. */
    {
        const double t_xyz[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
        const uint32_t t_tri[] = {0, 1, 2};
        CHECK(ldf_mesh_new(t_xyz, 3, t_tri, 1, &m) == LDF_OK);
        CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK);
        CHECK(r.boundary_edges == 3 && r.boundary_loops == 1 && r.euler_characteristic == 1);
        CHECK(ldf_mesh_area(m, &area) == LDF_OK && fabs(area - 0.5) < 1e-15);
        ldf_mesh_free(m);
    }
    /* A non-manifold fan: three triangles on one edge, and a bow tie. */
    {
        const double f_xyz[] = {0, 0, 0, 1, 0, 0, 0.5, 1, 0, 0.5, -1, 0, 0.5, 0, 1};
        const uint32_t f_tri[] = {0, 1, 2, 1, 0, 3, 0, 1, 4};
        const double b_xyz[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, -1, 0, 0, -1, -1, 0};
        const uint32_t b_tri[] = {0, 1, 2, 0, 3, 4};
        CHECK(ldf_mesh_new(f_xyz, 5, f_tri, 3, &m) == LDF_OK);
        CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK && r.nonmanifold_edges == 1);
        ldf_mesh_free(m);
        CHECK(ldf_mesh_new(b_xyz, 5, b_tri, 2, &m) == LDF_OK);
        CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK && r.nonmanifold_vertices == 1);
        ldf_mesh_free(m);
    }
}

static int write_file(const char *dir, const char *name, const char *text, char *path, size_t len) {
    FILE *f;
    snprintf(path, len, "%s/%s", dir, name);
    f = fopen(path, "wb");
    if (!f) return 0;
    fputs(text, f);
    fclose(f);
    return 1;
}

static void test_files(const char *dir) {
    char path[1024];
    LdfMesh *m = NULL;
    LdfMeshReport r;
    EXPECT_ERR(ldf_mesh_read(NULL, &m), LDF_ERR_NULL, "path");
    EXPECT_ERR(ldf_mesh_read("x.off", NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_read("/nonexistent/dir/mesh.off", &m), LDF_ERR_IO, "mesh.off");
    EXPECT_ERR(ldf_mesh_read("\xff\xfe.off", &m), LDF_ERR_INVALID_ARG, "UTF-8");

    CHECK(write_file(dir, "quad.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", path, sizeof path));
    CHECK(ldf_mesh_read(path, &m) == LDF_OK); /* quads are fan-triangulated */
    CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK && r.input_triangles == 2 && r.vertices == 4);
    ldf_mesh_free(m);
    CHECK(write_file(dir, "tri.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", path, sizeof path));
    CHECK(ldf_mesh_read(path, &m) == LDF_OK);
    ldf_mesh_free(m);
    CHECK(write_file(dir, "tri.ply",
                     "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                     "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
                     "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
                     path, sizeof path));
    CHECK(ldf_mesh_read(path, &m) == LDF_OK);
    ldf_mesh_free(m);

    m = NULL;
    CHECK(write_file(dir, "truncated.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_FORMAT, "OFF");
    CHECK(write_file(dir, "counts.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_FORMAT, "7");
    CHECK(write_file(dir, "edge.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_FORMAT, "OFF");
    CHECK(write_file(dir, "garbage.off", "OFF\n3 1 0\n0 0 zero\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_FORMAT, "OFF");
    CHECK(write_file(dir, "truncated.ply",
                     "ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\n"
                     "property float y\nproperty float z\nend_header\n\1\2\3",
                     path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_FORMAT, "PLY");
    CHECK(write_file(dir, "bad.obj", "v 0 0 0\nv 1 0 0\nf 1 2 9\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_FORMAT, "9");
    CHECK(write_file(dir, "mesh.stl", "solid x\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_INVALID_ARG, "stl");
    CHECK(write_file(dir, "nan.off", "OFF\n3 1 0\nnan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", path, sizeof path));
    EXPECT_ERR(ldf_mesh_read(path, &m), LDF_ERR_INVALID_MESH, "non-finite");
    CHECK(m == NULL);
}

/* The host chooses libldf's thread count; results do not depend on it. */
static void test_threads(void) {
    size_t nnz = 0, n, row_ptr[7];
    uint32_t col[64];
    double one[64], two[64], mass1[6], mass2[6];
    LdfMesh *m = NULL;
    CHECK(ldf_num_threads() >= 1);
    EXPECT_ERR(ldf_set_num_threads(100000), LDF_ERR_INVALID_ARG, "100000");
    CHECK(ldf_set_num_threads(1) == LDF_OK && ldf_num_threads() == 1);
    CHECK(ldf_mesh_new(OCTA_XYZ, 6, OCTA_TRI, 8, &m) == LDF_OK);
    n = ldf_mesh_vertex_count(m);
    CHECK(n == 6 && ldf_mesh_stiffness_nnz(m, &nnz) == LDF_OK && nnz <= 64);
    CHECK(ldf_mesh_stiffness_csr(m, row_ptr, 7, col, one, 64) == LDF_OK);
    CHECK(ldf_mesh_mass(m, mass1, 6) == LDF_OK);
    ldf_mesh_free(m);
    CHECK(ldf_set_num_threads(2) == LDF_OK && ldf_num_threads() == 2);
    CHECK(ldf_mesh_new(OCTA_XYZ, 6, OCTA_TRI, 8, &m) == LDF_OK);
    CHECK(ldf_mesh_stiffness_csr(m, row_ptr, 7, col, two, 64) == LDF_OK);
    CHECK(ldf_mesh_mass(m, mass2, 6) == LDF_OK);
    CHECK(memcmp(one, two, nnz * sizeof one[0]) == 0 && memcmp(mass1, mass2, sizeof mass1) == 0);
    ldf_mesh_free(m);
    CHECK(ldf_set_num_threads(0) == LDF_OK && ldf_num_threads() >= 1);
}

/* The spectrum: the octahedron's, checked for order, the zero mode and M-orthonormality;
 * a left-out vertex's row is NaN. */
static void test_spectrum(void) {
    LdfMesh *m = NULL;
    double xyz[21], lambda[5], phi[7 * 5], mass[7];
    int a, b, i;
    memcpy(xyz, OCTA_XYZ, sizeof OCTA_XYZ);
    xyz[18] = 9; xyz[19] = 9; xyz[20] = 9; /* vertex 6: unreferenced */
    CHECK(ldf_mesh_new(xyz, 7, OCTA_TRI, 8, &m) == LDF_OK);
    CHECK(ldf_mesh_spectrum(m, 5, lambda, phi) == LDF_OK);
    CHECK(fabs(lambda[0]) < 1e-10);
    for (i = 1; i < 5; ++i) CHECK(lambda[i] >= lambda[i - 1] && lambda[i] > 0.1);
    CHECK(ldf_mesh_mass(m, mass, 7) == LDF_OK);
    for (a = 0; a < 5; ++a) {
        CHECK(isnan(phi[6 * 5 + a]));
        for (b = 0; b < 5; ++b) {
            double dot = 0;
            for (i = 0; i < 6; ++i) dot += phi[i * 5 + a] * mass[i] * phi[i * 5 + b];
            CHECK(fabs(dot - (a == b ? 1.0 : 0.0)) < 1e-8);
        }
    }
    CHECK(ldf_mesh_spectrum(m, 3, lambda, NULL) == LDF_OK); /* eigenvectors optional */
    EXPECT_ERR(ldf_mesh_spectrum(m, 0, lambda, phi), LDF_ERR_INVALID_ARG, "k = 0");
    EXPECT_ERR(ldf_mesh_spectrum(m, 7, lambda, phi), LDF_ERR_INVALID_ARG, "k = 7");
    EXPECT_ERR(ldf_mesh_spectrum(m, 5, NULL, phi), LDF_ERR_NULL, "eigenvalues");
    EXPECT_ERR(ldf_mesh_spectrum(NULL, 5, lambda, phi), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_spectrum(m, SIZE_MAX / 2, lambda, phi), LDF_ERR_TOO_LARGE, "overflow");
    {
        /* Default k on a mesh under 100 vertices: all 6 kept pairs; left-out row NaN. */
        double s[7 * 6];
        CHECK(ldf_mesh_sihks(m, NULL, s) == LDF_OK);
        for (i = 0; i < 6 * 6; ++i) CHECK(isfinite(s[i]));
        for (i = 6 * 6; i < 7 * 6; ++i) CHECK(isnan(s[i]));
    }
    ldf_mesh_free(m);
}

/* A flat nx x ny grid on [0,1]^2: big enough that the eigen-solve runs Lanczos (and so
 * reports progress) rather than the dense path of tiny meshes. */
static LdfMesh *make_grid(int nx, int ny) {
    int n = nx * ny, i, j, t = 0;
    double *xyz = malloc(sizeof(double) * 3 * (size_t)n);
    uint32_t *tri = malloc(sizeof(uint32_t) * 6 * (size_t)(nx - 1) * (size_t)(ny - 1));
    LdfMesh *m = NULL;
    for (j = 0; j < ny; ++j)
        for (i = 0; i < nx; ++i) {
            xyz[3 * (j * nx + i)] = (double)i / (nx - 1);
            xyz[3 * (j * nx + i) + 1] = (double)j / (ny - 1);
            xyz[3 * (j * nx + i) + 2] = 0;
        }
    for (j = 0; j + 1 < ny; ++j)
        for (i = 0; i + 1 < nx; ++i) {
            uint32_t a = (uint32_t)(j * nx + i), b = a + 1, c = a + (uint32_t)nx, d = c + 1;
            tri[t++] = a; tri[t++] = b; tri[t++] = d;
            tri[t++] = a; tri[t++] = d; tri[t++] = c;
        }
    if (ldf_mesh_new(xyz, (size_t)n, tri, (size_t)t / 3, &m) != LDF_OK) m = NULL;
    free(xyz);
    free(tri);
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

static int all_finite(const double *v, size_t len) {
    size_t i;
    for (i = 0; i < len; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static void test_signatures(void) {
    enum { NX = 30, N = NX * NX, K = 20 };
    LdfMesh *m = make_grid(NX, NX);
    LdfSpectrumParams sp;
    LdfSihksParams sh;
    struct progress_log log = {0, 0.0, 1, 0};
    double *out = malloc(sizeof(double) * N * 8), lambda[K], mass[N];
    double times[3] = {1e-3, 1e-2, 1e-1};
    int i, j;
    CHECK(m != NULL);
    if (!m) return;

    /* Cancel first: nothing is cached, and the next call computes it afresh. */
    CHECK(ldf_spectrum_params_default(&sp) == LDF_OK);
    CHECK(sp.k == 0 && sp.progress == NULL);
    sp.k = K;
    sp.progress = log_progress;
    sp.progress_user_data = &log;
    log.cancel_at_call = 3;
    EXPECT_ERR(ldf_mesh_spectrum_with_params(m, &sp, lambda, NULL), LDF_ERR_CANCELLED, "cancel");
    CHECK(log.calls == 3);

    log.calls = 0; log.last = 0; log.cancel_at_call = 0;
    CHECK(ldf_mesh_spectrum_with_params(m, &sp, lambda, NULL) == LDF_OK);
    CHECK(log.calls > 2 && log.monotone && log.last == 1.0);
    CHECK(fabs(lambda[0]) < 1e-8 && fabs(lambda[1] - 9.8696044010893586) < 0.05 * 9.8696044010893586);

    /* HKS: the heat trace identity sum_i M_i h(i, t) = sum_k exp(-lambda_k t). */
    CHECK(ldf_mesh_hks(m, times, 3, &sp, out) == LDF_OK);
    CHECK(ldf_mesh_mass(m, mass, N) == LDF_OK);
    for (j = 0; j < 3; ++j) {
        double lhs = 0, rhs = 0;
        for (i = 0; i < N; ++i) lhs += mass[i] * out[i * 3 + j];
        for (i = 0; i < K; ++i) rhs += exp(-lambda[i] * times[j]);
        CHECK(fabs(lhs - rhs) < 1e-8 * rhs);
    }
    times[1] = 0;
    EXPECT_ERR(ldf_mesh_hks(m, times, 3, &sp, out), LDF_ERR_INVALID_ARG, "time");
    EXPECT_ERR(ldf_mesh_hks(m, times, 0, &sp, out), LDF_ERR_INVALID_ARG, "times");
    EXPECT_ERR(ldf_mesh_hks(m, NULL, 3, &sp, out), LDF_ERR_NULL, "times");

    /* SI-HKS: NULL params = defaults (k automatic = 100 here, 6 values per vertex). */
    CHECK(ldf_mesh_sihks(m, NULL, out) == LDF_OK);
    CHECK(all_finite(out, (size_t)N * 6));
    CHECK(ldf_sihks_params_default(&sh) == LDF_OK);
    CHECK(sh.alpha == 2 && sh.tau_start == 1 && sh.tau_end == 20 && sh.frequencies == 6);
    CHECK(sh.derivative == LDF_SIHKS_ANALYTIC && sh.keep_dc == 0 && sh.reference_area == 2e4);
    sh.spectrum.k = K;
    sh.frequencies = 8;
    sh.keep_dc = 1;
    sh.derivative = LDF_SIHKS_FORWARD_DIFFERENCE;
    CHECK(ldf_mesh_sihks(m, &sh, out) == LDF_OK);
    CHECK(all_finite(out, (size_t)N * 8));
    sh.derivative = 7;
    EXPECT_ERR(ldf_mesh_sihks(m, &sh, out), LDF_ERR_INVALID_ARG, "derivative");
    sh.derivative = LDF_SIHKS_ANALYTIC;
    sh.frequencies = 0;
    EXPECT_ERR(ldf_mesh_sihks(m, &sh, out), LDF_ERR_INVALID_ARG, "frequencies");
    sh.frequencies = 6;
    sh.alpha = 1;
    EXPECT_ERR(ldf_mesh_sihks(m, &sh, out), LDF_ERR_INVALID_ARG, "alpha");
    sh.alpha = 2;
    sh.spectrum.k = N + 1;
    EXPECT_ERR(ldf_mesh_sihks(m, &sh, out), LDF_ERR_INVALID_ARG, "k");
    EXPECT_ERR(ldf_mesh_sihks(NULL, NULL, out), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_sihks(m, NULL, NULL), LDF_ERR_NULL, "out");

    CHECK(ldf_mesh_wks(m, 5, &sp, out) == LDF_OK);
    CHECK(all_finite(out, (size_t)N * 5));
    EXPECT_ERR(ldf_mesh_wks(m, 0, &sp, out), LDF_ERR_INVALID_ARG, "energies");
    free(out);
    ldf_mesh_free(m);
}

static void test_geodesics(void) {
    enum { NX = 21, N = NX * NX, S = 30 };
    LdfMesh *m = make_grid(NX, NX);
    LdfGeodesicParams gp;
    struct progress_log log = {0, 0.0, 1, 0};
    double *d = malloc(sizeof(double) * N), *fields = malloc(sizeof(double) * S * N);
    double areas[S], dist[S * S], diameter = 0, mass[N], mean = 0, total = 0;
    uint32_t samples[S], samples2[S], src[2] = {0, N - 1};
    int i, j;
    CHECK(m != NULL);
    if (!m) return;

    /* Heat distance from the corner (0,0) on the unit square: close to Euclidean. */
    CHECK(ldf_mesh_geodesic(m, src, 1, d) == LDF_OK);
    CHECK(d[0] == 0.0);
    CHECK(fabs(d[N - 1] - sqrt(2.0)) < 0.05 * sqrt(2.0));
    CHECK(fabs(d[NX - 1] - 1.0) < 0.05);
    for (i = 0; i < N; ++i) CHECK(d[i] >= 0 && isfinite(d[i]));
    CHECK(ldf_mesh_geodesic(m, src, 2, d) == LDF_OK); /* nearest of two corners */
    CHECK(d[0] == 0.0 && d[N - 1] == 0.0);
    EXPECT_ERR(ldf_mesh_geodesic(m, src, 0, d), LDF_ERR_INVALID_ARG, "no sources");
    src[1] = N;
    EXPECT_ERR(ldf_mesh_geodesic(m, src, 2, d), LDF_ERR_INVALID_ARG, "out of range");
    EXPECT_ERR(ldf_mesh_geodesic(m, NULL, 1, d), LDF_ERR_NULL, "sources");
    EXPECT_ERR(ldf_mesh_geodesic(m, src, 1, NULL), LDF_ERR_NULL, "out");

    /* Fast marching, truncated at 0.3: INFINITY beyond. */
    CHECK(ldf_mesh_geodesic_local(m, src, 1, 0.3, d) == LDF_OK);
    CHECK(d[0] == 0.0 && fabs(d[3] - 0.15) < 1e-9 && isinf(d[N - 1]));
    CHECK(ldf_mesh_geodesic_local(m, src, 1, INFINITY, d) == LDF_OK);
    CHECK(fabs(d[N - 1] - sqrt(2.0)) < 0.05 * sqrt(2.0));
    EXPECT_ERR(ldf_mesh_geodesic_local(m, src, 1, -1.0, d), LDF_ERR_INVALID_ARG, "radius");
    EXPECT_ERR(ldf_mesh_geodesic_local(m, src, 1, NAN, d), LDF_ERR_INVALID_ARG, "radius");

    /* FPS: deterministic, no repeats; the first two samples are opposite corners. */
    CHECK(ldf_mesh_fps(m, S, 7, samples) == LDF_OK);
    CHECK(ldf_mesh_fps(m, S, 7, samples2) == LDF_OK);
    CHECK(memcmp(samples, samples2, sizeof samples) == 0);
    for (i = 0; i < S; ++i)
        for (j = 0; j < i; ++j) CHECK(samples[i] != samples[j]);
    CHECK((samples[0] == 0 && samples[1] == N - 1) || (samples[0] == N - 1 && samples[1] == 0) ||
          (samples[0] == NX - 1 && samples[1] == N - NX) || (samples[0] == N - NX && samples[1] == NX - 1));
    EXPECT_ERR(ldf_mesh_fps(m, 0, 7, samples), LDF_ERR_INVALID_ARG, "samples");
    EXPECT_ERR(ldf_mesh_fps(m, N + 1, 7, samples), LDF_ERR_INVALID_ARG, "samples");

    CHECK(ldf_geodesic_params_default(&gp) == LDF_OK);
    CHECK(gp.n_samples == 0 && gp.seed == 0 && gp.progress == NULL);
    gp.n_samples = S;
    gp.seed = 7;
    gp.progress = log_progress;
    gp.progress_user_data = &log;
    log.cancel_at_call = 0;
    /* The full sampling (fields, cell areas) picks the samples ldf_mesh_fps picked. */
    CHECK(ldf_mesh_fps_fields(m, &gp, samples2, fields, areas) == LDF_OK);
    CHECK(memcmp(samples, samples2, sizeof samples) == 0);
    CHECK(log.calls >= 2 && log.monotone && log.last == 1.0);
    /* Now cached: ldf_mesh_fps serves it, and the same call again reports nothing. */
    CHECK(ldf_mesh_fps(m, S, 7, samples2) == LDF_OK);
    CHECK(memcmp(samples, samples2, sizeof samples) == 0);
    log.calls = 0;
    CHECK(ldf_mesh_fps_fields(m, &gp, samples2, NULL, NULL) == LDF_OK);
    CHECK(log.calls == 0);
    CHECK(ldf_mesh_mass(m, mass, N) == LDF_OK);
    for (i = 0; i < N; ++i) total += mass[i];
    for (i = 0; i < S; ++i) {
        mean += areas[i];
        CHECK(fields[(size_t)i * N + samples[i]] == 0.0);
    }
    CHECK(fabs(mean - total) < 1e-12 * total);
    gp.seed = 8; /* a new sampling: reports progress */
    log.calls = 0; log.last = 0; log.monotone = 1;
    CHECK(ldf_mesh_fps_fields(m, &gp, samples2, NULL, NULL) == LDF_OK);
    CHECK(log.calls >= 2 && log.monotone && log.last == 1.0);
    if (!(log.calls >= 2 && log.monotone && log.last == 1.0))
        fprintf(stderr, "  progress: %d calls, monotone %d, last %g\n", log.calls, log.monotone, log.last);
    log.calls = 0; log.last = 0; log.cancel_at_call = 1;
    gp.seed = 9;
    EXPECT_ERR(ldf_mesh_fps_fields(m, &gp, samples2, NULL, NULL), LDF_ERR_CANCELLED, "cancelled");
    gp.progress = NULL;
    gp.seed = 7;

    CHECK(ldf_mesh_sample_distances(m, &gp, dist) == LDF_OK);
    for (i = 0; i < S; ++i)
        for (j = 0; j < S; ++j) {
            CHECK(dist[i * S + j] == dist[j * S + i]);
            CHECK(i == j ? dist[i * S + j] == 0.0 : dist[i * S + j] > 0.0);
        }

    CHECK(ldf_mesh_geodesic_diameter(m, NULL, &diameter) == LDF_OK);
    CHECK(fabs(diameter - sqrt(2.0)) < 0.05 * sqrt(2.0));
    EXPECT_ERR(ldf_mesh_geodesic_diameter(m, NULL, NULL), LDF_ERR_NULL, "out");

    /* AGD: area-weighted mean 1, largest at the corners, smallest at the centre. */
    CHECK(ldf_mesh_agd(m, d) == LDF_OK);
    mean = 0;
    for (i = 0; i < N; ++i) mean += mass[i] * d[i];
    CHECK(fabs(mean / total - 1.0) < 1e-9);
    CHECK(d[0] > d[N / 2] && d[N - 1] > d[N / 2]);
    EXPECT_ERR(ldf_mesh_agd(NULL, d), LDF_ERR_NULL, "mesh");
    free(d);
    free(fields);
    ldf_mesh_free(m);
}

static double bof_max(const float *v, size_t len, int *in_range) {
    size_t i;
    double best = 0;
    *in_range = 1;
    for (i = 0; i < len; ++i) {
        if (!(v[i] >= 0 && v[i] <= 1)) *in_range = 0;
        if (v[i] > best) best = v[i];
    }
    return best;
}

static void test_codebook(const char *dir) {
    enum { NX = 14, N = NX * NX, K = 4, BOF = K * (K + 1) / 2 };
    LdfMesh *m = make_grid(NX, NX);
    const LdfMesh *meshes[1];
    LdfCodebookParams cp;
    LdfLgaBofParams lp;
    LdfCodebook *cb = NULL, *back = NULL, *custom = NULL;
    struct progress_log log = {0, 0.0, 1, 0};
    uint32_t points[3] = {0, 97, 150}, far_point = N + 5;
    float bags[3 * BOF], again[3 * BOF];
    double words[K * 7], weights[K * 7], theta[2 * K], xyz[N * 3];
    const double *blocks[1];
    size_t rows[1] = {N};
    char path[1024], junk[1024];
    int ok, i;
    CHECK(m != NULL);
    if (!m) return;
    meshes[0] = m;

    CHECK(ldf_codebook_params_default(&cp) == LDF_OK);
    CHECK(cp.n_words == 100 && cp.descriptor == LDF_DESCRIPTOR_SIHKS_AGD && cp.method == LDF_CLUSTER_IMWK);
    CHECK(cp.beta == 2 && cp.k_bof == 1 && cp.max_points_per_shape == 0 && cp.agd_samples == 400);
    CHECK(ldf_lgabof_params_default(&lp) == LDF_OK);
    CHECK(lp.radius == 0.08 && lp.k_gd == 10 && lp.weighting == LDF_BOF_AREA && lp.nodes_per_ball == 24);
    cp.n_words = K;
    cp.sihks.spectrum.k = 30;
    cp.progress = log_progress;
    cp.progress_user_data = &log;
    log.cancel_at_call = 1;
    EXPECT_ERR(ldf_codebook_train(meshes, 1, &cp, &cb), LDF_ERR_CANCELLED, "cancel");
    CHECK(cb == NULL);
    log.calls = 0; log.last = 0; log.cancel_at_call = 0;
    CHECK(ldf_codebook_train(meshes, 1, &cp, &cb) == LDF_OK);
    CHECK(log.monotone && log.last == 1.0);
    CHECK(ldf_codebook_size(cb) == K && ldf_codebook_dim(cb) == 7 && ldf_codebook_bof_len(cb) == BOF);
    CHECK(ldf_codebook_descriptor(cb) == LDF_DESCRIPTOR_SIHKS_AGD);
    CHECK(ldf_codebook_words(cb, words, weights, K * 7) == LDF_OK);
    for (i = 0, ok = 1; i < K; ++i) {
        double s = 0;
        int v;
        for (v = 0; v < 7; ++v) s += weights[i * 7 + v];
        if (fabs(s - 1) > 1e-9) ok = 0;
    }
    CHECK(ok && all_finite(words, K * 7));
    EXPECT_ERR(ldf_codebook_words(cb, words, NULL, K * 7 - 1), LDF_ERR_BUFFER_TOO_SMALL, "words");
    CHECK(ldf_codebook_assign(cb, words, 0, theta) == LDF_OK);

    CHECK(ldf_mesh_lgabof(m, cb, points, 3, NULL, bags) == LDF_OK);
    CHECK(bof_max(bags, BOF, &ok) == 1.0 && ok);
    CHECK(bof_max(bags + 2 * BOF, BOF, &ok) == 1.0 && ok);

    /* Save, load, same bags bit for bit. */
    snprintf(path, sizeof path, "%s/words.safetensors", dir);
    CHECK(ldf_codebook_save(cb, path) == LDF_OK);
    CHECK(ldf_codebook_load(path, &back) == LDF_OK);
    CHECK(ldf_codebook_size(back) == K);
    CHECK(ldf_mesh_lgabof(m, back, points, 3, &lp, again) == LDF_OK);
    CHECK(memcmp(bags, again, sizeof bags) == 0);

    /* Caller columns: the positions. */
    for (i = 0; i < N * 3; ++i) xyz[i] = 0;
    for (i = 0; i < N; ++i) { xyz[3 * i] = (double)(i % NX); xyz[3 * i + 1] = (double)(i / NX); xyz[3 * i + 2] = (double)((i * 7) % 5); }
    blocks[0] = xyz;
    CHECK(ldf_codebook_train_descriptors(blocks, rows, 1, 3, &cp, &custom) == LDF_OK);
    CHECK(ldf_codebook_descriptor(custom) == LDF_DESCRIPTOR_CUSTOM && ldf_codebook_dim(custom) == 3);
    CHECK(ldf_mesh_lgabof_descriptors(m, custom, xyz, points, 3, &lp, bags) == LDF_OK);
    CHECK(bof_max(bags, 3 * BOF, &ok) == 1.0 && ok);
    CHECK(ldf_codebook_assign(custom, xyz, 2, theta) == LDF_OK);
    CHECK(fabs(theta[0] + theta[1] + theta[2] + theta[3] - 1) < 1e-12);
    EXPECT_ERR(ldf_mesh_lgabof(m, custom, points, 3, &lp, bags), LDF_ERR_INVALID_ARG, "custom");

    /* Refused parameters and input. */
    EXPECT_ERR(ldf_codebook_train(meshes, 1, &cp, NULL), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_codebook_train(NULL, 1, &cp, &back), LDF_ERR_NULL, "meshes");
    EXPECT_ERR(ldf_codebook_train(meshes, 0, &cp, &back), LDF_ERR_INVALID_ARG, "no training");
    cp.progress = NULL;
    cp.n_words = 1;
    EXPECT_ERR(ldf_codebook_train(meshes, 1, &cp, &back), LDF_ERR_INVALID_ARG, "2 words");
    cp.n_words = K;
    cp.descriptor = 9;
    EXPECT_ERR(ldf_codebook_train(meshes, 1, &cp, &back), LDF_ERR_INVALID_ARG, "descriptor");
    cp.descriptor = LDF_DESCRIPTOR_SIHKS_AGD;
    cp.method = 7;
    EXPECT_ERR(ldf_codebook_train(meshes, 1, &cp, &back), LDF_ERR_INVALID_ARG, "method");
    cp.method = LDF_CLUSTER_IMWK;
    cp.k_bof = -1;
    EXPECT_ERR(ldf_codebook_train(meshes, 1, &cp, &back), LDF_ERR_INVALID_ARG, "k_BoF");
    EXPECT_ERR(ldf_codebook_train_descriptors(blocks, rows, 1, 0, NULL, &back), LDF_ERR_INVALID_ARG, "dim");
    lp.weighting = 5;
    EXPECT_ERR(ldf_mesh_lgabof(m, cb, points, 3, &lp, bags), LDF_ERR_INVALID_ARG, "weighting");
    lp.weighting = LDF_BOF_AREA;
    lp.radius = 0;
    EXPECT_ERR(ldf_mesh_lgabof(m, cb, points, 3, &lp, bags), LDF_ERR_INVALID_ARG, "radius");
    lp.radius = 0.08;
    EXPECT_ERR(ldf_mesh_lgabof(m, cb, &far_point, 1, &lp, bags), LDF_ERR_INVALID_ARG, "feature point");
    EXPECT_ERR(ldf_mesh_lgabof(m, cb, points, 0, &lp, bags), LDF_ERR_INVALID_ARG, "no points");
    EXPECT_ERR(ldf_mesh_lgabof(m, NULL, points, 3, &lp, bags), LDF_ERR_NULL, "codebook");
    EXPECT_ERR(ldf_mesh_lgabof(m, cb, points, 3, &lp, NULL), LDF_ERR_NULL, "out");

    /* Refused files: missing, a mesh file, a truncated codebook. */
    snprintf(junk, sizeof junk, "%s/none.safetensors", dir);
    EXPECT_ERR(ldf_codebook_load(junk, &back), LDF_ERR_IO, "cannot read");
    CHECK(write_file(dir, "mesh.safetensors", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", junk, sizeof junk));
    EXPECT_ERR(ldf_codebook_load(junk, &back), LDF_ERR_FORMAT, "safetensors");
    {
        FILE *f = fopen(path, "rb");
        char buf[4096];
        size_t len = f ? fread(buf, 1, sizeof buf, f) : 0;
        if (f) fclose(f);
        f = fopen(junk, "wb");
        if (f) { fwrite(buf, 1, len / 2, f); fclose(f); }
        EXPECT_ERR(ldf_codebook_load(junk, &back), LDF_ERR_FORMAT, "codebook");
    }
    EXPECT_ERR(ldf_codebook_load(NULL, &back), LDF_ERR_NULL, "path");
    EXPECT_ERR(ldf_codebook_save(NULL, path), LDF_ERR_NULL, "codebook");
    CHECK(ldf_codebook_size(NULL) == 0 && ldf_codebook_bof_len(NULL) == 0 && ldf_codebook_descriptor(NULL) == -1);

    ldf_codebook_free(back);
    ldf_codebook_free(custom);
    ldf_codebook_free(cb);
    ldf_codebook_free(NULL);
    ldf_mesh_free(m);
}

/* The mesh as libldf keeps it, read back: positions in the caller's numbering (NaN for a
 * left-out vertex) and the kept triangles in the caller's numbering. */
static void test_mesh_arrays(void) {
    /* Vertex 0 is unreferenced; triangle (1, 1, 2) repeats an index; (1, 2, 3) and (1, 3, 4)
     * stay. */
    static const double xyz[] = {9, 9, 9, 0, 0, 0, 1, 0, 0, 0, 1, 0, -1, 0, 0};
    static const uint32_t tri[] = {1, 1, 2, 1, 2, 3, 1, 3, 4};
    LdfMesh *m = NULL;
    LdfMeshReport r;
    double pos[15];
    uint32_t kept[6];
    int i;
    CHECK(ldf_mesh_new(xyz, 5, tri, 3, &m) == LDF_OK);
    CHECK(ldf_mesh_report(m, &r, sizeof r) == LDF_OK && r.triangles == 2);
    CHECK(ldf_mesh_positions(m, pos, 15) == LDF_OK);
    for (i = 0; i < 3; ++i) CHECK(isnan(pos[i]));
    for (i = 3; i < 15; ++i) CHECK(pos[i] == xyz[i]);
    CHECK(ldf_mesh_kept_triangles(m, kept, 6) == LDF_OK);
    for (i = 0; i < 6; ++i) CHECK(kept[i] == tri[3 + i]);
    EXPECT_ERR(ldf_mesh_positions(m, pos, 14), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_mesh_kept_triangles(m, kept, 5), LDF_ERR_BUFFER_TOO_SMALL, "needed");
    EXPECT_ERR(ldf_mesh_positions(NULL, pos, 15), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_positions(m, NULL, 15), LDF_ERR_NULL, "out");
    EXPECT_ERR(ldf_mesh_kept_triangles(NULL, kept, 6), LDF_ERR_NULL, "mesh");
    EXPECT_ERR(ldf_mesh_kept_triangles(m, NULL, 6), LDF_ERR_NULL, "out");
    ldf_mesh_free(m);
}

int main(int argc, char **argv) {
    const char *dir = argc > 1 ? argv[1] : ".";
    test_version();
    test_last_error_copy_out();
    test_octahedron();
    test_refused_inputs();
    test_cleaning();
    test_mesh_arrays();
    test_files(dir);
    test_threads();
    test_spectrum();
    test_signatures();
    test_geodesics();
    test_codebook(dir);
    test_dbn(dir);
    test_model(dir);
    test_tuning(dir);
    printf("libldf %s C smoke test: %d checks, %d failed\n", ldf_version_string(), checks, failures);
    return failures == 0 ? 0 : 1;
}
