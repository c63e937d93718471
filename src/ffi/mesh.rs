//! The `LdfMesh` handle: construction from arrays or files, the cleaning report, cached
//! geometry, and the operators L and M as plain arrays.

use std::ffi::c_char;

use super::args::{capacity, out_ptr, path_arg, slice, slice_mut};
use super::status::{guard, guard_or_here, LdfStatus};
use crate::error::{Error, Result};
use crate::mesh::Mesh;

/// An immutable, validated and cleaned triangle mesh (a `Box` around the Rust `Mesh`).
///
/// Created by `ldf_mesh_new`, `ldf_mesh_new_f32` or `ldf_mesh_read`; released by
/// `ldf_mesh_free`. It never changes after creation, so any number of threads may use one
/// mesh at the same time, with every `const LdfMesh *` call; only `ldf_mesh_free` must
/// not race with them. The caller's arrays are copied: they may be freed right after
/// creation.
pub struct LdfMesh {
    magic: u64,
    mesh: Mesh,
}

const LIVE: u64 = 0x4c44_464d_4553_4821; // "LDFMESH!"
const FREED: u64 = 0x4652_4545_4421_2121; // "FREED!!!"

// Literal values, so cbindgen can emit them; a test ties them to the Rust enums.

/// The vertex was kept: per-vertex outputs are defined for it.
pub const LDF_VERTEX_KEPT: u8 = 0;
/// The vertex was left out: no kept triangle uses it. Per-vertex outputs are NaN.
pub const LDF_VERTEX_UNREFERENCED: u8 = 1;
/// The vertex was left out: it lies on a connected component other than the largest.
pub const LDF_VERTEX_OTHER_COMPONENT: u8 = 2;
/// The triangle was kept.
pub const LDF_TRIANGLE_KEPT: u8 = 0;
/// The triangle was dropped: it repeats an index, as in (i, i, j).
pub const LDF_TRIANGLE_REPEATED_INDEX: u8 = 1;
/// The triangle was dropped: its corners are collinear or coincident.
pub const LDF_TRIANGLE_ZERO_AREA: u8 = 2;
/// The triangle was dropped: an earlier triangle has the same three vertices.
pub const LDF_TRIANGLE_DUPLICATE: u8 = 3;
/// The triangle was dropped: it lies on a connected component other than the largest.
pub const LDF_TRIANGLE_OTHER_COMPONENT: u8 = 4;

/// What cleaning did, and the topology of the kept ("working") mesh.
///
/// Filled by `ldf_mesh_report`. Fields may be added at the end in later versions; a
/// caller passes `sizeof(LdfMeshReport)` so an older or newer library writes only the
/// fields both know.
#[repr(C)]
#[derive(Clone, Copy, Default)]
pub struct LdfMeshReport {
    /// Vertices the caller passed (the length of every per-vertex output).
    pub input_vertices: u64,
    /// Triangles the caller passed.
    pub input_triangles: u64,
    /// Vertices kept in the working mesh.
    pub vertices: u64,
    /// Triangles kept in the working mesh.
    pub triangles: u64,
    /// Triangles dropped because they repeat an index.
    pub repeated_index_triangles: u64,
    /// Triangles dropped because their corners are collinear or coincident.
    pub zero_area_triangles: u64,
    /// Triangles dropped because an earlier one has the same vertices.
    pub duplicate_triangles: u64,
    /// Vertices left out because no kept triangle uses them.
    pub unreferenced_vertices: u64,
    /// Connected components among the valid triangles (the largest by area is kept).
    pub components: u64,
    /// Vertices left out with the smaller components.
    pub dropped_component_vertices: u64,
    /// Triangles dropped with the smaller components.
    pub dropped_component_triangles: u64,
    /// Unique edges of the working mesh.
    pub edges: u64,
    /// Edges of the working mesh with exactly one triangle.
    pub boundary_edges: u64,
    /// Boundary loops (holes) of the working mesh.
    pub boundary_loops: u64,
    /// Edges of the working mesh with three or more triangles.
    pub nonmanifold_edges: u64,
    /// Vertices of the working mesh whose triangles form two or more separate fans.
    pub nonmanifold_vertices: u64,
    /// Interior edges whose two triangles disagree on orientation.
    pub inconsistently_oriented_edges: u64,
    /// V - E + F of the working mesh.
    pub euler_characteristic: i64,
}

