//! What cleaning did to the caller's mesh, per element and in total.

/// What happened to one of the caller's vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum VertexStatus {
    /// Part of the working mesh: per-vertex outputs are defined here.
    Kept = 0,
    /// No surviving triangle uses it (never referenced, or only by dropped triangles).
    Unreferenced = 1,
    /// It lies on a connected component other than the one kept.
    OtherComponent = 2,
}

/// What happened to one of the caller's triangles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum TriangleStatus {
    /// Part of the working mesh.
    Kept = 0,
    /// Dropped: two of its three indices are equal, as in `(i, i, j)`.
    RepeatedIndex = 1,
    /// Dropped: its corners are collinear or coincident (see `Mesh` for the threshold).
    ZeroArea = 2,
    /// Dropped: an earlier triangle has the same three vertices (in any order).
    Duplicate = 3,
    /// Dropped: it lies on a connected component other than the one kept.
    OtherComponent = 4,
}

/// Totals of the cleaning and of the working mesh's topology.
///
/// Topological counts (edges, boundaries, manifoldness, Euler characteristic) describe
/// the working mesh, i.e. after the dropped triangles and components are gone.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MeshReport {
    /// Vertices the caller passed in.
    pub input_vertices: usize,
    /// Triangles the caller passed in.
    pub input_triangles: usize,
    /// Vertices of the working mesh.
    pub vertices: usize,
    /// Triangles of the working mesh.
    pub triangles: usize,
    /// Triangles dropped for a repeated index, such as `(i, i, j)`.
    pub repeated_index_triangles: usize,
    /// Triangles dropped for a zero area.
    pub zero_area_triangles: usize,
    /// Triangles dropped as duplicates of an earlier one.
    pub duplicate_triangles: usize,
    /// Vertices left out because no triangle used them.
    pub unreferenced_vertices: usize,
    /// Connected components (sharing a vertex connects) among the valid triangles.
    pub components: usize,
    /// Vertices left out with the components but the largest.
    pub dropped_component_vertices: usize,
    /// Triangles dropped with the components but the largest.
    pub dropped_component_triangles: usize,
    /// Unique edges of the working mesh.
    pub edges: usize,
    /// Edges with exactly one incident triangle.
    pub boundary_edges: usize,
    /// Connected chains of boundary edges (holes).
    pub boundary_loops: usize,
    /// Edges with three or more incident triangles.
    pub nonmanifold_edges: usize,
    /// Vertices whose triangles form two or more separate fans (bow ties).
    pub nonmanifold_vertices: usize,
    /// Interior edges whose two triangles disagree on orientation.
    pub inconsistently_oriented_edges: usize,
    /// V - E + F of the working mesh (2 for a sphere, 0 for a torus, 1 for a disk).
    pub euler_characteristic: i64,
}

impl MeshReport {
    /// True when cleaning changed nothing: every input vertex and triangle was kept.
    pub fn is_untouched(&self) -> bool {
        self.vertices == self.input_vertices && self.triangles == self.input_triangles
    }

    /// A closed, consistently oriented two-manifold: no boundary, no non-manifold
    /// edge or vertex, no orientation flip.
    pub fn is_closed_manifold(&self) -> bool {
        self.boundary_edges == 0
            && self.nonmanifold_edges == 0
            && self.nonmanifold_vertices == 0
            && self.inconsistently_oriented_edges == 0
    }
}

impl From<VertexStatus> for u8 {
    fn from(s: VertexStatus) -> u8 {
        s as u8
    }
}

impl From<TriangleStatus> for u8 {
    fn from(s: TriangleStatus) -> u8 {
        s as u8
    }
}
