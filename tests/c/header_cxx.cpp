// The header must compile as C++ (inside extern "C") and tolerate double inclusion.
#include "ldf.h"
#include "ldf.h"

#include <cstdio>
#include <type_traits>

static_assert(std::is_same<LdfStatus, int32_t>::value, "LdfStatus is int32_t");
static_assert(LDF_OK == 0, "LDF_OK is 0");
static_assert(sizeof(LdfMeshReport) % 8 == 0, "report is a whole number of u64");

int main() {
    const double xyz[] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
    const uint32_t tri[] = {0, 1, 2};
    LdfMesh *mesh = nullptr;
    if (ldf_version() != LDF_VERSION_NUMBER) return 1;
    if (ldf_mesh_new(xyz, 3, tri, 1, &mesh) != LDF_OK) return 2;
    LdfMeshReport report{};
    if (ldf_mesh_report(mesh, &report, sizeof report) != LDF_OK || report.triangles != 1) return 3;
    ldf_mesh_free(mesh);
    std::printf("C++ header check: ok\n");
    return 0;
}