pub(crate) fn mesh_ref<'a>(mesh: *const LdfMesh, name: &str) -> Result<&'a Mesh> {
    if mesh.is_null() {
        return Err(Error::Null(format!("{name} is NULL")));
    }
    // SAFETY: non-NULL; the caller promises it came from ldf_mesh_new* and, if it has
    // been freed, the tag check below catches the common case of a stale pointer.
    let handle = unsafe { &*mesh };
    if handle.magic != LIVE {
        return Err(Error::InvalidArgument(format!(
            "{name} is not a live LdfMesh (already freed, or not a mesh)"
        )));
    }
    Ok(&handle.mesh)
}

fn hand_out(mesh: Mesh, out: *mut *mut LdfMesh) {
    let boxed = Box::new(LdfMesh { magic: LIVE, mesh });
    // SAFETY: `out` was checked non-NULL and aligned by the caller of this function.
    unsafe { *out = Box::into_raw(boxed) };
}

fn counts(n_vertices: usize, n_triangles: usize) -> Result<(usize, usize)> {
    let too_large = |what: &str, n: usize| {
        Error::TooLarge(format!(
            "{n} {what}: the array size overflows the address space"
        ))
    };
    let n3 = n_vertices
        .checked_mul(3)
        .ok_or_else(|| too_large("vertices", n_vertices))?;
    let m3 = n_triangles
        .checked_mul(3)
        .ok_or_else(|| too_large("triangles", n_triangles))?;
    Ok((n3, m3))
}

/// The body of `ldf_mesh_new*`, for either precision.
///
/// # Safety
/// `xyz` and `triangles`, if non-NULL, hold `n_vertices * 3` and `n_triangles * 3` values.
unsafe fn new_from_arrays<T>(
    xyz: *const T,
    n_vertices: usize,
    triangles: *const u32,
    n_triangles: usize,
    out: *mut *mut LdfMesh,
    build: fn(&[T], &[u32]) -> Result<Mesh>,
) -> Result<()> {
    out_ptr(out, "out")?;
    let (n3, m3) = counts(n_vertices, n_triangles)?;
    // SAFETY: the caller promises the sizes above.
    let (xyz, tris) = unsafe { (slice(xyz, n3, "xyz")?, slice(triangles, m3, "triangles")?) };
    hand_out(build(xyz, tris)?, out);
    Ok(())
}

/// Copies per-element status codes into a caller buffer of `capacity_bytes`.
///
/// # Safety
/// `out`, if non-NULL, holds `capacity_bytes` writable bytes.
unsafe fn copy_status<S: Copy + Into<u8>>(
    status: &[S],
    out: *mut u8,
    capacity_bytes: usize,
) -> Result<()> {
    capacity(status.len(), capacity_bytes, "out")?;
    // SAFETY: the caller promises `capacity_bytes >= status.len()` writable bytes.
    let out = unsafe { slice_mut(out, status.len(), "out")? };
    for (o, &s) in out.iter_mut().zip(status) {
        *o = s.into();
    }
    Ok(())
}

/// Builds a mesh from double-precision positions.
///
/// `xyz` holds `n_vertices * 3` numbers, row-major (x0 y0 z0 x1 ...: for Eigen/libigl use
/// a `RowMajor` matrix); `triangles` holds `n_triangles * 3` 0-based vertex indices. Both
/// are copied. The mesh is validated and cleaned (see `LdfMeshReport` and the README):
/// - refused with `LDF_ERR_INVALID_MESH`: zero vertices or triangles, a NaN or infinite
///   coordinate, a coordinate outside the accepted range (magnitude at most 1e30, and
///   the triangles spanning at least 1e-30 along some axis: outside it areas overflow or
///   underflow `double`; rescale such a mesh), an index `>= n_vertices`, or no usable
///   triangle after cleaning;
/// - refused with `LDF_ERR_TOO_LARGE`: counts whose byte size overflows;
/// - dropped and reported: triangles with a repeated index or zero area, duplicates,
///   unreferenced vertices, and every connected component but the largest by area.
///
/// On success `*out` receives a new mesh that the caller frees with `ldf_mesh_free`.
/// On failure `*out` is left untouched. NULL `xyz`, `triangles` or `out`: `LDF_ERR_NULL`.
/// Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_new(
    xyz: *const f64,
    n_vertices: usize,
    triangles: *const u32,
    n_triangles: usize,
    out: *mut *mut LdfMesh,
) -> LdfStatus {
    // SAFETY: forwarded from this function's contract.
    guard(|| unsafe { new_from_arrays(xyz, n_vertices, triangles, n_triangles, out, Mesh::new) })
}

