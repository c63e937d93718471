// The header's compile-time version against the library's run-time one, and ldf.h
// included by several translation units (C++ and C) linked into one program.
#include <ldf.h>

#include <cstddef>
#include <cstring>
#include <type_traits>

#include "ldf_test.hpp"

uint32_t odr_a_version();
size_t odr_a_report_size();
LdfStatus odr_a_area_of_null();
uint32_t odr_b_abi();
size_t odr_b_report_size();
const char* odr_b_status_name(LdfStatus);
extern "C" {
size_t odr_c_report_size(void);
uint32_t odr_c_version_number(void);
int odr_c_make_triangle(void);
}

static_assert(LDF_VERSION_NUMBER == LDF_VERSION_MAJOR * 10000 + LDF_VERSION_MINOR * 100 + LDF_VERSION_PATCH,
              "LDF_VERSION_NUMBER is major * 10000 + minor * 100 + patch");
static_assert(LDF_ABI_VERSION >= 1, "LDF_ABI_VERSION is a positive integer");
static_assert(LDF_OK == 0 && LDF_ERR_NULL > 0 && LDF_ERR_PANIC > LDF_ERR_NULL, "status codes");
static_assert(std::is_same<LdfStatus, int32_t>::value, "LdfStatus is int32_t");
static_assert(std::is_standard_layout<LdfMeshReport>::value && sizeof(LdfMeshReport) % 8 == 0,
              "LdfMeshReport is a C struct of 8-byte fields");
// Fields may only be added at the end (see ldf.h): the ones this test knows keep their
// offsets, which is what callers built against an older header rely on.
static_assert(offsetof(LdfMeshReport, input_vertices) == 0 && offsetof(LdfMeshReport, triangles) == 3 * 8 &&
                  offsetof(LdfMeshReport, components) == 8 * 8 && offsetof(LdfMeshReport, boundary_loops) == 13 * 8 &&
                  offsetof(LdfMeshReport, euler_characteristic) == 17 * 8 && sizeof(LdfMeshReport) >= 18 * 8,
              "LdfMeshReport layout of ABI 1");

int main() {
  std::printf("header %s (%d, ABI %d), library %s (%u, ABI %u)\n", LDF_VERSION_STRING, LDF_VERSION_NUMBER,
              LDF_ABI_VERSION, ldf_version_string(), ldf_version(), ldf_abi_version());
  CHECK(ldf_version() == static_cast<uint32_t>(LDF_VERSION_NUMBER), "LDF_VERSION_NUMBER == ldf_version()");
  CHECK(ldf_abi_version() == static_cast<uint32_t>(LDF_ABI_VERSION), "LDF_ABI_VERSION == ldf_abi_version()");
  CHECK(std::strcmp(ldf_version_string(), LDF_VERSION_STRING) == 0, "LDF_VERSION_STRING == ldf_version_string()");
#ifdef LDF_EXPECTED_VERSION
  CHECK(std::strcmp(LDF_VERSION_STRING, LDF_EXPECTED_VERSION) == 0,
        "header version == the CMake package version " LDF_EXPECTED_VERSION);
#endif
  CHECK(odr_a_version() == ldf_version() && odr_b_abi() == ldf_abi_version() &&
            odr_c_version_number() == ldf_version(),
        "three translation units see the same library");
  CHECK(odr_a_report_size() == sizeof(LdfMeshReport) && odr_b_report_size() == sizeof(LdfMeshReport) &&
            odr_c_report_size() == sizeof(LdfMeshReport),
        "sizeof(LdfMeshReport) agrees between C++ and C units (" + std::to_string(sizeof(LdfMeshReport)) + ")");
  CHECK(odr_a_area_of_null() == LDF_ERR_NULL, "TU a: ldf_mesh_area(NULL) == LDF_ERR_NULL");
  CHECK(std::strcmp(odr_b_status_name(LDF_ERR_NULL), "LDF_ERR_NULL") == 0, "TU b: status name");
  CHECK(odr_c_make_triangle() == LDF_OK, "C unit: builds and frees a one-triangle mesh");
  return ldft::summary("test_version");
}
