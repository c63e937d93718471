// Error paths of the C API as a C++ caller sees them: each bad call returns the
// documented LDF_ERR_* code, leaves out-parameters alone and sets a non-empty
// ldf_last_error() message for this thread.
#include <cstdio>
#include <cstring>
#include <thread>

#include "ldf_test.hpp"

using namespace ldft;

namespace {

// One expected failure: the status, and a message that is non-empty.
void expect(LdfStatus got, LdfStatus want, const std::string& what) {
  const std::string msg = last_error();
  CHECK(got == want && !msg.empty(), what + " -> " + ldf_status_name(got) + " (want " +
                                         ldf_status_name(want) + "), message: \"" + msg + "\"");
}

LdfMesh* const SENTINEL = reinterpret_cast<LdfMesh*>(static_cast<uintptr_t>(0x5e17));

}  // namespace

int main() {
  std::printf("error paths (libldf %s)\n", ldf_version_string());
  // A unit square made of two triangles.
  const double xyz[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const float xyzf[] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
  const uint32_t tri[] = {0, 1, 2, 0, 2, 3};

  {
    size_t need = ldf_last_error(nullptr, 0);
    std::printf("  (message before any failure: %zu byte(s) needed)\n", need);
    CHECK(need >= 1, "ldf_last_error(NULL, 0) returns the size needed, NUL included");
  }

  LdfMesh* out = SENTINEL;
  expect(ldf_mesh_new(nullptr, 4, tri, 2, &out), LDF_ERR_NULL, "ldf_mesh_new(xyz = NULL)");
  expect(ldf_mesh_new(xyz, 4, nullptr, 2, &out), LDF_ERR_NULL, "ldf_mesh_new(triangles = NULL)");
  expect(ldf_mesh_new(xyz, 4, tri, 2, nullptr), LDF_ERR_NULL, "ldf_mesh_new(out = NULL)");
  expect(ldf_mesh_new_f32(nullptr, 4, tri, 2, &out), LDF_ERR_NULL, "ldf_mesh_new_f32(xyz = NULL)");
  CHECK(out == SENTINEL, "*out untouched by the failed calls");

  const uint32_t bad_tri[] = {0, 1, 2, 0, 2, 4};  // 4 == n_vertices
  expect(ldf_mesh_new(xyz, 4, bad_tri, 2, &out), LDF_ERR_INVALID_MESH, "index 4 with 4 vertices");
  expect(ldf_mesh_new_f32(xyzf, 4, bad_tri, 2, &out), LDF_ERR_INVALID_MESH, "f32: index 4 with 4 vertices");
  const uint32_t huge_tri[] = {0, 1, 0xffffffffu};
  expect(ldf_mesh_new(xyz, 4, huge_tri, 1, &out), LDF_ERR_INVALID_MESH, "index UINT32_MAX");

  double nan_xyz[12];
  std::memcpy(nan_xyz, xyz, sizeof xyz);
  nan_xyz[7] = std::nan("");
  expect(ldf_mesh_new(nan_xyz, 4, tri, 2, &out), LDF_ERR_INVALID_MESH, "NaN coordinate");
  nan_xyz[7] = INFINITY;
  expect(ldf_mesh_new(nan_xyz, 4, tri, 2, &out), LDF_ERR_INVALID_MESH, "infinite coordinate");
  float nan_xyzf[12];
  std::memcpy(nan_xyzf, xyzf, sizeof xyzf);
  nan_xyzf[0] = std::nanf("");
  expect(ldf_mesh_new_f32(nan_xyzf, 4, tri, 2, &out), LDF_ERR_INVALID_MESH, "f32: NaN coordinate");

  expect(ldf_mesh_new(xyz, 0, tri, 2, &out), LDF_ERR_INVALID_MESH, "zero vertices");
  expect(ldf_mesh_new(xyz, 4, tri, 0, &out), LDF_ERR_INVALID_MESH, "zero triangles");
  expect(ldf_mesh_new(xyz, SIZE_MAX / 2, tri, 2, &out), LDF_ERR_TOO_LARGE, "n_vertices * 3 overflows");
  CHECK(out == SENTINEL, "*out still untouched");

  expect(ldf_mesh_read(nullptr, &out), LDF_ERR_NULL, "ldf_mesh_read(path = NULL)");
  expect(ldf_mesh_read("/nonexistent/dir/mesh.off", &out), LDF_ERR_IO, "ldf_mesh_read(missing file)");
  {  // Files written here (ctest runs in the build directory).
    auto write = [](const char* path, const char* text) {
      FILE* f = std::fopen(path, "wb");
      if (f) {
        std::fputs(text, f);
        std::fclose(f);
      }
      return f != nullptr;
    };
    CHECK(write("ldf_err_truncated.off", "OFF\n4 2 0\n0 0 0\n1 0 0\n"), "wrote ldf_err_truncated.off");
    expect(ldf_mesh_read("ldf_err_truncated.off", &out), LDF_ERR_FORMAT, "ldf_mesh_read(truncated OFF)");
    CHECK(write("ldf_err_nan.off", "OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n"), "wrote ldf_err_nan.off");
    expect(ldf_mesh_read("ldf_err_nan.off", &out), LDF_ERR_INVALID_MESH, "ldf_mesh_read(OFF with a NaN coordinate)");
    CHECK(write("ldf_err_index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n"), "wrote ldf_err_index.obj");
    LdfStatus st = ldf_mesh_read("ldf_err_index.obj", &out);
    const std::string msg = last_error();
    CHECK((st == LDF_ERR_FORMAT || st == LDF_ERR_INVALID_MESH) && !msg.empty(),
          std::string("ldf_mesh_read(OBJ face index past the vertices) -> ") + ldf_status_name(st) + ": \"" + msg + "\"");
    CHECK(write("ldf_err_mesh.txt", "hello\n"), "wrote ldf_err_mesh.txt");
    expect(ldf_mesh_read("ldf_err_mesh.txt", &out), LDF_ERR_INVALID_ARG, "ldf_mesh_read(unknown extension .txt)");
    for (const char* p : {"ldf_err_truncated.off", "ldf_err_nan.off", "ldf_err_index.obj", "ldf_err_mesh.txt"}) std::remove(p);
  }

  // Calls on a live mesh with bad arguments.
  LdfMesh* m = nullptr;
  CHECK_OK(ldf_mesh_new(xyz, 4, tri, 2, &m));
  MeshPtr hold(m);
  double d = -1;
  expect(ldf_mesh_area(nullptr, &d), LDF_ERR_NULL, "ldf_mesh_area(mesh = NULL)");
  expect(ldf_mesh_area(m, nullptr), LDF_ERR_NULL, "ldf_mesh_area(out = NULL)");
  CHECK(d == -1, "out-parameter untouched on failure");
  double lo[3], hi[3];
  expect(ldf_mesh_bounding_box(m, lo, nullptr), LDF_ERR_NULL, "ldf_mesh_bounding_box(max = NULL)");
  expect(ldf_mesh_bounding_box(m, nullptr, hi), LDF_ERR_NULL, "ldf_mesh_bounding_box(min = NULL)");

  LdfMeshReport rep{};
  expect(ldf_mesh_report(m, nullptr, sizeof rep), LDF_ERR_NULL, "ldf_mesh_report(out = NULL)");
  expect(ldf_mesh_report(m, &rep, 0), LDF_ERR_INVALID_ARG, "ldf_mesh_report(size 0)");
  expect(ldf_mesh_report(m, &rep, 12), LDF_ERR_INVALID_ARG, "ldf_mesh_report(size 12, not a multiple of 8)");
  {  // A caller built against an older, smaller struct: only the first fields are written.
    uint64_t old[3] = {0, 0, 0xdeadbeef};
    CHECK_OK(ldf_mesh_report(m, reinterpret_cast<LdfMeshReport*>(old), 16));
    CHECK(old[0] == 4 && old[1] == 2 && old[2] == 0xdeadbeef, "report_size 16 writes exactly the first two fields");
  }

  uint8_t st[4];
  expect(ldf_mesh_vertex_status(m, st, 3), LDF_ERR_BUFFER_TOO_SMALL, "vertex status into 3 bytes for 4 vertices");
  expect(ldf_mesh_triangle_status(m, st, 1), LDF_ERR_BUFFER_TOO_SMALL, "triangle status into 1 byte for 2 triangles");
  double buf[4];
  expect(ldf_mesh_triangle_areas(m, buf, 1), LDF_ERR_BUFFER_TOO_SMALL, "triangle areas into 1 double");
  expect(ldf_mesh_mass(m, buf, 3), LDF_ERR_BUFFER_TOO_SMALL, "mass into 3 doubles for 4 vertices");
  size_t nnz = 0;
  CHECK_OK(ldf_mesh_stiffness_nnz(m, &nnz));
  CHECK(nnz == 4 + 2 * 5, "square: nnz == 4 + 2 * 5 edges");
  std::vector<size_t> rp(5);
  std::vector<uint32_t> ci(nnz);
  std::vector<double> vals(nnz, 7.0);
  expect(ldf_mesh_stiffness_csr(m, rp.data(), rp.size(), ci.data(), vals.data(), nnz - 1), LDF_ERR_BUFFER_TOO_SMALL,
         "stiffness CSR with capacity nnz - 1");
  expect(ldf_mesh_stiffness_csr(m, rp.data(), rp.size() - 1, ci.data(), vals.data(), nnz), LDF_ERR_BUFFER_TOO_SMALL,
         "stiffness CSR with row_ptr capacity n");
  CHECK(std::all_of(vals.begin(), vals.end(), [](double v) { return v == 7.0; }),
        "a too-small CSR buffer is left unwritten");
  expect(ldf_mesh_stiffness_csr(m, nullptr, rp.size(), ci.data(), vals.data(), nnz), LDF_ERR_NULL, "stiffness CSR row_ptr = NULL");
  expect(ldf_mesh_stiffness_nnz(nullptr, &nnz), LDF_ERR_NULL, "ldf_mesh_stiffness_nnz(NULL)");

  // The message buffer protocol: size query, truncation, NUL termination.
  ldf_mesh_area(nullptr, &d);
  const size_t need = ldf_last_error(nullptr, 0);
  std::vector<char> small(5, 'x');
  const size_t ret = ldf_last_error(small.data(), small.size());
  CHECK(ret == need && need > 5, "truncated copy returns the full size needed (" + std::to_string(need) + ")");
  CHECK(small[4] == '\0' && std::strlen(small.data()) == 4, "truncated copy is NUL-terminated");
  std::vector<char> full(need);
  ldf_last_error(full.data(), full.size());
  CHECK(std::strlen(full.data()) + 1 == need, "full copy: strlen + 1 == size needed");
  CHECK_OK(ldf_mesh_area(m, &d));
  CHECK(last_error() == std::string(full.data()), "a successful call leaves the message as it was");

  // Messages are per thread.
  std::string other;
  std::thread([&] { other = last_error(); }).join();
  CHECK(other.empty(), "a new thread sees an empty message (\"" + other + "\")");

  expect(ldf_set_num_threads(100000), LDF_ERR_INVALID_ARG, "ldf_set_num_threads(100000)");

  // Status names and no-ops.
  CHECK(std::string(ldf_status_name(LDF_OK)) == "LDF_OK", "ldf_status_name(LDF_OK)");
  CHECK(std::string(ldf_status_name(LDF_ERR_INVALID_MESH)) == "LDF_ERR_INVALID_MESH", "ldf_status_name(INVALID_MESH)");
  CHECK(std::string(ldf_status_name(12345)) == "LDF_ERR_UNKNOWN", "ldf_status_name(unknown)");
  ldf_mesh_free(nullptr);
  CHECK(ldf_mesh_vertex_count(nullptr) == 0 && ldf_mesh_triangle_count(nullptr) == 0, "counts of NULL are 0, free(NULL) no-op");

  return summary("test_errors");
}