/// As `ldf_mesh_new`, from single-precision positions (widened to double inside; every
/// result is computed in double precision).
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_new_f32(
    xyz: *const f32,
    n_vertices: usize,
    triangles: *const u32,
    n_triangles: usize,
    out: *mut *mut LdfMesh,
) -> LdfStatus {
    // SAFETY: forwarded from this function's contract.
    guard(|| unsafe {
        new_from_arrays(xyz, n_vertices, triangles, n_triangles, out, Mesh::from_f32)
    })
}

/// Reads a mesh file and builds a mesh from it, in the file's vertex numbering.
///
/// `path` is a NUL-terminated UTF-8 path; the format follows the extension (`.off`,
/// `.ply` ASCII or binary, `.obj`, case-insensitive). Polygons with more than three
/// corners are fan-triangulated. Cannot open or read: `LDF_ERR_IO`; malformed content
/// (truncated, wrong counts, bad syntax, faces with fewer than three corners, a face
/// index beyond the file's vertex count): `LDF_ERR_FORMAT`; unknown extension or
/// non-UTF-8 path: `LDF_ERR_INVALID_ARG`; then
/// the same validation as `ldf_mesh_new`. On success `*out` receives a new mesh to free
/// with `ldf_mesh_free`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_read(path: *const c_char, out: *mut *mut LdfMesh) -> LdfStatus {
    guard(|| {
        out_ptr(out, "out")?;
        // SAFETY: the caller promises a NUL-terminated string.
        let path = unsafe { path_arg(path)? };
        hand_out(Mesh::read(path)?, out);
        Ok(())
    })
}

/// Frees a mesh. NULL is a no-op. Freeing a mesh twice, or using it afterwards, is a
/// caller error, caught in the common case as `LDF_ERR_INVALID_ARG` (which says exactly
/// what is and is not detected).
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_free(mesh: *mut LdfMesh) {
    guard_or_here((), || {
        if mesh.is_null() {
            return;
        }
        // SAFETY: the caller passes a pointer from ldf_mesh_new*; the tag check refuses
        // the commonest misuse (a second free) instead of freeing twice.
        unsafe {
            if (*mesh).magic != LIVE {
                return;
            }
            (*mesh).magic = FREED;
            drop(Box::from_raw(mesh));
        }
    })
}

/// Vertices the caller passed when building the mesh: the length (rows) of every
/// per-vertex output. 0 for NULL. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_vertex_count(mesh: *const LdfMesh) -> usize {
    guard_or_here(0, || {
        mesh_ref(mesh, "mesh")
            .map(|m| m.input_vertex_count())
            .unwrap_or(0)
    })
}

/// Triangles the caller passed when building the mesh: the length of per-triangle
/// outputs. 0 for NULL. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_triangle_count(mesh: *const LdfMesh) -> usize {
    guard_or_here(0, || {
        mesh_ref(mesh, "mesh")
            .map(|m| m.input_triangle_count())
            .unwrap_or(0)
    })
}

