// The codebook and LGA-BoF of OpenMesh-loaded files through the C API: a codebook
// trained on torus.ply and grid_hole.obj; bags of torus points equal to those of the
// points a symmetry of the torus maps them to (the bag is intrinsic); the same bags from
// two threads sharing one codebook; the file round trip bit for bit; a refused foreign
// file and a refused point on a dropped component (two_pieces.off).
#include "openmesh_util.hpp"

#include <thread>

using namespace ldft;

namespace {

struct CodebookDeleter {
  void operator()(LdfCodebook* c) const { ldf_codebook_free(c); }
};
using CodebookPtr = std::unique_ptr<LdfCodebook, CodebookDeleter>;

double rel_diff(const std::vector<float>& a, const std::vector<float>& b, size_t off, size_t len) {
  double num = 0.0, den = 0.0;
  for (size_t i = off; i < off + len; ++i) {
    num += (a[i] - b[i]) * double(a[i] - b[i]);
    den += b[i] * double(b[i]);
  }
  return std::sqrt(num / den);
}

// The vertex at `p` turned by `angle` about the z axis (the torus's axis), or -1.
int rotated_partner(const OMesh& om, const OMesh::Point& p, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  const double x = c * p[0] - s * p[1], y = s * p[0] + c * p[1], z = p[2];
  for (auto v : om.vertices()) {
    const auto q = om.point(v);
    if (std::fabs(q[0] - x) + std::fabs(q[1] - y) + std::fabs(q[2] - z) < 1e-6) return v.idx();
  }
  return -1;
}

void torus_and_grid() {
  std::printf("torus.ply + grid_hole.obj\n");
  OMesh torus, grid;
  if (!CHECK(load(torus, data_path("torus.ply")), "OpenMesh reads torus.ply")) return;
  if (!CHECK(load(grid, data_path("grid_hole.obj")), "OpenMesh reads grid_hole.obj")) return;
  MeshPtr mt = make_mesh(arrays_from(torus)), mg = make_mesh(arrays_from(grid));
  if (!mt || !mg) return;
  const LdfMesh* meshes[2] = {mt.get(), mg.get()};
  LdfCodebookParams cp;
  CHECK_OK(ldf_codebook_params_default(&cp));
  cp.n_words = 8;
  LdfCodebook* raw = nullptr;
  CHECK_OK(ldf_codebook_train(meshes, 2, &cp, &raw));
  CodebookPtr cb(raw);
  if (!cb) return;
  const size_t len = ldf_codebook_bof_len(cb.get());
  CHECK(ldf_codebook_size(cb.get()) == 8 && len == 36, "8 words, 36 values per bag");

  // Points and their images under a rotation of the torus by 5 steps of 2 pi / 32.
  std::vector<uint32_t> points, images;
  for (int v = 0; v < 512; v += 37) {
    const int w = rotated_partner(torus, torus.point(OMesh::VertexHandle(v)), 2.0 * M_PI * 5 / 32);
    if (w >= 0) points.push_back(uint32_t(v)), images.push_back(uint32_t(w));
  }
  CHECK(points.size() >= 10, "found " + num(double(points.size())) + " rotated vertex pairs");
  LdfLgaBofParams lp;
  CHECK_OK(ldf_lgabof_params_default(&lp));
  lp.nodes_per_ball = 0;  // the exact sum: no anchor sampling to break the symmetry
  std::vector<float> a(points.size() * len), b(points.size() * len);
  CHECK_OK(ldf_mesh_lgabof(mt.get(), cb.get(), points.data(), points.size(), &lp, a.data()));
  CHECK_OK(ldf_mesh_lgabof(mt.get(), cb.get(), images.data(), images.size(), &lp, b.data()));
  double worst = 0.0;
  for (size_t p = 0; p < points.size(); ++p) worst = std::max(worst, rel_diff(a, b, p * len, len));
  // Not to rounding: the AGD estimate's farthest point samples do not share the symmetry.
  CHECK(worst < 1e-2, "bags of symmetric points agree: worst relative difference " + num(worst));

  // Two threads, one codebook, default parameters: the same bags.
  std::vector<float> t1(points.size() * len), t2(points.size() * len);
  LdfStatus s1 = -1, s2 = -1;
  std::thread th1([&] { s1 = ldf_mesh_lgabof(mt.get(), cb.get(), points.data(), points.size(), nullptr, t1.data()); });
  std::thread th2([&] { s2 = ldf_mesh_lgabof(mt.get(), cb.get(), points.data(), points.size(), nullptr, t2.data()); });
  th1.join();
  th2.join();
  CHECK(s1 == LDF_OK && s2 == LDF_OK && t1 == t2, "two threads sharing the codebook agree");
  float top = 0.0f;
  for (float x : t1) top = std::max(top, x);
  CHECK(top == 1.0f, "largest entry 1");

  // The file round trip.
  const std::string path = "openmesh_codebook_test.safetensors";  // in ctest's build directory
  CHECK_OK(ldf_codebook_save(cb.get(), path.c_str()));
  LdfCodebook* loaded = nullptr;
  CHECK_OK(ldf_codebook_load(path.c_str(), &loaded));
  CodebookPtr back(loaded);
  std::vector<float> t3(points.size() * len);
  CHECK_OK(ldf_mesh_lgabof(mt.get(), back.get(), points.data(), points.size(), nullptr, t3.data()));
  CHECK(t3 == t1, "a loaded codebook gives the same bags bit for bit");
  std::remove(path.c_str());
  LdfCodebook* foreign = nullptr;
  const LdfStatus refused = ldf_codebook_load(data_path("torus.ply").c_str(), &foreign);
  CHECK(refused == LDF_ERR_FORMAT && foreign == nullptr, "a mesh file is refused as a codebook: " + last_error());

  // A point on the dropped component of two_pieces.off.
  OMesh two;
  if (!CHECK(load(two, data_path("two_pieces.off")), "OpenMesh reads two_pieces.off")) return;
  const Arrays arr = arrays_from(two);
  const Reference ref = reference(arr);
  MeshPtr m2 = make_mesh(arr);
  if (!m2) return;
  uint32_t dropped = 0;
  while (ref.vert_kept[dropped]) ++dropped;
  std::vector<float> out(len);
  const LdfStatus left_out = ldf_mesh_lgabof(m2.get(), cb.get(), &dropped, 1, nullptr, out.data());
  const std::string message = last_error();
  CHECK(left_out == LDF_ERR_INVALID_ARG && message.find("left out") != std::string::npos,
        "a feature point on the dropped component is refused: " + message);
}

}  // namespace

int main(int, char** argv) {
  torus_and_grid();
  return summary(argv[0]);
}
