// Shape recognition through the C API as an OpenMesh user drives it. Two classes of
// closed, elongated surfaces (an ellipsoid 3 long, 1 wide, with one of two different
// sets of bumps), each bent along its axis by four angles; every shape is built as an
// OpenMesh mesh, written as binary PLY by OpenMesh and read back, so the arrays libldf
// sees come from a file.
//
//  - a small model trained on one pose of each class;
//  - a recognizer trained in one call from the meshes of two poses per class
//    (ldf_recognizer_train_meshes), which classifies the other two poses correctly;
//  - its class names, and the file round trip: the same descriptors bit for bit;
//  - two threads classifying with one shared recognizer: the same labels and scores;
//  - a shape of a class absent from training (a plain ellipsoid): a label, no error.
#include "openmesh_util.hpp"

#include <cstring>
#include <thread>

using namespace ldft;

namespace {

struct ModelDeleter {
  void operator()(LdfModel* m) const { ldf_model_free(m); }
};
struct FeaturesDeleter {
  void operator()(LdfFeatures* f) const { ldf_features_free(f); }
};
struct RecognizerDeleter {
  void operator()(LdfRecognizer* r) const { ldf_recognizer_free(r); }
};
using ModelPtr = std::unique_ptr<LdfModel, ModelDeleter>;
using FeaturesPtr = std::unique_ptr<LdfFeatures, FeaturesDeleter>;
using RecognizerPtr = std::unique_ptr<LdfRecognizer, RecognizerDeleter>;

constexpr int RINGS = 24, AROUND = 32, NV = RINGS * AROUND + 2;
constexpr double HALF = 1.5, RADIUS = 0.5;

struct Bump {
  double u, v, h, w;
};
const std::vector<Bump> CLASS_BUMPS[3] = {
    {{0.7, 0.5, 0.35, 0.25}, {1.6, 2.2, 0.25, 0.35}, {2.3, 4.0, -0.2, 0.3}},
    {{1.0, 1.0, 0.5, 0.2}, {1.0, 4.1, 0.5, 0.2}, {2.2, 2.6, 0.4, 0.2}, {2.2, 5.7, 0.4, 0.2}},
    {},  // a plain ellipsoid: the class left out of training
};

double bumps(int cls, double u, double v) {
  double z = 0;
  for (const Bump& b : CLASS_BUMPS[cls]) {
    const double dv = std::remainder(v - b.v, 2 * M_PI);
    z += b.h * std::exp(-((u - b.u) * (u - b.u) + dv * dv) / (2 * b.w * b.w));
  }
  return z;
}

// Vertex v bent by `angle` radians along the axis (near-isometric).
V3 pose_point(int cls, int v, double angle) {
  double u, w;
  if (v == NV - 2) u = 0, w = 0;
  else if (v == NV - 1) u = M_PI, w = 0;
  else u = M_PI * (v / AROUND + 1) / (RINGS + 1), w = 2 * M_PI * (v % AROUND) / AROUND;
  const double s = -HALF * std::cos(u), rho = RADIUS * std::sin(u) * (1 + bumps(cls, u, w));
  const double y = rho * std::cos(w), z = rho * std::sin(w);
  if (angle == 0) return {s, y, z};
  const double r = 2 * HALF / angle, t = s / r;
  return {r * std::sin(t) - z * std::sin(t), y, r * (1 - std::cos(t)) + z * std::cos(t)};
}

OMesh build(int cls, double angle) {
  OMesh om;
  std::vector<OMesh::VertexHandle> h(NV);
  for (int v = 0; v < NV; ++v) {
    const V3 p = pose_point(cls, v, angle);
    h[static_cast<size_t>(v)] = om.add_vertex(OMesh::Point(p[0], p[1], p[2]));
  }
  auto at = [](int ring, int k) { return ring * AROUND + (k % AROUND); };
  for (int k = 0; k < AROUND; ++k) {
    om.add_face(h[NV - 2], h[static_cast<size_t>(at(0, k + 1))], h[static_cast<size_t>(at(0, k))]);
    om.add_face(h[NV - 1], h[static_cast<size_t>(at(RINGS - 1, k))], h[static_cast<size_t>(at(RINGS - 1, k + 1))]);
    for (int j = 0; j + 1 < RINGS; ++j) {
      om.add_face(h[static_cast<size_t>(at(j, k))], h[static_cast<size_t>(at(j, k + 1))],
                  h[static_cast<size_t>(at(j + 1, k + 1))]);
      om.add_face(h[static_cast<size_t>(at(j, k))], h[static_cast<size_t>(at(j + 1, k + 1))],
                  h[static_cast<size_t>(at(j + 1, k))]);
    }
  }
  return om;
}

MeshPtr through_file(int cls, double angle, const std::string& path) {
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Binary;
  OMesh back;
  if (!CHECK(OpenMesh::IO::write_mesh(build(cls, angle), path, opt) && load(back, path),
             "OpenMesh writes and reads " + path))
    return nullptr;
  CHECK(back.n_vertices() == NV, path + ": all vertices back");
  return make_mesh(arrays_from(back));
}

FeaturesPtr extract(const LdfModel* model, const LdfMesh* mesh) {
  LdfExtractParams ep;
  CHECK_OK(ldf_extract_params_default(&ep));
  ep.geometry = 0;
  LdfFeatures* f = nullptr;
  CHECK_OK(ldf_extract(model, mesh, &ep, &f));
  return FeaturesPtr(f);
}

}  // namespace

