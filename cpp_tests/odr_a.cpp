// Translation unit A of test_version: includes ldf.h twice (the include guard makes the
// second inclusion a no-op) and uses types, macros and functions from it.
#include <ldf.h>
#include <ldf.h>

#include <cstdint>

// Defined identically in odr_b.cpp: the header must not define anything with external
// linkage itself, so linking both TUs must not clash.
uint32_t odr_a_version() { return ldf_version(); }

size_t odr_a_report_size() { return sizeof(LdfMeshReport); }

LdfStatus odr_a_area_of_null() {
  double area = 0;
  return ldf_mesh_area(static_cast<const LdfMesh*>(nullptr), &area);
}
