// Correspondence between two shapes with a trained libldf model, for OpenMesh users:
// loads two meshes with OpenMesh, extracts local deep features at the model's feature
// points of each, matches them (nearest features, then the orientation test that tells
// left from right), grows the matches into dense maps (every vertex, ldf_match_dense),
// and writes both meshes coloured so that corresponding points share a colour (open
// them side by side in MeshLab) and the map as text.
//
//   match_openmesh model.ldf a.ply b.ply out_prefix
//     -> out_prefix_a.ply:   every vertex of A coloured by its position (normalized x,
//                            y, z of A's bounding box -> red, green, blue)
//        out_prefix_b.ply:   every vertex of B coloured as its image on A (the dense
//                            map from B to A)
//        out_prefix_map.txt: line i: the vertex of B that vertex i of A maps to
//                            (the dense map from A to B; -1 for a vertex left out)
//
// A model comes from ldf_model_train (or ldf_model_save after training in your own
// program). The pattern to copy: OpenMesh points and faces -> two flat, row-major arrays
// -> ldf_mesh_new; libldf's vertex ids in and out are OpenMesh's (vh.idx()).
#include <OpenMesh/Core/IO/MeshIO.hh>  // before the mesh headers, to register the readers
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <ldf.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <limits>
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

// Every libldf handle freed on every path.
struct Free {
  void operator()(LdfMesh* p) const { ldf_mesh_free(p); }
  void operator()(LdfModel* p) const { ldf_model_free(p); }
  void operator()(LdfFeatures* p) const { ldf_features_free(p); }
  void operator()(LdfMatches* p) const { ldf_matches_free(p); }
  void operator()(LdfDenseMap* p) const { ldf_dense_map_free(p); }
};
template <class T>
using Handle = std::unique_ptr<T, Free>;

static Mesh read(const std::string& path) {
  Mesh om;
  if (!OpenMesh::IO::read_mesh(om, path)) throw std::runtime_error("OpenMesh could not read " + path);
  return om;
}

// OpenMesh -> flat arrays (x0 y0 z0 x1 ..., three 0-based indices per triangle) -> LdfMesh.
static Handle<LdfMesh> to_ldf(const Mesh& om) {
  std::vector<double> xyz;
  std::vector<uint32_t> tri;
  xyz.reserve(3 * om.n_vertices());
  for (auto vh : om.vertices()) {
    const auto& p = om.point(vh);
    xyz.insert(xyz.end(), {p[0], p[1], p[2]});
  }
  for (auto fh : om.faces())
    for (auto vh : om.fv_range(fh)) tri.push_back(static_cast<uint32_t>(vh.idx()));
  LdfMesh* raw = nullptr;
  LDF_CHECK(ldf_mesh_new(xyz.data(), om.n_vertices(), tri.data(), om.n_faces(), &raw));
  return Handle<LdfMesh>(raw);
}

static Handle<LdfFeatures> features(const LdfModel* model, const LdfMesh* mesh) {
  LdfFeatures* raw = nullptr;
  // NULL params: local deep features at the model's farthest point samples, with the
  // geometry (geodesic distances, normals) that spectral matching and the orientation
  // test need.
  LDF_CHECK(ldf_extract(model, mesh, nullptr, &raw));
  return Handle<LdfFeatures>(raw);
}

using Rgb = std::array<unsigned char, 3>;

// A smooth colour per vertex: its position in the mesh's bounding box as red, green, blue.
static std::vector<Rgb> position_colours(const Mesh& om) {
  Mesh::Point lo(std::numeric_limits<double>::max()), hi(-std::numeric_limits<double>::max());
  for (auto vh : om.vertices()) {
    lo.minimize(om.point(vh));
    hi.maximize(om.point(vh));
  }
  std::vector<Rgb> c(om.n_vertices());
  for (auto vh : om.vertices()) {
    const auto& p = om.point(vh);
    for (int k = 0; k < 3; ++k) {
      const double t = hi[k] > lo[k] ? (p[k] - lo[k]) / (hi[k] - lo[k]) : 0.5;
      c[static_cast<size_t>(vh.idx())][k] = static_cast<unsigned char>(40 + 215 * t);
    }
  }
  return c;
}