int main(int, char** argv) {
  std::printf("recognition (libldf %s)\n", ldf_version_string());
  const double angles[4] = {0.0, 0.5, 0.25, 0.75};  // poses 0, 1 train; 2, 3 test
  std::vector<MeshPtr> meshes[2];
  for (int c = 0; c < 2; ++c)
    for (int a = 0; a < 4; ++a) {
      meshes[c].push_back(through_file(c, angles[a], "recog_c" + std::to_string(c) + "_p" + std::to_string(a) + ".ply"));
      if (!meshes[c].back()) return summary(argv[0]);
    }

  LdfModelParams p;
  CHECK_OK(ldf_model_params_default(&p));
  p.codebook.n_words = 16;
  p.codebook.sihks.spectrum.k = 40;
  p.dbn.n_layers = 2;
  p.dbn.layer_sizes[0] = 64;
  p.dbn.layer_sizes[1] = 24;
  p.dbn.epochs = 6;
  p.dbn.batch_size = 20;
  p.samples = 80;
  const LdfMesh* model_meshes[2] = {meshes[0][0].get(), meshes[1][0].get()};
  LdfModel* raw_model = nullptr;
  CHECK_OK(ldf_model_train(model_meshes, 2, &p, &raw_model));
  ModelPtr model(raw_model);
  if (!model) return summary(argv[0]);

  // ---- a recognizer from meshes in one call --------------------------------------
  const LdfMesh* train[4] = {meshes[0][0].get(), meshes[0][1].get(), meshes[1][0].get(), meshes[1][1].get()};
  const uint32_t labels[4] = {0, 0, 1, 1};
  const char* names[2] = {"three-bumps", "four-bumps"};
  LdfRecognizerParams rp;
  CHECK_OK(ldf_recognizer_params_default(&rp));
  rp.words = 16;
  int reports = 0;
  rp.progress = [](double, void* user) -> int32_t {
    ++*static_cast<int*>(user);
    return 0;
  };
  rp.progress_user_data = &reports;
  LdfRecognizer* raw_rec = nullptr;
  CHECK_OK(ldf_recognizer_train_meshes(model.get(), train, labels, 4, names, 2, LDF_FEATURE_LDF, &rp, &raw_rec));
  RecognizerPtr rec(raw_rec);
  if (!rec) return summary(argv[0]);
  CHECK(reports > 0, "training reported progress");
  CHECK(ldf_recognizer_class_count(rec.get()) == 2, "two classes");
  char name[32];
  CHECK(ldf_recognizer_class_name(rec.get(), 1, name, sizeof name) == 11 && std::strcmp(name, "four-bumps") == 0,
        "class names kept");

  std::vector<FeaturesPtr> tests;
  std::vector<uint32_t> truth;
  for (int c = 0; c < 2; ++c)
    for (int a = 2; a < 4; ++a) {
      tests.push_back(extract(model.get(), meshes[c][static_cast<size_t>(a)].get()));
      truth.push_back(static_cast<uint32_t>(c));
    }
  std::vector<uint32_t> got(tests.size());
  std::vector<double> scores(2 * tests.size());
  for (size_t i = 0; i < tests.size(); ++i) {
    CHECK_OK(ldf_recognizer_classify(rec.get(), tests[i].get(), &got[i], &scores[2 * i], 2));
    CHECK(got[i] == truth[i], "held-out pose " + std::to_string(i) + " gets its class (scores " +
                                  num(scores[2 * i]) + ", " + num(scores[2 * i + 1]) + ")");
  }

  // ---- the file round trip ----------------------------------------------------------
  CHECK_OK(ldf_recognizer_save(rec.get(), "recognizer_test.ldfr"));
  LdfRecognizer* raw_back = nullptr;
  CHECK_OK(ldf_recognizer_load("recognizer_test.ldfr", &raw_back));
  RecognizerPtr back(raw_back);
  if (!back) return summary(argv[0]);
  const size_t words = ldf_recognizer_words(rec.get());
  std::vector<double> d1(words), d2(words);
  CHECK_OK(ldf_shape_descriptor(rec.get(), tests[0].get(), d1.data(), words));
  CHECK_OK(ldf_shape_descriptor(back.get(), tests[0].get(), d2.data(), words));
  CHECK(d1 == d2, "the loaded recognizer gives the same descriptor bit for bit");
  CHECK(ldf_recognizer_class_name(back.get(), 0, name, sizeof name) == 12 && std::strcmp(name, "three-bumps") == 0,
        "class names round-trip through the file");
  double within = -1, across = -1;
  std::vector<double> d3(words), d4(words);
  CHECK_OK(ldf_shape_descriptor(rec.get(), tests[1].get(), d3.data(), words));
  CHECK_OK(ldf_shape_descriptor(rec.get(), tests[2].get(), d4.data(), words));
  CHECK_OK(ldf_shape_distance(rec.get(), d1.data(), d3.data(), words, &within));
  CHECK_OK(ldf_shape_distance(rec.get(), d1.data(), d4.data(), words, &across));
  CHECK(within < across, "a shape is nearer its own class (" + num(within) + " < " + num(across) + ")");

  // ---- two threads share the recognizer ---------------------------------------------
  std::vector<uint32_t> t_labels[2];
  std::vector<double> t_scores[2];
  std::vector<std::thread> pool;
  for (int t = 0; t < 2; ++t)
    pool.emplace_back([&, t] {
      for (size_t i = 0; i < tests.size(); ++i) {
        uint32_t l = 99;
        double s[2] = {0, 0};
        if (ldf_recognizer_classify(rec.get(), tests[i].get(), &l, s, 2) != LDF_OK) l = 99;
        t_labels[t].push_back(l);
        t_scores[t].insert(t_scores[t].end(), s, s + 2);
      }
    });
  for (auto& th : pool) th.join();
  CHECK(t_labels[0] == got && t_labels[1] == got && t_scores[0] == scores && t_scores[1] == scores,
        "two threads classifying with one recognizer get the same labels and scores");

  // ---- a class absent from training -------------------------------------------------
  MeshPtr plain = through_file(2, 0.3, "recog_plain.ply");
  if (plain) {
    FeaturesPtr f = extract(model.get(), plain.get());
    uint32_t l = 99;
    CHECK_OK(ldf_recognizer_classify(rec.get(), f.get(), &l, nullptr, 0));
    CHECK(l < 2, "a shape of an untrained class gets one of the trained classes");
  }

  // ---- errors -------------------------------------------------------------------------
  uint32_t bad_labels[4] = {0, 0, 1, 5};
  LdfRecognizer* untouched = nullptr;
  CHECK(ldf_recognizer_train_meshes(model.get(), train, bad_labels, 4, names, 2, LDF_FEATURE_LDF, nullptr,
                                    &untouched) == LDF_ERR_INVALID_ARG &&
            last_error().find("out of range") != std::string::npos && untouched == nullptr,
        "a label out of range is refused with its reason");
  return summary(argv[0]);
}
