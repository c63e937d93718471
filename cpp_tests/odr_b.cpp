// Translation unit B of test_version (see odr_a.cpp).
#include <ldf.h>

#include <cstdint>

#include <ldf.h>

uint32_t odr_b_abi() { return ldf_abi_version(); }

size_t odr_b_report_size() { return sizeof(LdfMeshReport); }

const char* odr_b_status_name(LdfStatus s) { return ldf_status_name(s); }
