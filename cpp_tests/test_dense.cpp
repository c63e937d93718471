// The dense map (ldf_match_dense) as an OpenMesh user drives it: a torus read from a
// PLY file by OpenMesh and warped, a small model trained on it, and
//  - the mesh to itself: every vertex to itself, in OpenMesh's (the file's) numbering;
//  - to a copy with its vertices shuffled and three unreferenced vertices in front
//    (features extracted at the corresponding vertices): every vertex of the torus to
//    its copy or a vertex next to it, the unreferenced ones unused;
//  - the map written as a text file of target vertices, one a line (what a MeshLab
//    user loads as a per-vertex attribute), and read back;
//  - a cancelled call: LDF_ERR_CANCELLED, nothing made.
#include "openmesh_util.hpp"

#include <fstream>
#include <random>

using namespace ldft;

namespace {
struct ModelDeleter {
  void operator()(LdfModel* m) const { ldf_model_free(m); }
};
struct FeaturesDeleter {
  void operator()(LdfFeatures* f) const { ldf_features_free(f); }
};
struct DenseDeleter {
  void operator()(LdfDenseMap* m) const { ldf_dense_map_free(m); }
};
using ModelPtr = std::unique_ptr<LdfModel, ModelDeleter>;
using FeaturesPtr = std::unique_ptr<LdfFeatures, FeaturesDeleter>;
using DensePtr = std::unique_ptr<LdfDenseMap, DenseDeleter>;

FeaturesPtr extract(const LdfModel* model, const LdfMesh* mesh, const std::vector<uint32_t>* points) {
  LdfExtractParams ep;
  CHECK_OK(ldf_extract_params_default(&ep));
  ep.kind = LDF_FEATURE_SIHKS;
  if (points) {
    ep.vertices = points->data();
    ep.n_vertices = points->size();
  }
  LdfFeatures* f = nullptr;
  CHECK_OK(ldf_extract(model, mesh, &ep, &f));
  return FeaturesPtr(f);
}

std::vector<uint32_t> targets_of(const LdfDenseMap* m) {
  std::vector<uint32_t> t(ldf_dense_map_count(m));
  std::vector<double> c(t.size());
  CHECK_OK(ldf_dense_map_get(m, t.data(), c.data(), t.size()));
  return t;
}
}  // namespace

