//! The mesh: built from the caller's arrays, validated, cleaned, immutable.
//!
//! # What cleaning does
//!
//! Refused outright (an [`Error`], no mesh): no vertices or no triangles, a non-finite
//! coordinate, a coordinate outside the accepted range (below), a triangle index `>= n`,
//! more than `u32::MAX` vertices, and a mesh where no triangle survives the steps below.
//!
//! # The accepted coordinate range
//! Every coordinate's magnitude is at most [`MAX_COORDINATE`] (1e30), and what the
//! triangles span (the largest side of their bounding box) is at least [`MIN_EXTENT`]
//! (1e-30). Within it, the squared areas the geometry computes (fourth powers of
//! lengths) stay far inside `f64`; outside it a mesh at scale 1e100 would have an
//! infinite area and one at 1e-100 only "zero-area" triangles. Refused with
//! [`Error::InvalidMesh`] and a message that gives the range: rescale such a mesh.
//!
//! Dropped, and reported per element ([`TriangleStatus`], [`VertexStatus`]) and in total
//! ([`MeshReport`]), in this order:
//! 1. triangles with a repeated index, such as `(i, i, j)`;
//! 2. zero-area triangles: collinear or coincident corners, in the relative sense of
//!    [`ZERO_AREA_RELATIVE`];
//! 3. duplicate triangles (same three vertices in any order or orientation; the first
//!    one is kept);
//! 4. every connected component but the largest by area (ties: more vertices, then the
//!    lowest vertex index). Each extra component would add a zero eigenvalue and make
//!    geodesic distances infinite, so spectral and geodesic work runs on one piece;
//! 5. vertices no remaining triangle uses.
//!
//! Kept and reported, not repaired: boundaries (edges with one triangle), non-manifold
//! edges (three or more triangles) and vertices (two or more separate fans),
//! inconsistently oriented neighbours. The cotangent operators are defined on all of
//! these. Not done: welding coincident vertices, filling holes, re-orienting triangles,
//! splitting non-manifold elements — each would change the caller's numbering or
//! topology behind their back.
//!
//! The working mesh numbers its vertices in the caller's order with the left-out ones
//! skipped; [`Mesh::to_input`] and [`Mesh::working_index`] map between the two, and
//! per-vertex results go back to the caller's numbering with NaN where a vertex was
//! left out ([`Mesh::scatter_to_input`]).

mod cache;
mod clean;
pub(crate) mod geometry;
pub mod io;
mod report;
mod topology;

use std::path::Path;

use crate::error::{Error, Result};

pub use clean::{MAX_COORDINATE, MIN_EXTENT};
pub use geometry::{BoundingBox, ZERO_AREA_RELATIVE};
pub use report::{MeshReport, TriangleStatus, VertexStatus};

use cache::Caches;
use clean::LEFT_OUT;
use geometry::Geometry;
use topology::Edges;

/// A cleaned triangle mesh with cached geometry. Immutable; `Send + Sync`.
pub struct Mesh {
    positions: Vec<[f64; 3]>,
    triangles: Vec<[u32; 3]>,
    to_input: Vec<u32>,
    from_input: Vec<u32>,
    vertex_status: Vec<VertexStatus>,
    triangle_status: Vec<TriangleStatus>,
    edges: Vec<[u32; 2]>,
    /// Per working triangle, the edge ids opposite its corners.
    triangle_edges: Vec<[u32; 3]>,
    geometry: Geometry,
    report: MeshReport,
    /// What the layers above cache per shape (operators, spectrum, geodesics), each in
    /// a slot of its own type ([`Mesh::cache`]).
    caches: Caches,
}

impl Mesh {
    /// Builds a mesh from `n x 3` row-major positions and `m x 3` row-major triangles.
    pub fn new(positions: &[f64], triangles: &[u32]) -> Result<Mesh> {
        let points = to_points(positions.len(), |k| positions[k])?;
        Self::from_points(points, triangles)
    }

    /// As [`Mesh::new`], from single-precision positions (widened to `f64`).
    pub fn from_f32(positions: &[f32], triangles: &[u32]) -> Result<Mesh> {
        let points = to_points(positions.len(), |k| positions[k] as f64)?;
        Self::from_points(points, triangles)
    }

    /// Reads an OFF, PLY or OBJ file (by extension) and builds the mesh from it, in the
    /// file's vertex numbering.
    pub fn read(path: impl AsRef<Path>) -> Result<Mesh> {
        let arrays = io::read_mesh(path.as_ref())?;
        Self::new(&arrays.positions, &arrays.triangles)
    }