/// Copies the cleaning report into `*out`.
///
/// Pass `report_size = sizeof(LdfMeshReport)`: the library writes the first
/// `min(report_size, its own size)` bytes, so callers built against another version
/// stay safe (zero-initialize the struct to see which fields were filled).
/// `report_size` must be a positive multiple of 8 (`LDF_ERR_INVALID_ARG`).
/// NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_report(
    mesh: *const LdfMesh,
    out: *mut LdfMeshReport,
    report_size: usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        out_ptr(out, "out")?;
        if report_size == 0 || !report_size.is_multiple_of(8) {
            return Err(Error::InvalidArgument(format!(
                "report_size is {report_size}; pass sizeof(LdfMeshReport)"
            )));
        }
        let r = m.report();
        let c = LdfMeshReport {
            input_vertices: r.input_vertices as u64,
            input_triangles: r.input_triangles as u64,
            vertices: r.vertices as u64,
            triangles: r.triangles as u64,
            repeated_index_triangles: r.repeated_index_triangles as u64,
            zero_area_triangles: r.zero_area_triangles as u64,
            duplicate_triangles: r.duplicate_triangles as u64,
            unreferenced_vertices: r.unreferenced_vertices as u64,
            components: r.components as u64,
            dropped_component_vertices: r.dropped_component_vertices as u64,
            dropped_component_triangles: r.dropped_component_triangles as u64,
            edges: r.edges as u64,
            boundary_edges: r.boundary_edges as u64,
            boundary_loops: r.boundary_loops as u64,
            nonmanifold_edges: r.nonmanifold_edges as u64,
            nonmanifold_vertices: r.nonmanifold_vertices as u64,
            inconsistently_oriented_edges: r.inconsistently_oriented_edges as u64,
            euler_characteristic: r.euler_characteristic,
        };
        let n = report_size.min(std::mem::size_of::<LdfMeshReport>());
        // SAFETY: `out` is non-NULL and aligned and, by the caller's promise, holds
        // `report_size >= n` writable bytes; the source is a local of at least n bytes.
        unsafe {
            std::ptr::copy_nonoverlapping(
                (&c as *const LdfMeshReport).cast::<u8>(),
                out.cast::<u8>(),
                n,
            )
        };
        Ok(())
    })
}

/// Writes one `LDF_VERTEX_*` code per caller vertex into `out`, which holds `capacity_bytes`
/// bytes (at least `ldf_mesh_vertex_count(mesh)`, else `LDF_ERR_BUFFER_TOO_SMALL`).
/// NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_vertex_status(
    mesh: *const LdfMesh,
    out: *mut u8,
    capacity_bytes: usize,
) -> LdfStatus {
    // SAFETY: forwarded from this function's contract.
    guard(|| unsafe { copy_status(mesh_ref(mesh, "mesh")?.vertex_status(), out, capacity_bytes) })
}

/// Writes one `LDF_TRIANGLE_*` code per caller triangle into `out`, which holds
/// `capacity_bytes` bytes (at least `ldf_mesh_triangle_count(mesh)`, else
/// `LDF_ERR_BUFFER_TOO_SMALL`). NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_triangle_status(
    mesh: *const LdfMesh,
    out: *mut u8,
    capacity_bytes: usize,
) -> LdfStatus {
    // SAFETY: forwarded from this function's contract.
    guard(|| unsafe {
        copy_status(
            mesh_ref(mesh, "mesh")?.triangle_status(),
            out,
            capacity_bytes,
        )
    })
}

unsafe fn write_scalar(out: *mut f64, value: f64) -> Result<()> {
    out_ptr(out, "out")?;
    // SAFETY: checked non-NULL and aligned.
    unsafe { *out = value };
    Ok(())
}

/// Writes the total area of the working (kept) mesh into `*out`.
/// NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_area(mesh: *const LdfMesh, out: *mut f64) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: write_scalar checks the pointer.
        unsafe { write_scalar(out, m.total_area()) }
    })
}

/// Writes the mean edge length of the working mesh into `*out`.
/// NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_mean_edge_length(
    mesh: *const LdfMesh,
    out: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: write_scalar checks the pointer.
        unsafe { write_scalar(out, m.mean_edge_length()) }
    })
}

/// Writes the bounding box of the working mesh's vertices: `min[3]` and `max[3]`
/// (x, y, z). NULL `mesh`, `min` or `max`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_bounding_box(
    mesh: *const LdfMesh,
    min: *mut f64,
    max: *mut f64,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        // SAFETY: the caller promises three writable doubles at each pointer.
        let (lo, hi) = unsafe { (slice_mut(min, 3, "min")?, slice_mut(max, 3, "max")?) };
        let b = m.bounding_box();
        lo.copy_from_slice(&b.min);
        hi.copy_from_slice(&b.max);
        Ok(())
    })
}

