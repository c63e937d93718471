// Loads a committed mesh file with OpenMesh, hands its arrays to libldf (double and float
// entry points) and checks every result against values computed here.
//
//   test_openmesh_files FILE VERTICES TRIANGLES EULER BOUNDARY_LOOPS COMPONENTS
//
// The expected numbers on the command line are the ones cpp_tests/data/make_data.py
// built the file with; everything else is recomputed from OpenMesh's data.
#include "openmesh_util.hpp"

#include <cstdlib>
#include <cstring>

using namespace ldft;

int main(int argc, char** argv) {
  if (argc != 7) {
    std::fprintf(stderr, "usage: %s FILE V F EULER LOOPS COMPONENTS\n", argv[0]);
    return 2;
  }
  const std::string file = argv[1];
  const size_t want_v = std::strtoul(argv[2], nullptr, 10), want_f = std::strtoul(argv[3], nullptr, 10);
  const long long want_chi = std::strtoll(argv[4], nullptr, 10);
  const size_t want_loops = std::strtoul(argv[5], nullptr, 10), want_comp = std::strtoul(argv[6], nullptr, 10);
  std::printf("%s (libldf %s, ABI %u)\n", file.c_str(), ldf_version_string(), ldf_abi_version());

  OMesh mesh;
  if (!CHECK(load(mesh, data_path(file)), "OpenMesh reads " + file)) return summary(argv[0]);
  CHECK(mesh.n_vertices() == want_v, "OpenMesh: " + std::to_string(mesh.n_vertices()) + " vertices");
  CHECK(mesh.n_faces() == want_f, "OpenMesh: " + std::to_string(mesh.n_faces()) + " triangles");

  const Arrays a = arrays_from(mesh);
  const Reference ref = reference(a);
  CHECK(ref.components == want_comp, "test's union-find: " + std::to_string(ref.components) + " component(s)");
  CHECK(ref.euler() == want_chi, "test's V-E+F of the kept part: " + std::to_string(ref.euler()));
  const OmBoundary omb = boundary_of(mesh, ref.tri_kept);
  CHECK(omb.loops == want_loops, "OpenMesh: " + std::to_string(omb.loops) + " boundary loop(s)");

  MeshPtr m64 = make_mesh(a);
  MeshPtr m32 = make_mesh_f32(a);
  if (!m64 || !m32) return summary(argv[0]);
  CHECK(ldf_mesh_vertex_count(m64.get()) == a.nv(), "ldf_mesh_vertex_count == OpenMesh n_vertices");
  CHECK(ldf_mesh_triangle_count(m64.get()) == a.nt(), "ldf_mesh_triangle_count == OpenMesh n_faces");

  const Results r64 = fetch(m64.get());
  const Results r32 = fetch(m32.get());
  check_common(file + " f64", a, ref, r64);

  // Boundary and manifoldness, against OpenMesh's queries.
  const LdfMeshReport& rep = r64.report;
  CHECK(rep.boundary_edges == omb.boundary_edges,
        "boundary_edges == OpenMesh is_boundary(edge) count " + std::to_string(omb.boundary_edges));
  CHECK(rep.boundary_loops == omb.loops, "boundary_loops == OpenMesh boundary loops " + std::to_string(omb.loops));
  CHECK(rep.nonmanifold_edges == 0, "no non-manifold edge (OpenMesh cannot even hold one)");
  CHECK(rep.nonmanifold_vertices == omb.nonmanifold_vertices, "nonmanifold_vertices == OpenMesh !is_manifold count");
  CHECK(rep.inconsistently_oriented_edges == 0, "consistently oriented (OpenMesh refuses flipped faces)");
  CHECK(rep.repeated_index_triangles == 0 && rep.zero_area_triangles == 0 && rep.duplicate_triangles == 0,
        "no degenerate or duplicate triangle dropped");

  // PSD: a nonconstant function on the kept part has positive energy.
  std::vector<double> x(a.nv(), 0.0), z(a.nv(), 0.0);
  for (size_t v = 0; v < a.nv(); ++v) {
    if (!ref.vert_kept[v]) continue;
    x[v] = std::sin(0.7 * static_cast<double>(v)) + 0.1 * static_cast<double>(v % 5);
    z[v] = a.xyz[3 * v + 2];
  }
  CHECK(r64.quad(x) > 0, "x^T L x > 0 for a nonconstant x (" + num(r64.quad(x)) + ")");
  if (want_loops == 0) CHECK(r64.quad(z) > 0, "closed mesh: z^T L z > 0 (" + num(r64.quad(z)) + ")");
  if (file == "sphere.off") {
    // On the unit sphere, the Dirichlet energy of z is 8 pi / 3 and the area 4 pi.
    CHECK(close(r64.area, 4 * M_PI, 0.02), "unit icosphere area ~ 4 pi (" + num(r64.area) + ")");
    CHECK(close(r64.quad(z), 8 * M_PI / 3, 0.02), "z^T L z ~ 8 pi / 3 (" + num(r64.quad(z)) + ")");
  }

  // Float entry point: exactly the double computations on the widened floats...
  Arrays a32 = a;
  for (double& c : a32.xyz) c = static_cast<double>(static_cast<float>(c));
  check_common(file + " f32", a32, reference(a32), r32);
  // ...and close to the double-precision mesh.
  check_f32_vs_f64(file, r64, r32);

  // Thread count: results are documented as bitwise identical.
  CHECK_OK(ldf_set_num_threads(1));
  CHECK(ldf_num_threads() == 1, "ldf_set_num_threads(1) -> ldf_num_threads() == 1");
  {
    MeshPtr m1 = make_mesh(a);
    if (m1) {
      const Results r1 = fetch(m1.get());
      // (memcmp for M: NaN entries of left-out vertices never compare equal with ==)
      CHECK(r1.values == r64.values && r1.mass.size() == r64.mass.size() &&
                std::memcmp(r1.mass.data(), r64.mass.data(), r1.mass.size() * sizeof(double)) == 0 &&
                r1.area == r64.area &&
                std::memcmp(&r1.report, &r64.report, sizeof r1.report) == 0,
            "1 thread: L, M, area and report bitwise equal to the default pool's");
    }
  }
  CHECK_OK(ldf_set_num_threads(0));

  // libldf's own reader keeps the file's numbering, so it must agree with OpenMesh's
  // arrays element for element (positions within float precision: OpenMesh's OBJ reader
  // parses through float).
  LdfMesh* raw = nullptr;
  CHECK_OK(ldf_mesh_read(data_path(file).c_str(), &raw));
  MeshPtr mf(raw);
  if (mf) {
    const Results rf = fetch(mf.get());
    const LdfMeshReport& q = rf.report;
    CHECK(std::memcmp(&q, &rep, sizeof q) == 0, "ldf_mesh_read report == report of OpenMesh's arrays (all fields)");
    CHECK(rf.vstatus == r64.vstatus && rf.tstatus == r64.tstatus, "ldf_mesh_read status arrays == OpenMesh route");
    CHECK(rf.row_ptr == r64.row_ptr && rf.col_idx == r64.col_idx, "ldf_mesh_read CSR pattern == OpenMesh route");
    CHECK_CLOSE(rf.area, r64.area, 1e-6, "ldf_mesh_read area ~ OpenMesh route");
    double max_abs = 0, worst = 0;
    for (size_t k = 0; k < rf.values.size() && k < r64.values.size(); ++k) {
      max_abs = std::max(max_abs, std::fabs(r64.values[k]));
      worst = std::max(worst, std::fabs(rf.values[k] - r64.values[k]));
    }
    CHECK(worst <= 1e-5 * max_abs, "ldf_mesh_read L ~ OpenMesh route (worst " + num(worst) + ")");
  }

  return summary(argv[0]);
}
