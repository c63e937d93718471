// Shared helpers for the libldf C++ tests: a tiny assertion helper, a RAII handle, the
// fetch of every result of an LdfMesh, and reference values computed here, in the test,
// from the caller's arrays alone (never from libldf).
#pragma once

#include <ldf.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <memory>
#include <numeric>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace ldft {

// ---- assertions ---------------------------------------------------------------------
inline int& failures() {
  static int n = 0;
  return n;
}
inline int& checks() {
  static int n = 0;
  return n;
}

inline bool check(bool ok, const std::string& what, const char* file, int line) {
  ++checks();
  if (ok) {
    std::printf("  ok    %s\n", what.c_str());
  } else {
    ++failures();
    std::printf("  FAIL  %s   (%s:%d)\n", what.c_str(), file, line);
  }
  std::fflush(stdout);
  return ok;
}

inline std::string num(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

inline bool close(double a, double b, double rel, double abs_tol = 0.0) {
  return std::fabs(a - b) <= std::max(abs_tol, rel * std::max(std::fabs(a), std::fabs(b)));
}

// The last error message of this thread, as a std::string.
inline std::string last_error() {
  size_t need = ldf_last_error(nullptr, 0);
  std::string s(need, '\0');
  ldf_last_error(&s[0], s.size());
  s.resize(need ? need - 1 : 0);
  return s;
}

inline int summary(const char* name) {
  std::printf("%s: %d checks, %d failed\n", name, checks(), failures());
  return failures() == 0 ? 0 : 1;
}

}  // namespace ldft

#define CHECK(cond, what) ::ldft::check((cond), std::string(what) + "  [" #cond "]", __FILE__, __LINE__)
#define CHECK_CLOSE(a, b, rel, what)                                                        \
  ::ldft::check(::ldft::close((a), (b), (rel)),                                             \
                std::string(what) + ": " + ::ldft::num(a) + " vs " + ::ldft::num(b),        \
                __FILE__, __LINE__)