int main(int, char** argv) {
  OMesh om;
  CHECK(load(om, data_path("torus.ply")), "OpenMesh reads torus.ply");
  // Warped so that the torus loses its rotational and mirror symmetries (a shape with
  // a continuous symmetry has no unique map to itself).
  Arrays a = arrays_from(om);
  for (size_t v = 0; v < a.nv(); ++v) {
    double* q = &a.xyz[3 * v];
    const double x = q[0], y = q[1], z = q[2];
    q[0] = x * (1 + 0.25 * y);
    q[1] = y + 0.2 * x * x;
    q[2] = z * (1 + 0.3 * x) + 0.1 * x * y;
  }
  const size_t n = a.nv();
  MeshPtr ma = make_mesh(a);
  if (!ma) return summary(argv[0]);

  LdfModelParams p;
  CHECK_OK(ldf_model_params_default(&p));
  p.codebook.n_words = 8;
  p.codebook.sihks.spectrum.k = 30;
  p.dbn.n_layers = 2;
  p.dbn.layer_sizes[0] = 16;
  p.dbn.layer_sizes[1] = 8;
  p.dbn.epochs = 2;
  p.dbn.batch_size = 10;
  p.samples = 60;
  const LdfMesh* meshes[1] = {ma.get()};
  LdfModel* raw_model = nullptr;
  CHECK_OK(ldf_model_train(meshes, 1, &p, &raw_model));
  ModelPtr model(raw_model);
  if (!model) return summary(argv[0]);

  // ---- the mesh to itself ----------------------------------------------------------
  FeaturesPtr fa = extract(model.get(), ma.get(), nullptr);
  LdfDenseParams dp;
  CHECK_OK(ldf_dense_params_default(&dp));
  LdfDenseMap* raw = nullptr;
  CHECK_OK(ldf_match_dense(ma.get(), fa.get(), ma.get(), fa.get(), &dp, &raw));
  DensePtr self(raw);
  if (!self) return summary(argv[0]);
  std::vector<uint32_t> t = targets_of(self.get());
  size_t fixed = 0;
  for (size_t v = 0; v < n; ++v) fixed += t[v] == v;
  CHECK(t.size() == n && fixed == n, "every vertex maps to itself (" + std::to_string(fixed) + ")");

  // ---- the text file a MeshLab user loads --------------------------------------------
  const std::string path = "test_dense_map.txt";
  {
    std::ofstream out(path);
    for (uint32_t x : t) out << x << "\n";
  }
  {
    std::ifstream in(path);
    std::vector<uint32_t> back;
    uint32_t x;
    while (in >> x) back.push_back(x);
    CHECK(back == t, "the map's text file reads back");
  }

  // ---- a shuffled copy with unreferenced vertices in front ---------------------------
  constexpr uint32_t PAD = 3;
  std::vector<uint32_t> perm(n);  // new index of old vertex v
  for (size_t v = 0; v < n; ++v) perm[v] = static_cast<uint32_t>(v);
  std::mt19937 rng(7);
  std::shuffle(perm.begin(), perm.end(), rng);
  Arrays b;
  b.xyz.assign(3 * (n + PAD), 0.0);
  for (uint32_t i = 0; i < 3 * PAD; ++i) b.xyz[i] = 10.0 + i;
  for (size_t v = 0; v < n; ++v)
    for (int c = 0; c < 3; ++c) b.xyz[3 * (PAD + perm[v]) + c] = a.xyz[3 * v + c];
  for (uint32_t x : a.tri) b.tri.push_back(PAD + perm[x]);
  MeshPtr mb = make_mesh(b);
  if (!mb) return summary(argv[0]);
  // Features at a's own samples and at their copies (the caller's numbering).
  std::vector<uint32_t> samples(ldf_features_count(fa.get()));
  CHECK_OK(ldf_features_vertices(fa.get(), samples.data(), samples.size()));
  std::vector<uint32_t> copies;
  for (uint32_t s : samples) copies.push_back(PAD + perm[s]);
  FeaturesPtr fa2 = extract(model.get(), ma.get(), &samples);
  FeaturesPtr fb = extract(model.get(), mb.get(), &copies);
  raw = nullptr;
  CHECK_OK(ldf_match_dense(ma.get(), fa2.get(), mb.get(), fb.get(), &dp, &raw));
  DensePtr copy(raw);
  if (!copy) return summary(argv[0]);
  t = targets_of(copy.get());
  double edge = 0;
  for (size_t k = 0; k < a.nt(); ++k)
    edge += norm(sub(point(a, a.tri[3 * k]), point(a, a.tri[3 * k + 1])));
  edge /= a.nt();
  size_t near = 0, in_range = 0;
  for (size_t v = 0; v < n; ++v) {
    in_range += t[v] >= PAD && t[v] < n + PAD;
    if (t[v] >= PAD && t[v] < n + PAD &&
        norm(sub(point(b, t[v]), point(a, static_cast<uint32_t>(v)))) <= 1.5 * edge)
      ++near;
  }
  CHECK(t.size() == n && in_range == n, "every image is a referenced vertex of the copy");
  CHECK(near >= n * 95 / 100, "images on the copy or next to it: " + std::to_string(near) + " of " +
                                  std::to_string(n));

  // ---- cancelled ----------------------------------------------------------------------
  dp.progress = [](double, void*) -> int32_t { return 1; };
  LdfDenseMap* untouched = nullptr;
  CHECK(ldf_match_dense(ma.get(), fa.get(), mb.get(), fb.get(), &dp, &untouched) == LDF_ERR_CANCELLED &&
            untouched == nullptr,
        "a cancelled call makes nothing");
  return summary(argv[0]);
}