/// Writes the area of each caller triangle into `out` (`capacity_doubles` doubles, at least
/// `ldf_mesh_triangle_count(mesh)`); NaN for dropped triangles.
/// NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_triangle_areas(
    mesh: *const LdfMesh,
    out: *mut f64,
    capacity_doubles: usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        capacity(m.input_triangle_count(), capacity_doubles, "out")?;
        // SAFETY: the caller promises `capacity_doubles` writable doubles.
        let out = unsafe { slice_mut(out, m.input_triangle_count(), "out")? };
        out.copy_from_slice(&m.input_triangle_areas());
        Ok(())
    })
}

/// Writes the number of stored entries of the stiffness matrix L into `*nnz`: the size
/// of the `col_idx` and `values` arrays of `ldf_mesh_stiffness_csr`. Builds and caches
/// the operators on first use. NULL `mesh` or `nnz`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_stiffness_nnz(
    mesh: *const LdfMesh,
    nnz: *mut usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        out_ptr(nnz, "nnz")?;
        // SAFETY: checked non-NULL and aligned.
        unsafe { *nnz = m.operators().stiffness_nnz() };
        Ok(())
    })
}

/// Copies the cotangent stiffness matrix L in CSR form, in the caller's vertex numbering.
///
/// L is symmetric positive semi-definite (diagonal >= 0, off-diagonal
/// `-(cot a + cot b) / 2`, rows summing to 0; the negative of libigl's `cotmatrix`),
/// `n x n` with `n = ldf_mesh_vertex_count(mesh)`; rows of left-out vertices are empty.
/// `row_ptr` receives `n + 1` offsets (`row_ptr_capacity` is its length); `col_idx` and
/// `values` receive `nnz = ldf_mesh_stiffness_nnz(mesh)` entries, columns ascending within
/// each row (`capacity_entries` is their length). Either capacity too small:
/// `LDF_ERR_BUFFER_TOO_SMALL`, nothing written. Offsets are `size_t` and columns
/// `uint32_t` (vertex indices are 32-bit); Eigen or SciPy users with other index types
/// convert while copying. NULL for any pointer: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_stiffness_csr(
    mesh: *const LdfMesh,
    row_ptr: *mut usize,
    row_ptr_capacity: usize,
    col_idx: *mut u32,
    values: *mut f64,
    capacity_entries: usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        let nnz = m.operators().stiffness_nnz();
        let rows = m.input_vertex_count() + 1;
        capacity(rows, row_ptr_capacity, "row_ptr")?;
        capacity(nnz, capacity_entries, "col_idx/values")?;
        // SAFETY: the caller promises the capacities, which cover `rows` and `nnz`.
        let (rp, ci, v) = unsafe {
            (
                slice_mut(row_ptr, rows, "row_ptr")?,
                slice_mut(col_idx, nnz, "col_idx")?,
                slice_mut(values, nnz, "values")?,
            )
        };
        m.write_stiffness_csr(rp, ci, v);
        Ok(())
    })
}

/// Copies the diagonal of the lumped (barycentric) mass matrix M, in the caller's
/// numbering: a third of the area of each incident triangle; NaN for left-out vertices.
/// `out` holds `capacity_doubles` doubles, at least `ldf_mesh_vertex_count(mesh)`. The kept
/// entries sum to the mesh's area. NULL `mesh` or `out`: `LDF_ERR_NULL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_mass(
    mesh: *const LdfMesh,
    out: *mut f64,
    capacity_doubles: usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        capacity(m.input_vertex_count(), capacity_doubles, "out")?;
        // SAFETY: the caller promises `capacity_doubles` writable doubles.
        let out = unsafe { slice_mut(out, m.input_vertex_count(), "out")? };
        m.scatter_to_input_into(&m.operators().mass, 1, out);
        Ok(())
    })
}

