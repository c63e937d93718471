// The trained model, extraction and matching through the C API as an OpenMesh user
// drives them. The shapes are a family generated here with a known map: a closed,
// elongated bumpy surface (bumps placed without symmetry) bent along its axis by
// different angles, a near-isometric family; each is built as an OpenMesh mesh,
// written as binary PLY by OpenMesh and read back, so the arrays libldf sees come from
// a file.
//
//  - a small model trained on three poses;
//  - a fourth pose, rigidly moved, with its vertices shuffled and three unreferenced
//    vertices in front (so the caller's numbering is neither the first pose's nor
//    libldf's working one), matched to the first pose by spectral matching, with and
//    without the orientation test: the fraction of matches that land within 0.25 of
//    the true point (Euclidean, on the target; the shape is 3 long) is far above chance;
//  - the model file round trip: the same features bit for bit;
//  - two threads extracting with one shared model on one fresh mesh: the same bits.
#include "openmesh_util.hpp"

#include <chrono>
#include <random>
#include <thread>

using namespace ldft;

namespace {

struct ModelDeleter {
  void operator()(LdfModel* m) const { ldf_model_free(m); }
};
struct FeaturesDeleter {
  void operator()(LdfFeatures* f) const { ldf_features_free(f); }
};
struct MatchesDeleter {
  void operator()(LdfMatches* m) const { ldf_matches_free(m); }
};
using ModelPtr = std::unique_ptr<LdfModel, ModelDeleter>;
using FeaturesPtr = std::unique_ptr<LdfFeatures, FeaturesDeleter>;
using MatchesPtr = std::unique_ptr<LdfMatches, MatchesDeleter>;

// The shape: a closed, elongated surface of revolution (an ellipsoid 3 long, 1 wide)
// with Gaussian bumps of different heights and widths placed without any symmetry,
// sampled on RINGS rings of AROUND vertices plus two poles.
constexpr int RINGS = 30, AROUND = 40, NV = RINGS * AROUND + 2;
constexpr uint32_t PAD = 3;  // unreferenced vertices in front of the moved pose
constexpr double HALF = 1.5, RADIUS = 0.5;

double bumps(double u, double v) {  // u in (0, pi) along the axis, v around it
  struct Bump { double u, v, h, w; };
  static const Bump list[] = {{0.7, 0.5, 0.35, 0.25}, {1.6, 2.2, 0.25, 0.35}, {2.3, 4.0, -0.2, 0.3},
                              {1.2, 5.2, 0.4, 0.2}, {2.0, 0.9, 0.3, 0.25}};
  double z = 0;
  for (const Bump& b : list) {
    const double dv = std::remainder(v - b.v, 2 * M_PI);
    z += b.h * std::exp(-((u - b.u) * (u - b.u) + dv * dv) / (2 * b.w * b.w));
  }
  return z;
}

// Vertex v of the shape bent by `angle` radians along its axis (0: straight): the axis
// follows a circular arc, each cross-section stays perpendicular to it, so the surface
// only stretches by its width over the arc's radius (near-isometric).
V3 pose_point(int v, double angle) {
  double u, w;
  if (v == NV - 2) u = 0, w = 0;
  else if (v == NV - 1) u = M_PI, w = 0;
  else u = M_PI * (v / AROUND + 1) / (RINGS + 1), w = 2 * M_PI * (v % AROUND) / AROUND;
  const double s = -HALF * std::cos(u), rho = RADIUS * std::sin(u) * (1 + bumps(u, w));
  const double y = rho * std::cos(w), z = rho * std::sin(w);
  if (angle == 0) return {s, y, z};
  const double r = 2 * HALF / angle, t = s / r;  // arc radius, angle along it
  return {r * std::sin(t) - z * std::sin(t), y, r * (1 - std::cos(t)) + z * std::cos(t)};
}

// Triangles of the shape, outward (counter-clockwise seen from outside).
std::vector<std::array<int, 3>> shape_triangles() {
  std::vector<std::array<int, 3>> t;
  auto at = [](int ring, int k) { return ring * AROUND + (k % AROUND); };
  for (int k = 0; k < AROUND; ++k) {
    t.push_back({NV - 2, at(0, k + 1), at(0, k)});
    t.push_back({NV - 1, at(RINGS - 1, k), at(RINGS - 1, k + 1)});
    for (int j = 0; j + 1 < RINGS; ++j) {
      t.push_back({at(j, k), at(j, k + 1), at(j + 1, k + 1)});
      t.push_back({at(j, k), at(j + 1, k + 1), at(j + 1, k)});
    }
  }
  return t;
}

// A pose as an OpenMesh mesh: `pad` unreferenced vertices, then shape vertex `order[k]`
// as vertex `pad + k`, each point moved by `move`.
template <class Move>
OMesh build(double angle, const std::vector<int>& order, uint32_t pad, Move move) {
  OMesh om;
  std::vector<OMesh::VertexHandle> handle(NV);
  for (uint32_t i = 0; i < pad; ++i) om.add_vertex(OMesh::Point(9.0 + i, -4.0, 2.0 * i));
  for (int v : order) {
    const V3 p = move(pose_point(v, angle));
    handle[static_cast<size_t>(v)] = om.add_vertex(OMesh::Point(p[0], p[1], p[2]));
  }
  for (const auto& f : shape_triangles()) om.add_face(handle[f[0]], handle[f[1]], handle[f[2]]);
  return om;
}

// Writes `om` as binary PLY with OpenMesh and reads it back, as a user's file would come.
bool through_file(const OMesh& om, const std::string& path, OMesh& back) {
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Binary;
  if (!OpenMesh::IO::write_mesh(om, path, opt)) return false;
  return load(back, path);
}

struct Extracted {
  std::vector<float> data;
  std::vector<uint32_t> vertices;
};

Extracted fetch(const LdfFeatures* f) {
  Extracted e;
  e.data.resize(ldf_features_count(f) * ldf_features_dim(f));
  e.vertices.resize(ldf_features_count(f));
  CHECK_OK(ldf_features_data(f, e.data.data(), e.data.size()));
  CHECK_OK(ldf_features_vertices(f, e.vertices.data(), e.vertices.size()));
  return e;
}

FeaturesPtr extract(const LdfModel* model, const LdfMesh* mesh, bool basis = false) {
  LdfExtractParams ep;
  CHECK_OK(ldf_extract_params_default(&ep));
  ep.basis = basis ? 1 : 0;
  LdfFeatures* f = nullptr;
  CHECK_OK(ldf_extract(model, mesh, &ep, &f));
  return FeaturesPtr(f);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int, char** argv) {
  std::printf("model, extraction and matching (libldf %s)\n", ldf_version_string());
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<int> identity(NV);
  std::iota(identity.begin(), identity.end(), 0);
  auto same = [](const V3& p) { return p; };

  // ---- the family, through PLY files ----------------------------------------------
  const double train_angles[3] = {0.0, 0.4, 0.8};
  std::vector<OMesh> train(3);
  std::vector<MeshPtr> train_meshes;
  for (int s = 0; s < 3; ++s) {
    const std::string path = "model_test_pose" + std::to_string(s) + ".ply";
    if (!CHECK(through_file(build(train_angles[s], identity, 0, same), path, train[s]),
               "OpenMesh writes and reads " + path))
      return summary(argv[0]);
    CHECK(train[s].n_vertices() == NV && train[s].n_faces() == 2 * RINGS * AROUND,
          path + ": all vertices and faces back");
    train_meshes.push_back(make_mesh(arrays_from(train[s])));
  }
  // The test pose: bent by 0.6 rad (between two training poses), turned and shifted,
  // shuffled, padded.
  std::vector<int> order = identity;
  std::mt19937 rng(11);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<uint32_t> where(NV);  // shape vertex -> the test pose's vertex id
  for (size_t k = 0; k < order.size(); ++k) where[static_cast<size_t>(order[k])] = PAD + uint32_t(k);
  auto turn = [](const V3& p) {
    const double c = std::cos(0.6), s = std::sin(0.6);
    return V3{c * p[0] - s * p[2] + 2.0, p[1] - 1.0, s * p[0] + c * p[2] + 0.5};
  };
  OMesh test;
  if (!CHECK(through_file(build(0.6, order, PAD, turn), "model_test_moved.ply", test),
             "OpenMesh writes and reads the moved, shuffled pose"))
    return summary(argv[0]);
  CHECK(test.n_vertices() == PAD + NV, "the unreferenced vertices survive the file");
  const Arrays test_arrays = arrays_from(test);
  MeshPtr moved = make_mesh(test_arrays);
  if (!moved) return summary(argv[0]);

  // ---- a small model ---------------------------------------------------------------
  LdfModelParams p;
  CHECK_OK(ldf_model_params_default(&p));
  p.codebook.n_words = 32;
  p.codebook.sihks.spectrum.k = 50;
  p.dbn.n_layers = 2;
  p.dbn.layer_sizes[0] = 128;
  p.dbn.layer_sizes[1] = 32;
  p.dbn.epochs = 10;
  p.dbn.batch_size = 20;
  p.samples = 100;
  struct Seen {
    int calls = 0;
    double last = -1;
    bool monotone = true;
  } seen;
  p.progress = [](double f, void* user) -> int32_t {
    auto* s = static_cast<Seen*>(user);
    s->monotone = s->monotone && f >= s->last;
    s->last = f;
    ++s->calls;
    return 0;
  };
  p.progress_user_data = &seen;
  const LdfMesh* meshes[3] = {train_meshes[0].get(), train_meshes[1].get(), train_meshes[2].get()};
  LdfModel* raw_model = nullptr;
  auto t_train = std::chrono::steady_clock::now();
  CHECK_OK(ldf_model_train(meshes, 3, &p, &raw_model));
  ModelPtr model(raw_model);
  if (!model) return summary(argv[0]);
  std::printf("    trained in %.2f s\n", seconds_since(t_train));
  CHECK(seen.calls > 0 && seen.monotone && seen.last == 1.0, "training progress monotone, ending at 1");
  CHECK(ldf_model_feature_dim(model.get()) == 32 && ldf_model_samples(model.get()) == 100,
        "32 values per feature, 100 points per shape");

  // ---- extraction and matching -----------------------------------------------------
  auto t_match = std::chrono::steady_clock::now();
  FeaturesPtr fa = extract(model.get(), train_meshes[0].get());
  FeaturesPtr fb = extract(model.get(), moved.get());
  if (!fa || !fb) return summary(argv[0]);
  const Extracted ea = fetch(fa.get()), eb = fetch(fb.get());
  CHECK(ea.vertices.size() == 100 && eb.vertices.size() == 100, "100 feature points each");
  bool in_range = true;
  for (uint32_t v : eb.vertices) in_range = in_range && v >= PAD && v < PAD + NV;
  CHECK(in_range, "the moved pose's feature points are in its own numbering (never an unreferenced vertex)");

  auto position = [&](uint32_t v) { return point(test_arrays, v); };
  const double tol = 0.25;
  // Chance: a random feature point of the target lands within tol of the truth this often.
  double chance = 0;
  for (uint32_t s : ea.vertices) {
    size_t near = 0;
    for (uint32_t t : eb.vertices) near += norm(sub(position(t), position(where[s]))) <= tol;
    chance += double(near) / double(eb.vertices.size());
  }
  chance /= double(ea.vertices.size());

  auto accuracy = [&](const LdfMatchParams* mp, const std::string& label,
                      const LdfFeatures* a = nullptr, const LdfFeatures* b = nullptr) {
    LdfMatches* raw = nullptr;
    CHECK_OK(ldf_match(a ? a : fa.get(), b ? b : fb.get(), mp, &raw));
    MatchesPtr m(raw);
    const size_t n = ldf_matches_count(m.get());
    std::vector<uint32_t> src(n), dst(n), sp(n), tp(n);
    std::vector<double> conf(n);
    CHECK_OK(ldf_matches_get(m.get(), src.data(), dst.data(), conf.data(), n));
    CHECK_OK(ldf_matches_points(m.get(), sp.data(), tp.data(), n));
    size_t right = 0;
    bool consistent = true;
    double mean_conf = 0;
    for (size_t i = 0; i < n; ++i) {
      consistent = consistent && src[i] == ea.vertices[sp[i]] && dst[i] == eb.vertices[tp[i]];
      right += norm(sub(position(dst[i]), position(where[src[i]]))) <= tol;
      mean_conf += conf[i] / double(n);
    }
    CHECK(n == 100, label + ": every point of the first shape matched (" + std::to_string(n) + ")");
    CHECK(consistent, label + ": vertices and point indices agree");
    const double acc = n ? double(right) / double(n) : 0.0;
    std::printf("    %s: %zu matches, mean confidence %.3f, %.1f%% within %.2f of the truth (chance %.1f%%)\n",
                label.c_str(), n, mean_conf, 100 * acc, tol, 100 * chance);
    return acc;
  };
  LdfMatchParams mp;
  CHECK_OK(ldf_match_params_default(&mp));
  mp.method = LDF_MATCH_SPECTRAL;
  mp.orient = 0;
  const double acc_spectral = accuracy(&mp, "spectral");
  mp.orient = 1;
  const double acc_orient = accuracy(&mp, "spectral + orientation");
  mp.method = LDF_MATCH_RAW;
  mp.orient = 0;
  const double acc_raw = accuracy(&mp, "raw");
  // Measured when this test was written: spectral 50%, with the orientation test 77%,
  // raw 28%, chance 2.4% (the outputs are the same bits on any thread count).
  CHECK(acc_spectral >= 0.3 && acc_spectral >= 10 * chance,
        "spectral matching far above chance: " + num(acc_spectral) + " vs " + num(chance));
  CHECK(acc_orient >= 0.6 && acc_orient >= 20 * chance,
        "spectral + orientation far above chance: " + num(acc_orient) + " vs " + num(chance));
  CHECK(acc_orient > acc_spectral, "the orientation test improves on spectral matching alone");
  CHECK(acc_raw >= 4 * chance, "raw matching above chance: " + num(acc_raw) + " vs " + num(chance));
  {
    // Fine-tuned on the three training poses' shared numbering (the identity): raw
    // matching on the unseen, moved pose gains over the pretrained network.
    std::vector<uint32_t> ids(NV);
    std::iota(ids.begin(), ids.end(), 0u);
    const uint32_t* corr[3] = {ids.data(), ids.data(), ids.data()};
    LdfTuningParams tp;
    CHECK_OK(ldf_tuning_params_default(&tp));
    tp.mode = LDF_TRAINING_SUPERVISED;
    tp.steps = 400;
    tp.head = 16;
    tp.points_per_step = 60;
    tp.learning_rate = 1e-3f;
    LdfModel* raw_tuned = nullptr;
    auto t_tune = std::chrono::steady_clock::now();
    CHECK_OK(ldf_model_fine_tune(model.get(), meshes, 3, &tp, corr, nullptr, nullptr, nullptr,
                                 &raw_tuned));
    ModelPtr tuned(raw_tuned);
    if (!tuned) return summary(argv[0]);
    std::printf("    fine-tuned in %.2f s\n", seconds_since(t_tune));
    int32_t mode = -1;
    CHECK_OK(ldf_model_training(tuned.get(), &mode, nullptr, nullptr));
    CHECK(mode == LDF_TRAINING_SUPERVISED && ldf_model_feature_dim(tuned.get()) == 16,
          "the fine-tuned model says how it was trained; 16 values per feature");
    FeaturesPtr ta = extract(tuned.get(), train_meshes[0].get());
    FeaturesPtr tb = extract(tuned.get(), moved.get());
    if (!ta || !tb) return summary(argv[0]);
    const double acc_tuned = accuracy(&mp, "raw, fine-tuned (supervised)", ta.get(), tb.get());
    // Measured when this test was written: 28% -> 35% with the whole 128-32 stack
    // fine-tuned, 54% with the first layer (the default).
    CHECK(acc_tuned > acc_raw + 0.15, "fine-tuning beats the pretrained network on an unseen pose: " +
                                         num(acc_tuned) + " vs " + num(acc_raw));
  }
  // ZoomOut after raw + orientation, on features that carry the spectral basis.
  FeaturesPtr za = extract(model.get(), train_meshes[0].get(), true);
  FeaturesPtr zb = extract(model.get(), moved.get(), true);
  if (!za || !zb) return summary(argv[0]);
  CHECK(ldf_features_has_basis(za.get()) == 1 && ldf_features_has_basis(fa.get()) == 0,
        "the basis is kept only when asked for");
  mp.orient = 1;
  const double acc_orient_raw = accuracy(&mp, "raw + orientation", za.get(), zb.get());
  mp.zoomout = 1;
  const double acc_zoom = accuracy(&mp, "raw + orientation + ZoomOut", za.get(), zb.get());
  CHECK(acc_zoom >= 0.6 && acc_zoom >= 20 * chance,
        "ZoomOut far above chance: " + num(acc_zoom) + " vs " + num(chance));
  CHECK(acc_zoom >= acc_orient_raw - 0.05, "ZoomOut does not lose to its seeds: " + num(acc_zoom) +
                                                " vs " + num(acc_orient_raw));
  // A refused match: the invalid-argument status, no result, and a message naming `needle`.
  auto refused_match = [&](const LdfFeatures* x, const LdfFeatures* y, const char* needle,
                     const std::string& what) {
    LdfMatches* out = nullptr;
    const LdfStatus status = ldf_match(x, y, &mp, &out);
    const std::string message = last_error();
    CHECK(status == LDF_ERR_INVALID_ARG && out == nullptr &&
              message.find(needle) != std::string::npos,
          what + " is refused: " + message);
    ldf_matches_free(out);
  };
  refused_match(fa.get(), fb.get(), "bases", "ZoomOut without the bases");
  CHECK(mp.zoomout_params.flips == 0, "ZoomOut grows one start by default");
  mp.zoomout_params.flips = 3;
  const double acc_starts = accuracy(&mp, "raw + orientation + ZoomOut from 8 starts", za.get(), zb.get());
  CHECK(acc_starts >= 0.6 && acc_starts >= acc_orient_raw - 0.05,
        "ZoomOut from 8 starts far above chance and not below its seeds: " + num(acc_starts) +
            " vs " + num(acc_orient_raw));
  {
    // The collection call on the two shapes both ways (no third shape closes a
    // triangle, so each pair keeps its own pick: the same map as ldf_match's).
    const LdfFeatures* both[2] = {za.get(), zb.get()};
    const size_t pairs[4] = {0, 1, 1, 0};
    LdfCycleParams cp;
    CHECK_OK(ldf_cycle_params_default(&cp));
    CHECK(cp.tolerance > 0 && cp.rounds >= 1, "cycle defaults in their domains");
    // The collection call's maps, both ways; the forward one must be ldf_match's.
    auto same_as_pair = [&](const std::string& what) {
      LdfMatches* found[2] = {nullptr, nullptr};
      CHECK_OK(ldf_match_collection(both, 2, pairs, 2, &mp, &cp, nullptr, nullptr, found));
      MatchesPtr forward(found[0]), backward(found[1]);
      LdfMatches* single_raw = nullptr;
      CHECK_OK(ldf_match(za.get(), zb.get(), &mp, &single_raw));
      MatchesPtr single(single_raw);
      const size_t n = ldf_matches_count(forward.get());
      CHECK(n == 100 && ldf_matches_count(backward.get()) == 100 &&
                ldf_matches_count(single.get()) == n,
            what + ": the collection's maps cover every point");
      std::vector<uint32_t> s1(n), d1(n), s2(n), d2(n);
      std::vector<double> c1(n), c2(n);
      CHECK_OK(ldf_matches_get(forward.get(), s1.data(), d1.data(), c1.data(), n));
      CHECK_OK(ldf_matches_get(single.get(), s2.data(), d2.data(), c2.data(), n));
      CHECK(s1 == s2 && d1 == d2, what + ": the collection's map is the pair's own");
    };
    same_as_pair("8 starts, no triangle");
    // A refused collection call: the invalid-argument status, nothing written, and a
    // message naming `needle` (read before the check, so the line shows this call's).
    auto refused_collection = [&](const size_t* list, size_t n_pairs, const char* needle,
                                  const std::string& what) {
      LdfMatches* untouched[2] = {nullptr, nullptr};
      const LdfStatus status =
          ldf_match_collection(both, 2, list, n_pairs, &mp, &cp, nullptr, nullptr, untouched);
      const std::string message = last_error();
      CHECK(status == LDF_ERR_INVALID_ARG && untouched[0] == nullptr &&
                message.find(needle) != std::string::npos,
            what + " is refused: " + message);
    };
    const size_t to_itself[2] = {1, 1};
    refused_collection(to_itself, 1, "itself", "a shape matched to itself");
    cp.vote_rounds = LDF_MAX_VOTE_ROUNDS + 1;
    refused_collection(pairs, 2, "vote_rounds", "more rounds of the vote than the most");
    cp.vote_rounds = 1;
    // From one start: nothing to pick, each pair's own map, ldf_match's.
    mp.zoomout_params.flips = 0;
    same_as_pair("one start");
    mp.zoomout_params.flips = 3;
  }
  mp.zoomout_params.flips = 7;
  refused_match(za.get(), zb.get(), "flips", "more than 6 ZoomOut flips");
  mp.zoomout_params.flips = 0;
  mp.zoomout = 0;
  std::printf("    extraction and matching in %.2f s\n", seconds_since(t_match));

  // ---- the model file ----------------------------------------------------------------
  const std::string path = "model_test.ldfmodel";  // in ctest's build directory
  CHECK_OK(ldf_model_save(model.get(), path.c_str()));
  LdfModel* loaded_raw = nullptr;
  CHECK_OK(ldf_model_load(path.c_str(), &loaded_raw));
  ModelPtr loaded(loaded_raw);
  if (loaded) {
    FeaturesPtr again = extract(loaded.get(), train_meshes[0].get());
    const Extracted e = fetch(again.get());
    CHECK(e.data == ea.data && e.vertices == ea.vertices, "a loaded model gives the same features bit for bit");
  }
  std::remove(path.c_str());
  LdfModel* foreign = nullptr;
  const LdfStatus refused = ldf_model_load("model_test_pose0.ply", &foreign);
  CHECK(refused == LDF_ERR_FORMAT && foreign == nullptr, "a PLY file is refused as a model: " + last_error());

  // ---- one model, two threads, one fresh mesh -------------------------------------------
  OMesh third;
  CHECK(load(third, "model_test_pose2.ply"), "OpenMesh reads pose 2 again");
  MeshPtr fresh = make_mesh(arrays_from(third));
  std::vector<LdfFeatures*> out(2, nullptr);
  std::vector<LdfStatus> st(2, -1);
  {
    std::vector<std::thread> ts;
    for (size_t t = 0; t < 2; ++t)
      ts.emplace_back([&, t] { st[t] = ldf_extract(model.get(), fresh.get(), nullptr, &out[t]); });
    for (auto& t : ts) t.join();
  }
  FeaturesPtr t1(out[0]), t2(out[1]);
  CHECK(st[0] == LDF_OK && st[1] == LDF_OK, "both threads extract");
  if (t1 && t2) {
    const Extracted e1 = fetch(t1.get()), e2 = fetch(t2.get());
    CHECK(e1.data == e2.data && e1.vertices == e2.vertices, "two threads sharing the model agree bit for bit");
    FeaturesPtr serial = extract(model.get(), train_meshes[2].get());
    const Extracted e3 = fetch(serial.get());
    CHECK(e3.data == e1.data && e3.vertices == e1.vertices,
          "the same as one thread on the mesh the model was trained on");
  }
  for (int s = 0; s < 3; ++s) std::remove(("model_test_pose" + std::to_string(s) + ".ply").c_str());
  std::remove("model_test_moved.ply");
  std::printf("    total %.2f s\n", seconds_since(t0));
  return summary(argv[0]);
}