    fn from_points(points: Vec<[f64; 3]>, triangles: &[u32]) -> Result<Mesh> {
        if !triangles.len().is_multiple_of(3) {
            return Err(Error::InvalidArgument(format!(
                "the triangle array holds {} indices, not a multiple of 3",
                triangles.len()
            )));
        }
        let tris: Vec<[u32; 3]> = triangles
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        clean::validate(&points, &tris)?;
        let cleaned = clean::clean(&points, &tris)?;
        let n = cleaned.positions.len();
        let (edges, nonmanifold_vertices) = rayon::join(
            || Edges::new(n, &cleaned.triangles),
            || topology::nonmanifold_vertex_count(n, &cleaned.triangles),
        );
        let geometry = Geometry::new(&cleaned.positions, &cleaned.triangles, &edges.pairs);
        let count_t = |s| cleaned.triangle_status.iter().filter(|&&x| x == s).count();
        let count_v = |s| cleaned.vertex_status.iter().filter(|&&x| x == s).count();
        let report = MeshReport {
            input_vertices: points.len(),
            input_triangles: tris.len(),
            vertices: n,
            triangles: cleaned.triangles.len(),
            repeated_index_triangles: count_t(TriangleStatus::RepeatedIndex),
            zero_area_triangles: count_t(TriangleStatus::ZeroArea),
            duplicate_triangles: count_t(TriangleStatus::Duplicate),
            unreferenced_vertices: count_v(VertexStatus::Unreferenced),
            components: cleaned.components,
            dropped_component_vertices: count_v(VertexStatus::OtherComponent),
            dropped_component_triangles: count_t(TriangleStatus::OtherComponent),
            edges: edges.pairs.len(),
            boundary_edges: edges.boundary_count(),
            boundary_loops: edges.boundary_loops(n),
            nonmanifold_edges: edges.nonmanifold_count(),
            nonmanifold_vertices,
            inconsistently_oriented_edges: edges.inconsistent,
            euler_characteristic: n as i64 - edges.pairs.len() as i64
                + cleaned.triangles.len() as i64,
        };
        Ok(Mesh {
            positions: cleaned.positions,
            triangles: cleaned.triangles,
            to_input: cleaned.to_input,
            from_input: cleaned.from_input,
            vertex_status: cleaned.vertex_status,
            triangle_status: cleaned.triangle_status,
            edges: edges.pairs,
            triangle_edges: edges.opposite,
            geometry,
            report,
            caches: Caches::default(),
        })
    }

