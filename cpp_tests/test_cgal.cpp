// CGAL Surface_mesh -> libldf: counts, area against CGAL::Polygon_mesh_processing::area,
// boundary facts against CGAL's border queries, components against PMP's.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/IO/polygon_mesh_io.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/version_macros.h>

#include "ldf_test.hpp"

using namespace ldft;
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using SM = CGAL::Surface_mesh<K::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;

namespace {

// Arrays in the Surface_mesh's vertex index order (the file's, for a fresh read).
Arrays arrays_from(const SM& sm) {
  Arrays a;
  for (auto v : sm.vertices()) {
    const auto& p = sm.point(v);
    a.xyz.insert(a.xyz.end(), {CGAL::to_double(p.x()), CGAL::to_double(p.y()), CGAL::to_double(p.z())});
  }
  for (auto f : sm.faces())
    for (auto v : CGAL::vertices_around_face(sm.halfedge(f), sm)) a.tri.push_back(static_cast<uint32_t>(v.idx()));
  return a;
}

void run(const std::string& file, size_t want_loops, size_t want_components) {
  std::printf("%s\n", file.c_str());
  SM sm;
  if (!CHECK(CGAL::IO::read_polygon_mesh(std::string(LDF_TEST_DATA_DIR) + "/" + file, sm),
             "CGAL::IO::read_polygon_mesh reads " + file))
    return;
  CHECK(CGAL::is_triangle_mesh(sm), file + ": CGAL::is_triangle_mesh");
  const Arrays a = arrays_from(sm);
  MeshPtr m = make_mesh(a);
  if (!m) return;
  const Results r = fetch(m.get());
  const LdfMeshReport& rep = r.report;

  CHECK(rep.input_vertices == sm.number_of_vertices(), file + ": input_vertices == CGAL number_of_vertices " +
                                                          std::to_string(sm.number_of_vertices()));
  CHECK(rep.input_triangles == sm.number_of_faces(), file + ": input_triangles == CGAL number_of_faces " +
                                                         std::to_string(sm.number_of_faces()));

  // Components, by CGAL.
  auto fcc = sm.add_property_map<SM::Face_index, std::size_t>("f:cc", 0).first;
  const std::size_t ncc = PMP::connected_components(sm, fcc);
  CHECK(ncc == want_components && rep.components == ncc,
        file + ": components == PMP::connected_components " + std::to_string(ncc));

  if (ncc == 1) {
    // Everything is kept (apart from isolated vertices): the areas must agree.
    const double cgal_area = CGAL::to_double(PMP::area(sm));
    CHECK_CLOSE(r.area, cgal_area, 1e-12, file + ": ldf_mesh_area == PMP::area");
    size_t isolated = 0;
    for (auto v : sm.vertices())
      if (sm.is_isolated(v)) ++isolated;
    CHECK(rep.unreferenced_vertices == isolated, file + ": unreferenced == CGAL isolated vertices " + std::to_string(isolated));
    CHECK(rep.vertices + isolated == sm.number_of_vertices() && rep.triangles == sm.number_of_faces(),
          file + ": working mesh == the Surface_mesh");
    CHECK(rep.edges == sm.number_of_edges(), file + ": edges == CGAL number_of_edges " + std::to_string(sm.number_of_edges()));

    // Boundary: border halfedges and cycles, by CGAL.
    std::vector<SM::Halfedge_index> border, cycles;
    PMP::border_halfedges(faces(sm), sm, std::back_inserter(border));
    PMP::extract_boundary_cycles(sm, std::back_inserter(cycles));
    CHECK(rep.boundary_edges == border.size(), file + ": boundary_edges == PMP::border_halfedges " + std::to_string(border.size()));
    CHECK(rep.boundary_loops == cycles.size() && cycles.size() == want_loops,
          file + ": boundary_loops == PMP::extract_boundary_cycles " + std::to_string(cycles.size()));
    CHECK(CGAL::is_closed(sm) == (rep.boundary_edges == 0), file + ": CGAL::is_closed agrees");
    const long long chi = static_cast<long long>(sm.number_of_vertices() - isolated) -
                          static_cast<long long>(sm.number_of_edges()) + static_cast<long long>(sm.number_of_faces());
    CHECK(rep.euler_characteristic == chi, file + ": euler == CGAL V - E + F = " + std::to_string(chi));
  } else {
    // Only the largest component (by area) is kept: compare with CGAL's area of it.
    std::vector<double> comp_area(ncc, 0.0);
    for (auto f : sm.faces()) comp_area[fcc[f]] += CGAL::to_double(PMP::face_area(f, sm));
    const std::size_t best = static_cast<std::size_t>(std::max_element(comp_area.begin(), comp_area.end()) - comp_area.begin());
    CHECK_CLOSE(r.area, comp_area[best], 1e-12, file + ": area == PMP::face_area summed over the largest component");
    size_t kept_faces = 0;
    for (auto f : sm.faces()) kept_faces += fcc[f] == best;
    CHECK(rep.triangles == kept_faces, file + ": kept triangles == faces of CGAL's largest component");
    bool ts = true;
    for (auto f : sm.faces())
      ts = ts && r.tstatus[f.idx()] == (fcc[f] == best ? LDF_TRIANGLE_KEPT : LDF_TRIANGLE_OTHER_COMPONENT);
    CHECK(ts, file + ": triangle status == (CGAL component == largest)");
  }
  check_common(file + " (CGAL)", a, reference(a), r);
}

}  // namespace

int main() {
  std::printf("CGAL %s Surface_mesh through libldf %s\n", CGAL_VERSION_STR, ldf_version_string());
  run("sphere.off", 0, 1);
  run("grid_hole.obj", 2, 1);
  run("two_pieces.off", 0, 2);
  run("torus.ply", 0, 1);
  return summary("test_cgal");
}