// A libldf call that must succeed; prints the status name and message when it does not.
#define CHECK_OK(call)                                                                      \
  do {                                                                                      \
    LdfStatus st_ = (call);                                                                 \
    ::ldft::check(st_ == LDF_OK,                                                            \
                  std::string(#call) + " -> " + ldf_status_name(st_) +                     \
                      (st_ == LDF_OK ? "" : " (" + ::ldft::last_error() + ")"),             \
                  __FILE__, __LINE__);                                                      \
  } while (0)

namespace ldft {

struct MeshDeleter {
  void operator()(LdfMesh* m) const { ldf_mesh_free(m); }
};
using MeshPtr = std::unique_ptr<LdfMesh, MeshDeleter>;

// The caller's arrays, row-major, as libldf takes them.
struct Arrays {
  std::vector<double> xyz;       // 3 per vertex
  std::vector<uint32_t> tri;     // 3 per triangle
  size_t nv() const { return xyz.size() / 3; }
  size_t nt() const { return tri.size() / 3; }
  std::vector<float> xyz_f32() const { return std::vector<float>(xyz.begin(), xyz.end()); }
};

inline MeshPtr make_mesh(const Arrays& a) {
  LdfMesh* m = nullptr;
  CHECK_OK(ldf_mesh_new(a.xyz.data(), a.nv(), a.tri.data(), a.nt(), &m));
  return MeshPtr(m);
}

inline MeshPtr make_mesh_f32(const Arrays& a) {
  std::vector<float> f = a.xyz_f32();
  LdfMesh* m = nullptr;
  CHECK_OK(ldf_mesh_new_f32(f.data(), a.nv(), a.tri.data(), a.nt(), &m));
  return MeshPtr(m);
}

// Everything libldf says about a mesh, fetched through the C API.
struct Results {
  LdfMeshReport report{};
  std::vector<uint8_t> vstatus, tstatus;
  double area = 0, mean_edge = 0;
  double bb_min[3] = {0, 0, 0}, bb_max[3] = {0, 0, 0};
  std::vector<double> tri_areas, mass;
  size_t nnz = 0;
  std::vector<size_t> row_ptr;
  std::vector<uint32_t> col_idx;
  std::vector<double> values;

  // L(i, j) from the CSR arrays (0 when not stored).
  double L(uint32_t i, uint32_t j) const {
    auto b = col_idx.begin() + static_cast<std::ptrdiff_t>(row_ptr[i]);
    auto e = col_idx.begin() + static_cast<std::ptrdiff_t>(row_ptr[i + 1]);
    auto it = std::lower_bound(b, e, j);
    return (it != e && *it == j) ? values[static_cast<size_t>(it - col_idx.begin())] : 0.0;
  }
  bool stored(uint32_t i, uint32_t j) const {
    auto b = col_idx.begin() + static_cast<std::ptrdiff_t>(row_ptr[i]);
    auto e = col_idx.begin() + static_cast<std::ptrdiff_t>(row_ptr[i + 1]);
    return std::binary_search(b, e, j);
  }
  // x^T L x.
  double quad(const std::vector<double>& x) const {
    double s = 0;
    for (size_t i = 0; i + 1 < row_ptr.size(); ++i)
      for (size_t k = row_ptr[i]; k < row_ptr[i + 1]; ++k) s += x[i] * values[k] * x[col_idx[k]];
    return s;
  }
};

inline Results fetch(const LdfMesh* m) {
  Results r;
  CHECK_OK(ldf_mesh_report(m, &r.report, sizeof r.report));
  const size_t nv = ldf_mesh_vertex_count(m), nt = ldf_mesh_triangle_count(m);
  r.vstatus.assign(nv, 0xff);
  r.tstatus.assign(nt, 0xff);
  CHECK_OK(ldf_mesh_vertex_status(m, r.vstatus.data(), r.vstatus.size()));
  CHECK_OK(ldf_mesh_triangle_status(m, r.tstatus.data(), r.tstatus.size()));
  CHECK_OK(ldf_mesh_area(m, &r.area));
  CHECK_OK(ldf_mesh_mean_edge_length(m, &r.mean_edge));
  CHECK_OK(ldf_mesh_bounding_box(m, r.bb_min, r.bb_max));
  r.tri_areas.assign(nt, -1.0);
  CHECK_OK(ldf_mesh_triangle_areas(m, r.tri_areas.data(), r.tri_areas.size()));
  CHECK_OK(ldf_mesh_stiffness_nnz(m, &r.nnz));
  r.row_ptr.assign(nv + 1, 0);
  r.col_idx.assign(r.nnz, 0);
  r.values.assign(r.nnz, 0.0);
  CHECK_OK(ldf_mesh_stiffness_csr(m, r.row_ptr.data(), r.row_ptr.size(), r.col_idx.data(), r.values.data(), r.nnz));
  r.mass.assign(nv, -1.0);
  CHECK_OK(ldf_mesh_mass(m, r.mass.data(), r.mass.size()));
  return r;
}

// ---- reference values, computed from the arrays only --------------------------------
using V3 = std::array<double, 3>;
inline V3 sub(const V3& a, const V3& b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
inline double dot(const V3& a, const V3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
inline V3 cross(const V3& a, const V3& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline double norm(const V3& a) { return std::sqrt(dot(a, a)); }
inline V3 point(const Arrays& a, uint32_t v) { return {a.xyz[3 * v], a.xyz[3 * v + 1], a.xyz[3 * v + 2]}; }
inline double triangle_area(const Arrays& a, size_t t) {
  V3 p = point(a, a.tri[3 * t]), q = point(a, a.tri[3 * t + 1]), r = point(a, a.tri[3 * t + 2]);
  return 0.5 * norm(cross(sub(q, p), sub(r, p)));
}
// cot of the angle at corner c between c->a and c->b.
inline double cot_at(const V3& c, const V3& a, const V3& b) {
  V3 u = sub(a, c), v = sub(b, c);
  return dot(u, v) / norm(cross(u, v));
}

// What the test expects of the working mesh, for meshes of valid triangles (the
// degenerate test adds its own expectations on top).
struct Reference {
  size_t components = 0;
  std::vector<bool> tri_kept;    // in the largest component (by area)
  std::vector<bool> vert_used;   // used by any triangle
  std::vector<bool> vert_kept;   // used by a kept triangle
  size_t kept_vertices = 0, kept_triangles = 0, edges = 0, unreferenced = 0;
  size_t other_vertices = 0, other_triangles = 0;
  double area = 0;
  V3 bb_min{}, bb_max{};
  std::vector<std::pair<uint32_t, uint32_t>> edge_list;  // unique edges (i < j) of kept triangles
  long long euler() const {
    return static_cast<long long>(kept_vertices) - static_cast<long long>(edges) +
           static_cast<long long>(kept_triangles);
  }
};

inline Reference reference(const Arrays& a) {
  Reference ref;
  const size_t nv = a.nv(), nt = a.nt();
  // Union-find over vertices: triangles sharing a vertex are connected.
  std::vector<uint32_t> parent(nv);
  std::iota(parent.begin(), parent.end(), 0u);
  auto find = [&](uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  ref.vert_used.assign(nv, false);
  for (size_t t = 0; t < nt; ++t) {
    uint32_t i = a.tri[3 * t], j = a.tri[3 * t + 1], k = a.tri[3 * t + 2];
    parent[find(i)] = find(j);
    parent[find(j)] = find(k);
    ref.vert_used[i] = ref.vert_used[j] = ref.vert_used[k] = true;
  }
  std::map<uint32_t, double> comp_area;
  for (size_t t = 0; t < nt; ++t) comp_area[find(a.tri[3 * t])] += triangle_area(a, t);
  ref.components = comp_area.size();
  uint32_t keep = 0;
  double best = -1;
  for (auto& kv : comp_area)
    if (kv.second > best) best = kv.second, keep = kv.first;

  ref.tri_kept.assign(nt, false);
  ref.vert_kept.assign(nv, false);
  std::set<std::pair<uint32_t, uint32_t>> edges;
  for (size_t t = 0; t < nt; ++t) {
    if (find(a.tri[3 * t]) != keep) {
      ++ref.other_triangles;
      continue;
    }
    ref.tri_kept[t] = true;
    ++ref.kept_triangles;
    ref.area += triangle_area(a, t);
    for (int c = 0; c < 3; ++c) {
      uint32_t i = a.tri[3 * t + c], j = a.tri[3 * t + (c + 1) % 3];
      ref.vert_kept[i] = true;
      edges.insert({std::min(i, j), std::max(i, j)});
    }
  }
  ref.edges = edges.size();
  ref.edge_list.assign(edges.begin(), edges.end());
  ref.bb_min = {INFINITY, INFINITY, INFINITY};
  ref.bb_max = {-INFINITY, -INFINITY, -INFINITY};
  for (uint32_t v = 0; v < nv; ++v) {
    if (!ref.vert_used[v]) {
      ++ref.unreferenced;
    } else if (!ref.vert_kept[v]) {
      ++ref.other_vertices;
    } else {
      ++ref.kept_vertices;
      for (int k = 0; k < 3; ++k) {
        ref.bb_min[k] = std::min(ref.bb_min[k], a.xyz[3 * v + k]);
        ref.bb_max[k] = std::max(ref.bb_max[k], a.xyz[3 * v + k]);
      }
    }
  }
  return ref;
}

// Checks that hold for every mesh: the results against the reference, and the
// properties of L and M. `label` prefixes every message.
inline void check_common(const std::string& label, const Arrays& a, const Reference& ref,
                         const Results& r) {
  const LdfMeshReport& rep = r.report;
  CHECK(rep.input_vertices == a.nv(), label + ": report.input_vertices == " + std::to_string(a.nv()));
  CHECK(rep.input_triangles == a.nt(), label + ": report.input_triangles == " + std::to_string(a.nt()));
  CHECK(rep.vertices == ref.kept_vertices, label + ": report.vertices == " + std::to_string(ref.kept_vertices));
  CHECK(rep.triangles == ref.kept_triangles, label + ": report.triangles == " + std::to_string(ref.kept_triangles));
  CHECK(rep.components == ref.components, label + ": report.components == " + std::to_string(ref.components));
  CHECK(rep.unreferenced_vertices == ref.unreferenced,
        label + ": report.unreferenced_vertices == " + std::to_string(ref.unreferenced));
  CHECK(rep.dropped_component_triangles == ref.other_triangles, label + ": dropped_component_triangles");
  CHECK(rep.dropped_component_vertices == ref.other_vertices, label + ": dropped_component_vertices");
  CHECK(rep.edges == ref.edges, label + ": report.edges == " + std::to_string(ref.edges));
  CHECK(rep.euler_characteristic == ref.euler(),
        label + ": euler_characteristic V-E+F == " + std::to_string(ref.euler()));
  CHECK(ldf_mesh_vertex_count(nullptr) == 0, label + ": vertex_count(NULL) == 0");

  CHECK_CLOSE(r.area, ref.area, 1e-12, label + ": ldf_mesh_area == sum of kept triangle areas");
  double sum_tri = 0;
  bool tri_ok = true, tri_nan_ok = true;
  for (size_t t = 0; t < a.nt(); ++t) {
    if (ref.tri_kept[t]) {
      tri_ok = tri_ok && close(r.tri_areas[t], triangle_area(a, t), 1e-12);
      sum_tri += r.tri_areas[t];
    } else {
      tri_nan_ok = tri_nan_ok && std::isnan(r.tri_areas[t]);
    }
  }
  CHECK(tri_ok, label + ": per-triangle areas match the test's cross products");
  CHECK(tri_nan_ok, label + ": dropped triangles have NaN area");
  CHECK_CLOSE(sum_tri, r.area, 1e-12, label + ": sum of ldf_mesh_triangle_areas == area");
  for (int k = 0; k < 3; ++k) {
    CHECK(r.bb_min[k] == ref.bb_min[k] && r.bb_max[k] == ref.bb_max[k],
          label + ": bounding box axis " + std::to_string(k) + " [" + num(r.bb_min[k]) + ", " +
              num(r.bb_max[k]) + "] over kept vertices");
  }
  double edge_sum = 0;
  for (auto& e : ref.edge_list) edge_sum += norm(sub(point(a, e.first), point(a, e.second)));
  CHECK_CLOSE(r.mean_edge, edge_sum / static_cast<double>(ref.edge_list.size()), 1e-12,
              label + ": mean edge length");

  // Status arrays.
  bool vs = true, ts = true;
  for (size_t v = 0; v < a.nv(); ++v) {
    uint8_t want = !ref.vert_used[v] ? LDF_VERTEX_UNREFERENCED
                   : ref.vert_kept[v] ? LDF_VERTEX_KEPT
                                      : LDF_VERTEX_OTHER_COMPONENT;
    vs = vs && r.vstatus[v] == want;
  }
  for (size_t t = 0; t < a.nt(); ++t)
    ts = ts && r.tstatus[t] == (ref.tri_kept[t] ? LDF_TRIANGLE_KEPT : LDF_TRIANGLE_OTHER_COMPONENT);
  CHECK(vs, label + ": vertex status array (kept / unreferenced / other component)");
  CHECK(ts, label + ": triangle status array (kept / other component)");

  // ---- operators ----
  const size_t n = a.nv();
  CHECK(r.row_ptr.size() == n + 1 && r.row_ptr[0] == 0 && r.row_ptr[n] == r.nnz,
        label + ": CSR row_ptr has n+1 entries from 0 to nnz");
  CHECK(r.nnz == ref.kept_vertices + 2 * ref.edges,
        label + ": nnz == kept vertices + 2 * edges (" + std::to_string(r.nnz) + ")");
  double max_abs = 0;
  for (double v : r.values) max_abs = std::max(max_abs, std::fabs(v));
  bool sorted = true, rows_zero = true, diag_ok = true, sym = true, empty_left_out = true;
  double worst_row = 0;
  for (uint32_t i = 0; i < n; ++i) {
    double s = 0;
    for (size_t k = r.row_ptr[i]; k < r.row_ptr[i + 1]; ++k) {
      if (k > r.row_ptr[i] && r.col_idx[k] <= r.col_idx[k - 1]) sorted = false;
      s += r.values[k];
      if (r.col_idx[k] != i && r.L(r.col_idx[k], i) != r.values[k]) sym = false;
    }
    if (ref.vert_kept[i]) {
      diag_ok = diag_ok && r.L(i, i) > 0 && r.stored(i, i);
      worst_row = std::max(worst_row, std::fabs(s));
    } else {
      empty_left_out = empty_left_out && r.row_ptr[i] == r.row_ptr[i + 1];
    }
  }
  rows_zero = worst_row <= 1e-12 * max_abs;
  CHECK(sorted, label + ": CSR columns ascending within rows");
  CHECK(rows_zero, label + ": rows of L sum to 0 (worst |row sum| " + num(worst_row) + ", max |L| " + num(max_abs) + ")");
  CHECK(sym, label + ": L symmetric (L_ij == L_ji exactly)");
  CHECK(diag_ok, label + ": diagonal of L stored and > 0 on kept vertices");
  CHECK(empty_left_out, label + ": rows of left-out vertices are empty");

  // Independent cotangent formula on every edge: L_ij = -(cot a + cot b) / 2, where a and
  // b are the angles opposite the edge in its (one or two) triangles.
  std::map<std::pair<uint32_t, uint32_t>, double> cot_sum;
  for (size_t t = 0; t < a.nt(); ++t) {
    if (!ref.tri_kept[t]) continue;
    for (int c = 0; c < 3; ++c) {
      uint32_t o = a.tri[3 * t + c], i = a.tri[3 * t + (c + 1) % 3], j = a.tri[3 * t + (c + 2) % 3];
      cot_sum[{std::min(i, j), std::max(i, j)}] += cot_at(point(a, o), point(a, i), point(a, j));
    }
  }
  double worst_cot = 0;
  for (auto& kv : cot_sum) {
    double want = -kv.second / 2;
    worst_cot = std::max(worst_cot, std::fabs(r.L(kv.first.first, kv.first.second) - want));
  }
  CHECK(worst_cot <= 1e-10 * max_abs,
        label + ": L_ij == -(cot a + cot b)/2 on all " + std::to_string(cot_sum.size()) +
            " edges (worst error " + num(worst_cot) + ")");

  // Mass: a third of the incident triangle areas, NaN where left out, summing to the area.
  std::vector<double> m_ref(n, 0.0);
  for (size_t t = 0; t < a.nt(); ++t)
    if (ref.tri_kept[t])
      for (int c = 0; c < 3; ++c) m_ref[a.tri[3 * t + c]] += triangle_area(a, t) / 3;
  bool mass_ok = true;
  double msum = 0;
  for (size_t v = 0; v < n; ++v) {
    if (ref.vert_kept[v]) {
      mass_ok = mass_ok && close(r.mass[v], m_ref[v], 1e-12) && r.mass[v] > 0;
      msum += r.mass[v];
    } else {
      mass_ok = mass_ok && std::isnan(r.mass[v]);
    }
  }
  CHECK(mass_ok, label + ": M_ii == sum of incident areas / 3 (NaN for left-out vertices)");
  CHECK_CLOSE(msum, r.area, 1e-12, label + ": sum of M == area");

  // Dirichlet energy: constants are in the kernel, and the coordinate functions' energies
  // add up to twice the area (sum over triangles of sum_k cot_k |e_k|^2 / 2 = 2 A).
  std::vector<double> one(n, 0.0), xs[3];
  for (size_t v = 0; v < n; ++v) one[v] = ref.vert_kept[v] ? 1.0 : 0.0;
  double e_xyz = 0;
  for (int k = 0; k < 3; ++k) {
    xs[k].assign(n, 0.0);
    for (size_t v = 0; v < n; ++v) xs[k][v] = ref.vert_kept[v] ? a.xyz[3 * v + k] : 0.0;
    e_xyz += r.quad(xs[k]);
  }
  CHECK(std::fabs(r.quad(one)) <= 1e-12 * max_abs * static_cast<double>(n),
        label + ": 1^T L 1 == 0 (" + num(r.quad(one)) + ")");
  CHECK_CLOSE(e_xyz, 2 * r.area, 1e-9, label + ": x^T L x + y^T L y + z^T L z == 2 * area");
}

// f32 and f64 builds of the same mesh agree within single precision.
inline void check_f32_vs_f64(const std::string& label, const Results& d, const Results& f) {
  const LdfMeshReport &a = d.report, &b = f.report;
  CHECK(a.vertices == b.vertices && a.triangles == b.triangles && a.edges == b.edges &&
            a.components == b.components && a.boundary_edges == b.boundary_edges &&
            a.boundary_loops == b.boundary_loops && a.euler_characteristic == b.euler_characteristic,
        label + ": f32 report == f64 report");
  CHECK(d.vstatus == f.vstatus && d.tstatus == f.tstatus, label + ": f32 status arrays == f64");
  CHECK_CLOSE(f.area, d.area, 1e-5, label + ": f32 area ~ f64 area");
  for (int k = 0; k < 3; ++k) {
    CHECK(close(f.bb_min[k], d.bb_min[k], 1e-6, 1e-6) && close(f.bb_max[k], d.bb_max[k], 1e-6, 1e-6),
          label + ": f32 bbox axis " + std::to_string(k) + " ~ f64");
  }
  CHECK(d.row_ptr == f.row_ptr && d.col_idx == f.col_idx, label + ": f32 CSR pattern == f64 pattern");
  double max_abs = 0, worst = 0, worst_m = 0;
  for (double v : d.values) max_abs = std::max(max_abs, std::fabs(v));
  for (size_t k = 0; k < d.values.size() && k < f.values.size(); ++k)
    worst = std::max(worst, std::fabs(d.values[k] - f.values[k]));
  for (size_t v = 0; v < d.mass.size(); ++v)
    if (!std::isnan(d.mass[v])) worst_m = std::max(worst_m, std::fabs(d.mass[v] - f.mass[v]) / d.mass[v]);
  CHECK(worst <= 1e-4 * max_abs, label + ": f32 L values ~ f64 (worst " + num(worst) + ")");
  CHECK(worst_m <= 1e-5, label + ": f32 mass ~ f64 (worst relative " + num(worst_m) + ")");
}

}  // namespace ldft