/// Copies the vertex positions, x y z per vertex, in the caller's numbering: what a
/// caller who let `ldf_mesh_read` parse the file needs to draw or write the mesh. `out`
/// holds `capacity_doubles` doubles, at least `3 * ldf_mesh_vertex_count(mesh)`; rows of
/// left-out vertices (unreferenced, or in a dropped component) are NaN.
/// NULL `mesh` or `out`: `LDF_ERR_NULL`; too small: `LDF_ERR_BUFFER_TOO_SMALL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_positions(
    mesh: *const LdfMesh,
    out: *mut f64,
    capacity_doubles: usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        let len = m
            .input_vertex_count()
            .checked_mul(3)
            .ok_or_else(|| Error::TooLarge("3 x the vertex count overflows".into()))?;
        capacity(len, capacity_doubles, "out")?;
        let working: Vec<f64> = m.positions().iter().flatten().copied().collect();
        // SAFETY: the caller promises `capacity_doubles` writable doubles, checked above.
        unsafe { write_rows(m, &working, 3, out) }
    })
}

/// Copies the kept triangles (those the cleaning report counts in `triangles`), three
/// vertex indices each in the caller's numbering, in their working order and orientation.
/// `out` holds `capacity_indices` values, at least `3 * report.triangles`
/// (`ldf_mesh_report`). With `ldf_mesh_positions` it gives the mesh as libldf uses it.
/// NULL `mesh` or `out`: `LDF_ERR_NULL`; too small: `LDF_ERR_BUFFER_TOO_SMALL`. Thread-safe.
#[no_mangle]
pub unsafe extern "C" fn ldf_mesh_kept_triangles(
    mesh: *const LdfMesh,
    out: *mut u32,
    capacity_indices: usize,
) -> LdfStatus {
    guard(|| {
        let m = mesh_ref(mesh, "mesh")?;
        let len = 3 * m.triangle_count();
        capacity(len, capacity_indices, "out")?;
        // SAFETY: the caller promises `capacity_indices` writable values, checked above.
        let out = unsafe { slice_mut(out, len, "out")? };
        let to_input = m.to_input();
        for (dst, t) in out.chunks_exact_mut(3).zip(m.triangles()) {
            for (d, &v) in dst.iter_mut().zip(t) {
                *d = to_input[v as usize];
            }
        }
        Ok(())
    })
}

/// Copies `working` rows of `columns` values to the caller's `out`
/// (`ldf_mesh_vertex_count(mesh) x columns`, NaN rows for left-out vertices).
pub(crate) unsafe fn write_rows(
    mesh: &Mesh,
    working: &[f64],
    columns: usize,
    out: *mut f64,
) -> Result<()> {
    let rows = mesh.input_vertex_count();
    let total = rows
        .checked_mul(columns)
        .ok_or_else(|| Error::TooLarge(format!("{rows} x {columns} outputs overflow")))?;
    // SAFETY: the caller promises `rows x columns` writable doubles at `out`.
    let out = unsafe { slice_mut(out, total, "out")? };
    mesh.scatter_to_input_into(working, columns, out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{TriangleStatus, VertexStatus};

    #[test]
    fn status_constants_match_the_rust_enums() {
        assert_eq!(LDF_VERTEX_KEPT, VertexStatus::Kept as u8);
        assert_eq!(LDF_VERTEX_UNREFERENCED, VertexStatus::Unreferenced as u8);
        assert_eq!(
            LDF_VERTEX_OTHER_COMPONENT,
            VertexStatus::OtherComponent as u8
        );
        assert_eq!(LDF_TRIANGLE_KEPT, TriangleStatus::Kept as u8);
        assert_eq!(
            LDF_TRIANGLE_REPEATED_INDEX,
            TriangleStatus::RepeatedIndex as u8
        );
        assert_eq!(LDF_TRIANGLE_ZERO_AREA, TriangleStatus::ZeroArea as u8);
        assert_eq!(LDF_TRIANGLE_DUPLICATE, TriangleStatus::Duplicate as u8);
        assert_eq!(
            LDF_TRIANGLE_OTHER_COMPONENT,
            TriangleStatus::OtherComponent as u8
        );
    }
}
