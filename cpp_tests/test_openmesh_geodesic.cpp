// Geodesics of OpenMesh-loaded files through the C API: on sphere.off (unit icosphere)
// heat and fast-marching distances against great-circle distances computed here from
// OpenMesh's points, the diameter against pi, farthest point samples (distinct,
// deterministic, spread), and the AGD (constant 1 on a sphere); on two_pieces.off, NaN
// on the dropped component and a refused source there.
#include "openmesh_util.hpp"

using namespace ldft;

namespace {

double great_circle(const OMesh::Point& a, const OMesh::Point& b) {
  const double dot = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) / (a.norm() * b.norm());
  return std::acos(std::max(-1.0, std::min(1.0, dot)));
}

void sphere() {
  std::printf("sphere.off\n");
  OMesh om;
  if (!CHECK(load(om, data_path("sphere.off")), "OpenMesh reads sphere.off")) return;
  const Arrays a = arrays_from(om);
  MeshPtr m = make_mesh(a);
  if (!m) return;
  const size_t n = a.nv();
  const uint32_t source = 0;
  const OMesh::Point ps = om.point(OMesh::VertexHandle(0));
  std::vector<double> heat(n), fmm(n);
  CHECK_OK(ldf_mesh_geodesic(m.get(), &source, 1, heat.data()));
  CHECK_OK(ldf_mesh_geodesic_local(m.get(), &source, 1, INFINITY, fmm.data()));
  double err_heat = 0.0, err_fmm = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double exact = great_circle(ps, om.point(OMesh::VertexHandle(static_cast<int>(i))));
    err_heat = std::max(err_heat, std::fabs(heat[i] - exact));
    err_fmm = std::max(err_fmm, std::fabs(fmm[i] - exact));
  }
  CHECK(heat[source] == 0.0 && fmm[source] == 0.0, "zero at the source");
  CHECK(err_heat < 0.08, "heat method within 0.08 of great-circle distance: " + num(err_heat));
  CHECK(err_fmm < 0.08, "fast marching within 0.08 of great-circle distance: " + num(err_fmm));

  double diameter = 0.0;
  CHECK_OK(ldf_mesh_geodesic_diameter(m.get(), nullptr, &diameter));
  CHECK_CLOSE(diameter, M_PI, 0.03, "diameter ~ pi");

  std::vector<uint32_t> s1(50), s2(50);
  CHECK_OK(ldf_mesh_fps(m.get(), 50, 3, s1.data()));
  CHECK_OK(ldf_mesh_fps(m.get(), 50, 3, s2.data()));
  CHECK(s1 == s2, "FPS deterministic for a seed");
  CHECK(std::set<uint32_t>(s1.begin(), s1.end()).size() == 50, "no repeated sample");
  double closest = 10.0;
  for (size_t i = 0; i < s1.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      closest = std::min(closest, great_circle(om.point(OMesh::VertexHandle(static_cast<int>(s1[i]))),
                                               om.point(OMesh::VertexHandle(static_cast<int>(s1[j])))));
  // 50 caps of radius r cover at most 50 * 2 pi (1 - cos r) of 4 pi: well spread means
  // the closest pair is not much closer than the packing distance (~0.5 here).
  CHECK(closest > 0.3, "samples spread: closest pair " + num(closest) + " rad apart");

  std::vector<double> agd(n);
  CHECK_OK(ldf_mesh_agd(m.get(), agd.data()));
  double lo = 10.0, hi = 0.0;
  for (double v : agd) lo = std::min(lo, v), hi = std::max(hi, v);
  CHECK(lo > 0.99 && hi < 1.01, "AGD constant 1 on a sphere: [" + num(lo) + ", " + num(hi) + "]");
}

void two_pieces() {
  std::printf("two_pieces.off\n");
  OMesh om;
  if (!CHECK(load(om, data_path("two_pieces.off")), "OpenMesh reads two_pieces.off")) return;
  const Arrays a = arrays_from(om);
  const Reference ref = reference(a);
  MeshPtr m = make_mesh(a);
  if (!m) return;
  uint32_t kept = 0, dropped = 0;
  while (!ref.vert_kept[kept]) ++kept;
  while (ref.vert_kept[dropped]) ++dropped;
  std::vector<double> d(a.nv());
  CHECK_OK(ldf_mesh_geodesic(m.get(), &kept, 1, d.data()));
  size_t nan = 0;
  for (size_t i = 0; i < a.nv(); ++i) nan += std::isnan(d[i]) ? 1 : 0;
  CHECK(nan == a.nv() - ref.kept_vertices, "NaN exactly on the dropped component");
  CHECK(ldf_mesh_geodesic(m.get(), &dropped, 1, d.data()) == LDF_ERR_INVALID_ARG &&
            last_error().find("left out") != std::string::npos,
        "a source on the dropped component is refused: " + last_error());
}

}  // namespace

int main(int, char** argv) {
  sphere();
  two_pieces();
  return summary(argv[0]);
}
