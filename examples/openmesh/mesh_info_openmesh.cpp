// Loads a mesh with OpenMesh, hands it to libldf and prints the cleaning report and a
// summary of the Laplace-Beltrami operators (stiffness L, lumped mass M).
//
//   mesh_info_openmesh mesh.{off,ply,obj,stl,om}
//
// The pattern to copy: OpenMesh points and faces -> two flat, row-major arrays ->
// ldf_mesh_new; results come back in OpenMesh's vertex numbering (vh.idx()).
#include <OpenMesh/Core/IO/MeshIO.hh>  // before the mesh headers, to register the readers
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <ldf.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

// Double-precision points (OpenMesh's default is float; ldf_mesh_new_f32 takes those).
struct Traits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
};
using Mesh = OpenMesh::TriMesh_ArrayKernelT<Traits>;

// Turns a failed status into an exception carrying libldf's message.
static void check(LdfStatus status, const char* call) {
  if (status == LDF_OK) return;
  std::string msg(ldf_last_error(nullptr, 0), '\0');  // size query, NUL included
  ldf_last_error(&msg[0], msg.size());
  msg.pop_back();
  throw std::runtime_error(std::string(call) + ": " + ldf_status_name(status) + ": " + msg);
}
#define LDF_CHECK(call) check((call), #call)

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s MESH_FILE\n", argv[0]);
    return 2;
  }
  Mesh om;
  if (!OpenMesh::IO::read_mesh(om, argv[1])) {
    std::fprintf(stderr, "OpenMesh could not read %s\n", argv[1]);
    return 1;
  }

  // OpenMesh -> flat arrays: x0 y0 z0 x1 ..., and three 0-based indices per triangle.
  std::vector<double> xyz;
  std::vector<uint32_t> tri;
  for (auto vh : om.vertices()) {
    const auto& p = om.point(vh);
    xyz.insert(xyz.end(), {p[0], p[1], p[2]});
  }
  for (auto fh : om.faces())
    for (auto vh : om.fv_range(fh)) tri.push_back(static_cast<uint32_t>(vh.idx()));

  try {
    LdfMesh* raw = nullptr;
    LDF_CHECK(ldf_mesh_new(xyz.data(), om.n_vertices(), tri.data(), om.n_faces(), &raw));
    std::unique_ptr<LdfMesh, decltype(&ldf_mesh_free)> mesh(raw, &ldf_mesh_free);  // frees on every path

    LdfMeshReport r{};
    LDF_CHECK(ldf_mesh_report(mesh.get(), &r, sizeof r));
    std::printf("%s: OpenMesh %zu vertices, %zu faces\n", argv[1], om.n_vertices(), om.n_faces());
    std::printf("kept %llu vertices, %llu triangles, %llu edges; %llu component(s)\n",
                (unsigned long long)r.vertices, (unsigned long long)r.triangles, (unsigned long long)r.edges,
                (unsigned long long)r.components);
    std::printf("dropped: %llu degenerate, %llu duplicate triangles, %llu unreferenced vertices, "
                "%llu vertices / %llu triangles in smaller components\n",
                (unsigned long long)(r.repeated_index_triangles + r.zero_area_triangles),
                (unsigned long long)r.duplicate_triangles, (unsigned long long)r.unreferenced_vertices,
                (unsigned long long)r.dropped_component_vertices, (unsigned long long)r.dropped_component_triangles);
    std::printf("boundary: %llu edges in %llu loop(s); non-manifold: %llu edges, %llu vertices; chi = %lld\n",
                (unsigned long long)r.boundary_edges, (unsigned long long)r.boundary_loops,
                (unsigned long long)r.nonmanifold_edges, (unsigned long long)r.nonmanifold_vertices,
                (long long)r.euler_characteristic);

    // The operators, as plain arrays: L in CSR form, M as its diagonal.
    const size_t n = ldf_mesh_vertex_count(mesh.get());
    size_t nnz = 0;
    LDF_CHECK(ldf_mesh_stiffness_nnz(mesh.get(), &nnz));
    std::vector<size_t> row_ptr(n + 1);
    std::vector<uint32_t> col(nnz);
    std::vector<double> val(nnz), mass(n);
    LDF_CHECK(ldf_mesh_stiffness_csr(mesh.get(), row_ptr.data(), row_ptr.size(), col.data(), val.data(), nnz));
    LDF_CHECK(ldf_mesh_mass(mesh.get(), mass.data(), mass.size()));
    double area = 0;
    LDF_CHECK(ldf_mesh_area(mesh.get(), &area));

    double diag_min = INFINITY, diag_max = -INFINITY, off_min = INFINITY, off_max = -INFINITY, m_sum = 0;
    size_t positive_off = 0;  // positive off-diagonals come from obtuse angles
    for (size_t i = 0; i < n; ++i) {
      for (size_t k = row_ptr[i]; k < row_ptr[i + 1]; ++k) {
        if (col[k] == i) {
          diag_min = std::min(diag_min, val[k]);
          diag_max = std::max(diag_max, val[k]);
        } else {
          off_min = std::min(off_min, val[k]);
          off_max = std::max(off_max, val[k]);
          positive_off += val[k] > 0;
        }
      }
      if (!std::isnan(mass[i])) m_sum += mass[i];  // NaN: vertex left out by cleaning
    }
    std::printf("stiffness L: %zu x %zu, %zu entries; diagonal in [%.4g, %.4g], off-diagonal in "
                "[%.4g, %.4g] (%zu positive)\n", n, n, nnz, diag_min, diag_max, off_min, off_max, positive_off);
    std::printf("mass M: sum %.6g, area %.6g\n", m_sum, area);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "libldf: %s\n", e.what());
    return 1;
  }
  return 0;
}