    /// Vertices the caller passed in: the length of every per-vertex output.
    pub fn input_vertex_count(&self) -> usize {
        self.from_input.len()
    }
    /// Triangles the caller passed in.
    pub fn input_triangle_count(&self) -> usize {
        self.triangle_status.len()
    }
    /// Vertices of the working mesh.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }
    /// Triangles of the working mesh.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }
    /// Working positions, in working numbering.
    pub fn positions(&self) -> &[[f64; 3]] {
        &self.positions
    }
    /// Working triangles, indices in working numbering, orientation as given.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Unique edges `(i, j)`, `i < j`, in working numbering, sorted.
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }
    /// Per working triangle, the ids (into [`Mesh::edges`]) of the edges opposite corners 0, 1, 2.
    pub fn triangle_edges(&self) -> &[[u32; 3]] {
        &self.triangle_edges
    }
    /// What cleaning did, and the working mesh's topology.
    pub fn report(&self) -> &MeshReport {
        &self.report
    }
    /// Per caller vertex: kept, or why it was left out.
    pub fn vertex_status(&self) -> &[VertexStatus] {
        &self.vertex_status
    }
    /// Per caller triangle: kept, or why it was dropped.
    pub fn triangle_status(&self) -> &[TriangleStatus] {
        &self.triangle_status
    }
    /// Working vertex -> caller's vertex index.
    pub fn to_input(&self) -> &[u32] {
        &self.to_input
    }
    /// Caller's vertex -> working vertex, `None` if it was left out.
    pub fn working_index(&self, input_vertex: usize) -> Option<u32> {
        self.from_input
            .get(input_vertex)
            .copied()
            .filter(|&w| w != LEFT_OUT)
    }
    /// Per working triangle, its area.
    pub fn face_areas(&self) -> &[f64] {
        &self.geometry.face_areas
    }
    /// Unit normals, by the right-hand rule on each triangle's corner order.
    pub fn face_normals(&self) -> &[[f64; 3]] {
        &self.geometry.face_normals
    }
    /// The volume the triangles enclose, signed by their corner order: positive when
    /// the right-hand-rule normals point outward (for an open mesh, of the surface
    /// closed by cones to the vertices' centroid; still a fair guess at the orientation).
    pub fn signed_volume(&self) -> f64 {
        let p = self.positions();
        let mut o = [0.0f64; 3];
        for q in p {
            (0..3).for_each(|c| o[c] += q[c] / p.len().max(1) as f64);
        }
        let at = |v: u32| {
            let q = p[v as usize];
            [q[0] - o[0], q[1] - o[1], q[2] - o[2]]
        };
        self.triangles()
            .iter()
            .map(|t| {
                let (a, b, c) = (at(t[0]), at(t[1]), at(t[2]));
                a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                    + a[2] * (b[0] * c[1] - b[1] * c[0])
            })
            .sum::<f64>()
            / 6.0
    }

    /// Unit vertex normals: the area-weighted mean of the incident faces' normals (a
    /// vertex whose faces cancel, which a manifold mesh does not have, gets zero).
    pub fn vertex_normals(&self) -> Vec<[f64; 3]> {
        let mut acc = vec![[0.0f64; 3]; self.vertex_count()];
        for ((t, n), a) in self
            .triangles()
            .iter()
            .zip(self.face_normals())
            .zip(self.face_areas())
        {
            for &v in t {
                for c in 0..3 {
                    acc[v as usize][c] += a * n[c];
                }
            }
        }
        for n in &mut acc {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            if len > 0.0 {
                n.iter_mut().for_each(|x| *x /= len);
            }
        }
        acc
    }
    /// Lengths of [`Mesh::edges`].
    pub fn edge_lengths(&self) -> &[f64] {
        &self.geometry.edge_lengths
    }
    /// The mean length of [`Mesh::edges`].
    pub fn mean_edge_length(&self) -> f64 {
        self.geometry.mean_edge_length
    }
    /// Area of the working mesh.
    pub fn total_area(&self) -> f64 {
        self.geometry.total_area
    }
    /// Bounding box of the working mesh's vertices.
    pub fn bounding_box(&self) -> BoundingBox {
        self.geometry.bbox
    }

    /// The mesh's cache slot of type `T` (created empty on first use, then the same
    /// for every caller; thread-safe). The layers above the mesh keep their per-shape
    /// products here, each in a type of its own module, so the mesh knows none of them.
    pub(crate) fn cache<T: Default + Send + Sync + 'static>(&self) -> &T {
        self.caches.get::<T>()
    }

    /// Writes a working-numbered `vertex_count() x columns` row-major array into `out`,
    /// an `input_vertex_count() x columns` array in the caller's numbering; rows of
    /// left-out vertices become NaN.
    pub fn scatter_to_input_into(&self, working: &[f64], columns: usize, out: &mut [f64]) {
        assert_eq!(
            working.len(),
            self.vertex_count() * columns,
            "working array size"
        );
        assert_eq!(
            out.len(),
            self.input_vertex_count() * columns,
            "output array size"
        );
        for (input, &w) in self.from_input.iter().enumerate() {
            let dst = &mut out[input * columns..(input + 1) * columns];
            if w == LEFT_OUT {
                dst.fill(f64::NAN);
            } else {
                let w = w as usize;
                dst.copy_from_slice(&working[w * columns..(w + 1) * columns]);
            }
        }
    }

    /// As [`Mesh::scatter_to_input_into`], allocating the result.
    pub fn scatter_to_input(&self, working: &[f64], columns: usize) -> Vec<f64> {
        let mut out = vec![0.0; self.input_vertex_count() * columns];
        self.scatter_to_input_into(working, columns, &mut out);
        out
    }
}

fn to_points(len: usize, coord: impl Fn(usize) -> f64) -> Result<Vec<[f64; 3]>> {
    if !len.is_multiple_of(3) {
        return Err(Error::InvalidArgument(format!(
            "the position array holds {len} numbers, not a multiple of 3"
        )));
    }
    Ok((0..len / 3)
        .map(|i| [coord(3 * i), coord(3 * i + 1), coord(3 * i + 2)])
        .collect())
}

impl Mesh {
    /// Area of each of the caller's triangles, NaN for dropped ones.
    pub fn input_triangle_areas(&self) -> Vec<f64> {
        // Kept triangles appear in the working list in the caller's order.
        let mut working = self.face_areas().iter();
        self.triangle_status
            .iter()
            .map(|&s| match s {
                TriangleStatus::Kept => *working.next().expect("one working triangle per kept one"),
                _ => f64::NAN,
            })
            .collect()
    }
}
