// Cleaning: degenerate, duplicate and stray elements, and a second component, around a
// real mesh (sphere.off, loaded with OpenMesh).
//
// OpenMesh cannot hold a face (i, i, j) (its add_face refuses it, checked below), so
// no file can carry one through OpenMesh to libldf: the junk is added to the arrays in
// memory. The junk vertices go *first*, so the sphere's vertices are renumbered by the
// caller and libldf's map back to the caller's numbering is exercised.
#include "openmesh_util.hpp"

using namespace ldft;

int main() {
  std::printf("degenerate / duplicate / stray elements around sphere.off\n");
  OMesh mesh;
  if (!CHECK(load(mesh, data_path("sphere.off")), "OpenMesh reads sphere.off")) return summary("test_degenerate");

  {  // Why this case is built in memory.
    OMesh copy = mesh;
    auto v0 = copy.vertex_handle(0), v1 = copy.vertex_handle(1);
    std::printf("  (OpenMesh is expected to complain about the next face on its error stream)\n");
    auto fh = copy.add_face(v0, v0, v1);
    CHECK(!fh.is_valid(), "OpenMesh add_face(v0, v0, v1) refuses the (i, i, j) face");
  }

  const Arrays clean = arrays_from(mesh);
  const uint32_t nv0 = static_cast<uint32_t>(clean.nv());
  const size_t nt0 = clean.nt();
  constexpr uint32_t off = 4;  // junk vertices in front

  Arrays a;
  // 0: stray vertex, used by nothing. 1..3: collinear, used only by a zero-area triangle.
  a.xyz = {0, 0, 5, 3, 0, 0, 4, 0, 0, 5, 0, 0};
  a.xyz.insert(a.xyz.end(), clean.xyz.begin(), clean.xyz.end());
  // A small tetrahedron far away: a second, smaller component.
  const uint32_t t0 = off + nv0;
  const double tet[] = {10, 0, 0, 10.1, 0, 0, 10, 0.1, 0, 10, 0, 0.1};
  a.xyz.insert(a.xyz.end(), std::begin(tet), std::end(tet));
  const uint32_t s0 = clean.tri[0] + off, s1 = clean.tri[1] + off, s2 = clean.tri[2] + off;

  enum Kind { SPHERE, REPEATED, ZERO, DUP, OTHER };
  std::vector<Kind> kind;
  auto add = [&](uint32_t i, uint32_t j, uint32_t k, Kind what) {
    a.tri.insert(a.tri.end(), {i, j, k});
    kind.push_back(what);
  };
  add(off + 5, off + 5, off + 6, REPEATED);  // (i, i, j)
  add(1, 2, 3, ZERO);                        // collinear corners
  for (size_t t = 0; t < nt0; ++t) {
    add(clean.tri[3 * t] + off, clean.tri[3 * t + 1] + off, clean.tri[3 * t + 2] + off, SPHERE);
    if (t == 100) {  // the other component, in the middle of the list
      add(t0, t0 + 2, t0 + 1, OTHER);
      add(t0, t0 + 1, t0 + 3, OTHER);
      add(t0 + 1, t0 + 2, t0 + 3, OTHER);
      add(t0, t0 + 3, t0 + 2, OTHER);
    }
  }
  add(s2, s1, s0, DUP);  // the first sphere triangle again, flipped
  add(off + 7, off + 7, off + 7, REPEATED);

  MeshPtr mc = make_mesh(clean);
  MeshPtr mj = make_mesh(a);
  if (!mc || !mj) return summary("test_degenerate");
  const Results rc = fetch(mc.get()), rj = fetch(mj.get());
  const LdfMeshReport& rep = rj.report;

  CHECK(rep.input_vertices == a.nv() && rep.input_triangles == a.nt(), "input counts include the junk");
  CHECK(rep.vertices == nv0 && rep.triangles == nt0, "working mesh == the sphere (642 / 1280)");
  CHECK(rep.repeated_index_triangles == 2, "2 repeated-index triangles");
  CHECK(rep.zero_area_triangles == 1, "1 zero-area triangle");
  CHECK(rep.duplicate_triangles == 1, "1 duplicate (flipped copy)");
  CHECK(rep.unreferenced_vertices == 4, "4 unreferenced vertices (stray + zero-area corners)");
  CHECK(rep.components == 2, "2 components among valid triangles");
  CHECK(rep.dropped_component_vertices == 4 && rep.dropped_component_triangles == 4,
        "tetrahedron dropped: 4 vertices, 4 triangles");
  CHECK(rep.boundary_edges == 0 && rep.boundary_loops == 0 && rep.euler_characteristic == 2,
        "working mesh closed, chi = 2");

  bool ts = true;
  for (size_t t = 0; t < a.nt(); ++t) {
    const uint8_t want[] = {LDF_TRIANGLE_KEPT, LDF_TRIANGLE_REPEATED_INDEX, LDF_TRIANGLE_ZERO_AREA,
                            LDF_TRIANGLE_DUPLICATE, LDF_TRIANGLE_OTHER_COMPONENT};
    ts = ts && rj.tstatus[t] == want[kind[t]];
    ts = ts && (kind[t] == SPHERE ? rj.tri_areas[t] > 0 : std::isnan(rj.tri_areas[t]));
  }
  CHECK(ts, "per-triangle status codes and NaN areas of dropped triangles");
  bool vs = true;
  for (uint32_t v = 0; v < a.nv(); ++v) {
    uint8_t want = v < off ? LDF_VERTEX_UNREFERENCED : v < t0 ? LDF_VERTEX_KEPT : LDF_VERTEX_OTHER_COMPONENT;
    vs = vs && rj.vstatus[v] == want;
  }
  CHECK(vs, "per-vertex status codes");

  // The working mesh is the clean sphere: every result equals the clean build's, shifted.
  CHECK(rj.area == rc.area, "area == clean sphere's (" + num(rj.area) + ")");
  bool bb = true;
  for (int k = 0; k < 3; ++k) bb = bb && rj.bb_min[k] == rc.bb_min[k] && rj.bb_max[k] == rc.bb_max[k];
  CHECK(bb, "bounding box ignores the stray, zero-area and tetrahedron vertices");
  CHECK(rj.nnz == rc.nnz, "same nnz as the clean sphere (" + std::to_string(rc.nnz) + ")");
  bool same_l = true, same_m = true;
  for (uint32_t i = 0; i < a.nv(); ++i) {
    const bool kept = i >= off && i < t0;
    if (!kept) {
      same_l = same_l && rj.row_ptr[i] == rj.row_ptr[i + 1];
      same_m = same_m && std::isnan(rj.mass[i]);
      continue;
    }
    const uint32_t ci = i - off;
    same_l = same_l && (rj.row_ptr[i + 1] - rj.row_ptr[i]) == (rc.row_ptr[ci + 1] - rc.row_ptr[ci]);
    for (size_t k = rc.row_ptr[ci]; k < rc.row_ptr[ci + 1]; ++k)
      same_l = same_l && rj.L(i, rc.col_idx[k] + off) == rc.values[k];
    same_m = same_m && rj.mass[i] == rc.mass[ci];
  }
  CHECK(same_l, "L in the caller's numbering == clean L shifted by 4; left-out rows empty");
  CHECK(same_m, "M == clean M shifted by 4; NaN on left-out vertices");

  // Only junk: nothing usable.
  Arrays junk;
  junk.xyz = {0, 0, 0, 1, 0, 0, 2, 0, 0};
  junk.tri = {0, 1, 2, 0, 0, 1};
  LdfMesh* none = reinterpret_cast<LdfMesh*>(0x1);
  LdfStatus st = ldf_mesh_new(junk.xyz.data(), junk.nv(), junk.tri.data(), junk.nt(), &none);
  CHECK(st == LDF_ERR_INVALID_MESH, std::string("no usable triangle -> ") + ldf_status_name(st) + ": " + last_error());
  CHECK(none == reinterpret_cast<LdfMesh*>(0x1), "*out untouched on failure");

  return summary("test_degenerate");
}
