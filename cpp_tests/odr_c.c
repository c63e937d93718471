/* Translation unit C of test_version: the header compiled as C99 (no C++ features
 * leak into it) and linked with the C++ units. */
#include <ldf.h>
#include <ldf.h>

size_t odr_c_report_size(void) { return sizeof(LdfMeshReport); }

uint32_t odr_c_version_number(void) { return LDF_VERSION_NUMBER; }

int odr_c_make_triangle(void) {
    const double xyz[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint32_t tri[3] = {0, 1, 2};
    LdfMesh *mesh = NULL;
    LdfStatus st = ldf_mesh_new(xyz, 3, tri, 1, &mesh);
    ldf_mesh_free(mesh);
    return st;
}
