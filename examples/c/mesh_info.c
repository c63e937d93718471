/*
 * mesh_info: what libldf makes of a triangle mesh -- the cleaning report, the area, the
 * size of the stiffness matrix L and the mass matrix M. Every call's status is checked.
 *
 *   mesh_info [mesh.off | mesh.ply | mesh.obj]   (no argument: a cube built in memory)
 *
 * Build with CMake (see CMakeLists.txt: find_package(ldf) + ldf::ldf), or with
 * pkg-config (see Makefile):
 *   cc -std=c99 mesh_info.c $(pkg-config --cflags --libs ldf) -o mesh_info
 */
#include <inttypes.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <ldf.h>

/* Prints which call failed, the status name and libldf's message for this thread. */
static int report_failure(const char *call, LdfStatus status) {
    char msg[512];
    size_t needed = ldf_last_error(msg, sizeof msg); /* truncates safely; returns the size needed */
    fprintf(stderr, "mesh_info: %s failed: %s: %s%s\n", call, ldf_status_name(status), msg,
            needed > sizeof msg ? "..." : "");
    return 1;
}

/* Runs a libldf call; on failure reports it and jumps to the cleanup. */
#define TRY(call)                                                   \
    do {                                                            \
        LdfStatus status_ = (call);                                 \
        if (status_ != LDF_OK) {                                    \
            exit_code = report_failure(#call, status_);             \
            goto cleanup;                                           \
        }                                                           \
    } while (0)

/* A unit cube (8 corners, 12 triangles, outward normals) plus one stray vertex that no
 * triangle uses and one degenerate triangle (0, 0, 1): cleaning drops both. */
static const double cube_xyz[] = {
    0, 0, 0,  1, 0, 0,  1, 1, 0,  0, 1, 0,  /* bottom */
    0, 0, 1,  1, 0, 1,  1, 1, 1,  0, 1, 1,  /* top */
    5, 5, 5,                                /* stray */
};
static const uint32_t cube_tri[] = {
    0, 2, 1,  0, 3, 2,  4, 5, 6,  4, 6, 7,  0, 1, 5,  0, 5, 4,
    1, 2, 6,  1, 6, 5,  2, 3, 7,  2, 7, 6,  3, 0, 4,  3, 4, 7,
    0, 0, 1, /* degenerate */
};

int main(int argc, char **argv) {
    int exit_code = 0;
    LdfMesh *mesh = NULL;
    double *mass = NULL;
    LdfMeshReport rep = {0};
    double area = 0, lo[3], hi[3], mass_sum = 0;
    size_t nnz = 0, n, v;

    /* The header you compiled against must match the library you run with. */
    if (ldf_abi_version() != LDF_ABI_VERSION) {
        fprintf(stderr, "mesh_info: built for libldf ABI %d, running with ABI %" PRIu32 "\n",
                LDF_ABI_VERSION, ldf_abi_version());
        return 1;
    }
    printf("libldf %s\n", ldf_version_string());

    if (argc > 1) {
        TRY(ldf_mesh_read(argv[1], &mesh));
        printf("mesh: %s\n", argv[1]);
    } else {
        TRY(ldf_mesh_new(cube_xyz, sizeof cube_xyz / sizeof cube_xyz[0] / 3, cube_tri,
                         sizeof cube_tri / sizeof cube_tri[0] / 3, &mesh));
        printf("mesh: unit cube built in memory (plus a stray vertex and a degenerate triangle)\n");
    }

    /* Pass sizeof: a library of another version writes only the fields both know. */
    TRY(ldf_mesh_report(mesh, &rep, sizeof rep));
    printf("input:      %" PRIu64 " vertices, %" PRIu64 " triangles\n", rep.input_vertices, rep.input_triangles);
    printf("kept:       %" PRIu64 " vertices, %" PRIu64 " triangles, %" PRIu64 " edges\n", rep.vertices,
           rep.triangles, rep.edges);
    printf("dropped:    %" PRIu64 " repeated-index, %" PRIu64 " zero-area, %" PRIu64 " duplicate triangles; "
           "%" PRIu64 " unreferenced vertices\n",
           rep.repeated_index_triangles, rep.zero_area_triangles, rep.duplicate_triangles,
           rep.unreferenced_vertices);
    printf("components: %" PRIu64 " (kept the largest; dropped %" PRIu64 " vertices, %" PRIu64 " triangles)\n",
           rep.components, rep.dropped_component_vertices, rep.dropped_component_triangles);
    printf("topology:   %" PRIu64 " boundary edges in %" PRIu64 " loops, %" PRIu64 " non-manifold edges, "
           "%" PRIu64 " non-manifold vertices, %" PRIu64 " flipped edges, Euler characteristic %" PRId64 "\n",
           rep.boundary_edges, rep.boundary_loops, rep.nonmanifold_edges, rep.nonmanifold_vertices,
           rep.inconsistently_oriented_edges, rep.euler_characteristic);

    TRY(ldf_mesh_area(mesh, &area));
    TRY(ldf_mesh_bounding_box(mesh, lo, hi));
    printf("area:       %.6g\n", area);
    printf("bbox:       [%g, %g, %g] - [%g, %g, %g]\n", lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]);

    /* L is n x n in the caller's numbering (n = input vertices); nnz sizes its arrays. */
    TRY(ldf_mesh_stiffness_nnz(mesh, &nnz));
    n = ldf_mesh_vertex_count(mesh);
    printf("stiffness:  %zu x %zu, %zu stored entries\n", n, n, nnz);

    /* Per-vertex outputs have one entry per input vertex; left-out vertices get NaN. */
    mass = malloc(n * sizeof *mass);
    if (!mass) {
        fprintf(stderr, "mesh_info: out of memory\n");
        exit_code = 1;
        goto cleanup;
    }
    TRY(ldf_mesh_mass(mesh, mass, n));
    for (v = 0; v < n; ++v)
        if (!isnan(mass[v])) mass_sum += mass[v];
    printf("mass:       sum %.6g (equals the area)\n", mass_sum);

cleanup:
    free(mass);
    ldf_mesh_free(mesh); /* NULL is fine */
    return exit_code;
}
