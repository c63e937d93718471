// OpenMesh side of the tests: a double-precision TriMesh, loading, the arrays for the
// C API, and OpenMesh's own boundary queries.
#pragma once

// MeshIO must come before the kernel headers so the readers get registered.
#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include <set>
#include <string>
#include <vector>

#include "ldf_test.hpp"

namespace ldft {

// Positions in double precision (OpenMesh's default Point is Vec3f).
struct DoubleTraits : OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
};
using OMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

inline std::string data_path(const std::string& name) { return std::string(LDF_TEST_DATA_DIR) + "/" + name; }

inline bool load(OMesh& mesh, const std::string& path) {
  OpenMesh::IO::Options opt;  // defaults: positions and faces only
  return OpenMesh::IO::read_mesh(mesh, path, opt);
}

// OpenMesh vertex and face handles are numbered in file order: copy them as they are.
inline Arrays arrays_from(const OMesh& mesh) {
  Arrays a;
  a.xyz.reserve(3 * mesh.n_vertices());
  for (auto vh : mesh.vertices()) {
    const auto& p = mesh.point(vh);
    a.xyz.insert(a.xyz.end(), {p[0], p[1], p[2]});
  }
  a.tri.reserve(3 * mesh.n_faces());
  for (auto fh : mesh.faces())
    for (auto vh : mesh.fv_range(fh)) a.tri.push_back(static_cast<uint32_t>(vh.idx()));
  return a;
}

// Boundary facts from OpenMesh's own queries, over the faces `keep` marks.
struct OmBoundary {
  size_t boundary_edges = 0, loops = 0, nonmanifold_vertices = 0;
};
inline OmBoundary boundary_of(const OMesh& mesh, const std::vector<bool>& keep) {
  OmBoundary b;
  auto kept = [&](OpenMesh::FaceHandle f) { return f.is_valid() && keep[static_cast<size_t>(f.idx())]; };
  // A boundary halfedge of the kept part: no face (OpenMesh's is_boundary) and its
  // opposite's face is kept.
  auto on_boundary = [&](OpenMesh::HalfedgeHandle h) {
    return mesh.is_boundary(h) && kept(mesh.face_handle(mesh.opposite_halfedge_handle(h)));
  };
  for (auto eh : mesh.edges()) {
    auto h0 = mesh.halfedge_handle(eh, 0), h1 = mesh.halfedge_handle(eh, 1);
    if (mesh.is_boundary(eh) && (on_boundary(h0) || on_boundary(h1))) ++b.boundary_edges;
  }
  std::set<int> seen;
  for (auto h : mesh.halfedges()) {
    if (!on_boundary(h) || seen.count(h.idx())) continue;
    ++b.loops;
    auto cur = h;
    do {  // next_halfedge of a boundary halfedge walks along the same hole
      seen.insert(cur.idx());
      cur = mesh.next_halfedge_handle(cur);
    } while (cur != h && !seen.count(cur.idx()));
  }
  for (auto vh : mesh.vertices())
    if (!mesh.is_isolated(vh) && !mesh.is_manifold(vh)) ++b.nonmanifold_vertices;
  return b;
}

}  // namespace ldft