static void write_coloured(Mesh& om, const std::vector<Rgb>& colours, const std::string& path) {
  om.request_vertex_colors();
  for (auto vh : om.vertices()) {
    const Rgb& c = colours[static_cast<size_t>(vh.idx())];
    om.set_color(vh, Mesh::Color(c[0], c[1], c[2]));
  }
  OpenMesh::IO::Options opt = OpenMesh::IO::Options::Binary | OpenMesh::IO::Options::VertexColor;
  if (!OpenMesh::IO::write_mesh(om, path, opt)) throw std::runtime_error("OpenMesh could not write " + path);
}

// The dense map from `from` to `to` with the defaults (the features' matches refined
// into a functional map, ZoomOut to 100 basis functions): per vertex of `from` (its
// OpenMesh id), a vertex of `to` or LDF_DENSE_LEFT_OUT.
static std::vector<uint32_t> dense(const LdfMesh* from, const LdfFeatures* f_from, const LdfMesh* to,
                                   const LdfFeatures* f_to) {
  LdfDenseMap* raw = nullptr;
  LDF_CHECK(ldf_match_dense(from, f_from, to, f_to, nullptr, &raw));
  Handle<LdfDenseMap> map(raw);
  std::vector<uint32_t> target(ldf_dense_map_count(map.get()));
  LDF_CHECK(ldf_dense_map_get(map.get(), target.data(), nullptr, target.size()));
  return target;
}

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: %s MODEL A_MESH B_MESH OUT_PREFIX\n", argv[0]);
    return 2;
  }
  try {
    Mesh a = read(argv[2]), b = read(argv[3]);
    Handle<LdfMesh> ma = to_ldf(a), mb = to_ldf(b);
    LdfModel* raw_model = nullptr;
    LDF_CHECK(ldf_model_load(argv[1], &raw_model));
    Handle<LdfModel> model(raw_model);

    Handle<LdfFeatures> fa = features(model.get(), ma.get()), fb = features(model.get(), mb.get());
    LdfMatchParams mp;
    LDF_CHECK(ldf_match_params_default(&mp));
    // The defaults: raw matches refined by the orientation test (mp.orient = 1), which
    // breaks the left-right ambiguity of intrinsic features.
    LdfMatches* raw_matches = nullptr;
    LDF_CHECK(ldf_match(fa.get(), fb.get(), &mp, &raw_matches));
    Handle<LdfMatches> matches(raw_matches);

    // Source vertex on A, target vertex on B (both OpenMesh ids), confidence in [0, 1].
    const size_t n = ldf_matches_count(matches.get());
    std::vector<uint32_t> src(n), dst(n);
    std::vector<double> conf(n);
    LDF_CHECK(ldf_matches_get(matches.get(), src.data(), dst.data(), conf.data(), n));
    double mean = 0;
    for (double c : conf) mean += c;
    std::printf("%s: %zu feature points; %s: %zu feature points\n", argv[2], ldf_features_count(fa.get()),
                argv[3], ldf_features_count(fb.get()));
    std::printf("%zu matches, mean confidence %.3f\n", n, n ? mean / double(n) : 0.0);

    // A's colours; every vertex of B takes the colour of its image on A.
    const std::vector<Rgb> colour_a = position_colours(a);
    const std::vector<uint32_t> a_to_b = dense(ma.get(), fa.get(), mb.get(), fb.get());
    const std::vector<uint32_t> b_to_a = dense(mb.get(), fb.get(), ma.get(), fa.get());
    std::vector<Rgb> colour_b(b.n_vertices(), Rgb{128, 128, 128});
    for (size_t v = 0; v < b_to_a.size(); ++v)
      if (b_to_a[v] != LDF_DENSE_LEFT_OUT) colour_b[v] = colour_a[b_to_a[v]];
    std::printf("dense maps: %zu vertices of A to B, %zu of B to A\n", a_to_b.size(), b_to_a.size());
    const std::string prefix = argv[4];
    write_coloured(a, colour_a, prefix + "_a.ply");
    write_coloured(b, colour_b, prefix + "_b.ply");
    const std::string map_path = prefix + "_map.txt";
    std::FILE* out = std::fopen(map_path.c_str(), "w");
    if (!out) throw std::runtime_error("cannot write " + map_path);
    for (uint32_t t : a_to_b) std::fprintf(out, "%lld\n", t == LDF_DENSE_LEFT_OUT ? -1LL : (long long)t);
    if (std::fclose(out) != 0) throw std::runtime_error("cannot write " + map_path);
    std::printf("wrote %s_a.ply, %s_b.ply and %s\n", prefix.c_str(), prefix.c_str(), map_path.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "match_openmesh: %s\n", e.what());
    return 1;
  }
  return 0;
}
