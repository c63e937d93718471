//! Reading and writing triangle meshes as raw arrays: OFF, PLY and OBJ.
//!
//! # Vertex numbering is kept
//! Readers return [`MeshArrays`] in the file's own vertex order: nothing is renumbered,
//! merged or dropped, unreferenced vertices included. Research ground truth
//! (correspondences, landmarks, symmetry maps) is stated in the file's vertex numbering,
//! so a reader that "cleans" a mesh silently breaks it. Checking the geometry (finite
//! coordinates, degenerate triangles) is a later stage's job: these readers refuse only
//! what is malformed as a file. In particular `nan` and `inf` coordinates are read as the
//! f64 values they spell, so that the later check can name them.
//!
//! # Polygons
//! A face with more than 3 corners `c0 c1 ... c(k-1)` is fan-triangulated from its first
//! corner: `(c0, c1, c2), (c0, c2, c3), ..., (c0, c(k-2), c(k-1))`, and counted in
//! [`MeshArrays::polygons_triangulated`]. The fan is exact for convex planar polygons
//! (the quads most tools write) and adds no vertex, so numbering stays intact. A face with
//! fewer than 3 corners is refused.
//!
//! # Errors
//! [`Error::Io`] when a file cannot be opened, read or written; [`Error::Format`] when its
//! content is malformed; [`Error::InvalidArgument`] for an unknown file extension or
//! arrays of the wrong length given to a writer; [`Error::InvalidMesh`] when a writer is
//! given a triangle that names a missing vertex. Format messages start with the format's
//! name and say where: `OFF: line 7: vertex 4: expected 3 coordinates, found 2`. Line
//! numbers are 1-based; vertex and face numbers are 0-based, as in the arrays.
//! [`read_mesh`] and [`write_mesh`] put the path in front.
//!
//! A count declared in a file header is never trusted for allocation: up-front
//! reservations are capped (see `reserve_for`) and a file that holds fewer elements than
//! it declares fails when its data runs out, with the count reached.
//!
//! # Bounded reading
//! What a reader buffers is bounded whatever the file holds: a text line (OFF, OBJ,
//! ASCII PLY) longer than [`MAX_LINE_BYTES`] and a PLY header longer than
//! `MAX_PLY_HEADER_BYTES` (in `ply.rs`) are refused with [`Error::Format`], so a file that
//! is one endless line (`/dev/zero` under a mesh's name) gives a status, never an
//! allocation that grows until the process aborts. [`read_mesh`] also refuses a PLY
//! file too short for the element counts its header declares, before reading its
//! payload (see `ply.rs`). Everything else grows only as data actually arrives, so
//! memory stays proportional to the file's size.
//!
//! A UTF-8 byte-order mark at the start of an OFF or OBJ file is skipped (editors on
//! Windows write one); left in place it would hide the first line's keyword.
//!
//! # Files
//! `off.rs`, `ply.rs` and `obj.rs` hold one reader each, `write.rs` the writers; this
//! file holds the result type, the dispatch on extensions and what the readers share.

mod obj;
mod off;
mod ply;
mod write;

pub use obj::read_obj;
pub use off::read_off;
pub use ply::read_ply;
pub use write::{write_obj, write_off, write_ply};

use crate::error::{Error, Result};
use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::Path;

/// Raw arrays as read from a file, in the file's own vertex order (never renumbered,
/// unreferenced vertices kept: research ground truth relies on vertex numbering).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MeshArrays {
    /// n x 3 row-major.
    pub positions: Vec<f64>,
    /// m x 3 row-major, 0-based.
    pub triangles: Vec<u32>,
    /// How many polygons with more than 3 corners were fan-triangulated (0 for pure triangle files).
    pub polygons_triangulated: usize,
}

/// Reads a mesh, choosing the reader by the extension: `.off`, `.ply` or `.obj`, in any case.
pub fn read_mesh(path: &Path) -> Result<MeshArrays> {
    let format = FileFormat::of(path)?;
    let file =
        File::open(path).map_err(|e| Error::Io(format!("{}: cannot open: {e}", path.display())))?;
    // A regular file's size bounds what its header may declare; a device or a pipe has
    // none to give (the line and header bounds still hold there).
    let size = file
        .metadata()
        .ok()
        .filter(|m| m.is_file())
        .map(|m| m.len());
    let reader = BufReader::new(file);
    let result = match format {
        FileFormat::Off => read_off(reader),
        FileFormat::Ply => ply::read_ply_sized(reader, size),
        FileFormat::Obj => read_obj(reader),
    };
    result.map_err(|e| in_file(path, e))
}

/// Reads a mesh held in memory in the format `extension` names (`off`, `ply` or `obj`,
/// in any case, without the dot): what [`read_mesh`] does with a file of these bytes
/// (a PLY header's declared counts are checked against `bytes.len()`), without a path
/// in the messages.
pub fn read_mesh_bytes(bytes: &[u8], extension: &str) -> Result<MeshArrays> {
    let format = FileFormat::of(Path::new(&format!("mesh.{extension}")))?;
    match format {
        FileFormat::Off => read_off(bytes),
        FileFormat::Ply => ply::read_ply_sized(bytes, Some(bytes.len() as u64)),
        FileFormat::Obj => read_obj(bytes),
    }
}

/// Writes a mesh, choosing the format by the extension: `.off`, `.ply` (binary, no colours)
/// or `.obj`, in any case.
pub fn write_mesh(path: &Path, positions: &[f64], triangles: &[u32]) -> Result<()> {
    let format = FileFormat::of(path)?;
    let file = File::create(path)
        .map_err(|e| Error::Io(format!("{}: cannot create: {e}", path.display())))?;
    let result = match format {
        FileFormat::Off => write_off(file, positions, triangles),
        FileFormat::Ply => write_ply(file, positions, triangles, None),
        FileFormat::Obj => write_obj(file, positions, triangles),
    };
    result.map_err(|e| in_file(path, e))
}

/// The formats this module reads and writes, as named by a file's extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FileFormat {
    Off,
    Ply,
    Obj,
}

impl FileFormat {
    fn of(path: &Path) -> Result<FileFormat> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("off") => Ok(FileFormat::Off),
            Some("ply") => Ok(FileFormat::Ply),
            Some("obj") => Ok(FileFormat::Obj),
            _ => Err(Error::InvalidArgument(format!(
                "{}: unknown mesh file extension (expected .off, .ply or .obj)",
                path.display()
            ))),
        }
    }
}

/// Puts the path in front of a file error's message, keeping its kind.
fn in_file(path: &Path, error: Error) -> Error {
    let with_path = |m: String| format!("{}: {m}", path.display());
    match error {
        Error::Io(m) => Error::Io(with_path(m)),
        Error::Format(m) => Error::Format(with_path(m)),
        other => other,
    }
}

/// The most items reserved up front from a count declared in a file. A corrupt or
/// hostile header (10^15 vertices) must not make us allocate what it claims; real meshes
/// larger than this still load, their vectors growing as the data actually arrives.
const MAX_RESERVED_ITEMS: usize = 1 << 20;

/// The longest text line the readers accept, in bytes (1 MiB, the end of line not
/// counted). Real lines are under 100 bytes (an OBJ polygon of 10,000 corners is about
/// 70 KiB); the bound only stops a line without end from growing one buffer without limit.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// How many items to reserve for `declared` items read from a file.
fn reserve_for(declared: usize) -> usize {
    declared.min(MAX_RESERVED_ITEMS)
}

/// Checks one 0-based vertex index read from a file against the vertex count.
/// The error is a message fragment; the caller says where.
fn check_index(raw: i64, vertex_count: usize) -> std::result::Result<u32, String> {
    if raw < 0 {
        return Err(format!("vertex index {raw} is negative"));
    }
    match usize::try_from(raw) {
        Ok(i) if i < vertex_count => {
            u32::try_from(i).map_err(|_| format!("vertex index {raw} does not fit in 32 bits"))
        }
        _ => Err(format!(
            "vertex index {raw} is out of range (the file has {vertex_count} vertices)"
        )),
    }
}

/// The message fragment for a face with fewer than 3 corners, or `None` if it has enough.
fn too_few_corners(face: usize, corners: usize) -> Option<String> {
    (corners < 3).then(|| format!("face {face} has {corners} vertices, at least 3 are needed"))
}

/// Collects faces as triangles, fan-triangulating larger polygons (see the module doc).
#[derive(Debug, Default)]
struct TriangleSink {
    triangles: Vec<u32>,
    polygons_triangulated: usize,
}

impl TriangleSink {
    fn with_faces(declared_faces: usize) -> TriangleSink {
        TriangleSink {
            triangles: Vec::with_capacity(3 * reserve_for(declared_faces)),
            polygons_triangulated: 0,
        }
    }

    /// Adds one face whose corners (at least 3) were already checked.
    fn push(&mut self, corners: &[u32]) {
        debug_assert!(corners.len() >= 3);
        for pair in corners[1..].windows(2) {
            self.triangles
                .extend_from_slice(&[corners[0], pair[0], pair[1]]);
        }
        if corners.len() > 3 {
            self.polygons_triangulated += 1;
        }
    }

    fn finish(self, positions: Vec<f64>) -> MeshArrays {
        MeshArrays {
            positions,
            triangles: self.triangles,
            polygons_triangulated: self.polygons_triangulated,
        }
    }
}

/// The UTF-8 encoding of U+FEFF, the byte-order mark some editors put first in a file.
const UTF8_BOM: &[u8] = b"\xef\xbb\xbf";

/// The lines of a text format with content, `#` comments cut and ends trimmed, each with
/// its 1-based line number.
struct TextLines<R> {
    reader: R,
    /// The current line; its buffer is reused for the next one.
    line: String,
    line_number: usize,
    format: &'static str,
}

impl<R: BufRead> TextLines<R> {
    /// `lines_before` is how many lines of the file were consumed before `reader` (a PLY
    /// header), so that numbers name lines of the whole file.
    fn new(reader: R, format: &'static str, lines_before: usize) -> TextLines<R> {
        TextLines {
            reader,
            line: String::new(),
            line_number: lines_before,
            format,
        }
    }

    /// The next line that has content, or `None` at the end of the file.
    fn next_content(&mut self) -> Result<Option<(usize, &str)>> {
        loop {
            // Read bytes rather than `read_line` so that non-text data gets a message of
            // our own (binary files are the usual cause) instead of std's "invalid UTF-8".
            let mut bytes = std::mem::take(&mut self.line).into_bytes();
            bytes.clear();
            // At most one byte past the bound is buffered: enough to tell a line that
            // is too long from one that just fits.
            let read = (&mut self.reader)
                .take(MAX_LINE_BYTES as u64 + 1)
                .read_until(b'\n', &mut bytes)
                .map_err(|e| {
                    Error::Io(format!(
                        "{}: read error after line {}: {e}",
                        self.format, self.line_number
                    ))
                })?;
            if read == 0 {
                return Ok(None);
            }
            self.line_number += 1;
            if bytes.len() > MAX_LINE_BYTES && bytes.last() != Some(&b'\n') {
                return Err(Error::Format(format!(
                    "{}: line {} is longer than {MAX_LINE_BYTES} bytes (is this a binary file?)",
                    self.format, self.line_number
                )));
            }
            if self.line_number == 1 && bytes.starts_with(UTF8_BOM) {
                bytes.drain(..UTF8_BOM.len());
            }
            self.line = String::from_utf8(bytes).map_err(|_| {
                Error::Format(format!(
                    "{}: line {} is not UTF-8 text (is this a binary file?)",
                    self.format, self.line_number
                ))
            })?;
            // Offsets, not a borrowed `&str`, so that the loop may reuse `self.line`.
            let uncommented = self.line.find('#').unwrap_or(self.line.len());
            let end = self.line[..uncommented].trim_end().len();
            let start = end - self.line[..end].trim_start().len();
            if start < end {
                return Ok(Some((self.line_number, &self.line[start..end])));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    /// A path in the system's temporary folder, unique to this test process and name.
    fn temp_path(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("ldf-io-{}-{name}", std::process::id()))
    }

    const SQUARE: &str = "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    #[test]
    fn fan_triangulation_keeps_the_first_corner() {
        let mut sink = TriangleSink::default();
        sink.push(&[7, 8, 9]);
        sink.push(&[0, 1, 2, 3, 4]);
        let mesh = sink.finish(vec![]);
        assert_eq!(mesh.triangles, vec![7, 8, 9, 0, 1, 2, 0, 2, 3, 0, 3, 4]);
        assert_eq!(mesh.polygons_triangulated, 1);
    }

    #[test]
    fn check_index_names_the_problem() {
        assert_eq!(check_index(2, 3), Ok(2));
        assert!(check_index(-1, 3).unwrap_err().contains("negative"));
        assert!(check_index(3, 3)
            .unwrap_err()
            .contains("out of range (the file has 3"));
        assert!(too_few_corners(5, 2)
            .unwrap()
            .contains("face 5 has 2 vertices"));
        assert!(too_few_corners(5, 3).is_none());
    }

    #[test]
    fn reservations_are_capped() {
        assert_eq!(reserve_for(10), 10);
        assert_eq!(reserve_for(1_000_000_000_000_000), MAX_RESERVED_ITEMS);
    }

    #[test]
    fn text_lines_skip_comments_and_blanks_and_count_lines() {
        let text = "# head\n\n  a b # tail\n\t\r\nc\r\n";
        let mut lines = TextLines::new(text.as_bytes(), "T", 10);
        assert_eq!(lines.next_content().unwrap(), Some((13, "a b")));
        assert_eq!(lines.next_content().unwrap(), Some((15, "c")));
        assert_eq!(lines.next_content().unwrap(), None);
    }

    #[test]
    fn text_lines_refuse_binary() {
        let mut lines = TextLines::new(&b"ok\n\xff\xfe\x00\n"[..], "T", 0);
        assert!(lines.next_content().unwrap().is_some());
        let err = lines.next_content().unwrap_err();
        assert!(
            matches!(&err, Error::Format(m) if m.contains("line 2 is not UTF-8")),
            "{err}"
        );
    }

    #[test]
    fn text_lines_refuse_a_line_without_end() {
        // An endless line (what /dev/zero gives) is refused after the bound, not buffered.
        let endless = BufReader::new(std::io::repeat(b'0'));
        let mut lines = TextLines::new(endless, "T", 0);
        let err = lines.next_content().unwrap_err();
        assert!(
            matches!(&err, Error::Format(m) if m == "T: line 1 is longer than 1048576 bytes (is this a binary file?)"),
            "{err:?}"
        );
        // A line of exactly the bound is read, with or without its end of line.
        let mut text = vec![b'7'; MAX_LINE_BYTES];
        let mut lines = TextLines::new(&text[..], "T", 0);
        assert_eq!(
            lines.next_content().unwrap().unwrap().1.len(),
            MAX_LINE_BYTES
        );
        text.extend_from_slice(b"\nx\n");
        let mut lines = TextLines::new(&text[..], "T", 0);
        assert_eq!(
            lines.next_content().unwrap().unwrap().1.len(),
            MAX_LINE_BYTES
        );
        assert_eq!(lines.next_content().unwrap(), Some((2, "x")));
        text.insert(0, b'7');
        let mut lines = TextLines::new(&text[..], "T", 0);
        assert!(lines.next_content().is_err());
    }

    #[test]
    fn text_lines_skip_a_byte_order_mark_on_the_first_line_only() {
        let mut lines = TextLines::new(&b"\xef\xbb\xbfv 1\n\xef\xbb\xbfv 2\n"[..], "T", 0);
        assert_eq!(lines.next_content().unwrap(), Some((1, "v 1")));
        assert_eq!(lines.next_content().unwrap(), Some((2, "\u{feff}v 2")));
    }

    /// `/dev/zero` under a mesh's name: an endless file of one line and no header end.
    #[cfg(unix)]
    #[test]
    fn read_mesh_gives_a_status_for_an_endless_file() {
        for ext in ["obj", "off", "ply"] {
            let path = temp_path(&format!("zero.{ext}"));
            let _ = std::fs::remove_file(&path);
            std::os::unix::fs::symlink("/dev/zero", &path).unwrap();
            let result = read_mesh(&path);
            std::fs::remove_file(&path).unwrap();
            let err = result.unwrap_err();
            assert!(
                matches!(&err, Error::Format(m) if m.contains("longer than") || m.contains("no 'end_header' within")),
                "{ext}: {err:?}"
            );
        }
    }

    #[test]
    fn read_mesh_refuses_a_ply_too_short_for_its_counts_before_reading_it() {
        let path = temp_path("short.ply");
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3000000000\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        let mut bytes = header.as_bytes().to_vec();
        bytes.extend_from_slice(&[0; 36]);
        std::fs::write(&path, &bytes).unwrap();
        let err = read_mesh(&path);
        std::fs::remove_file(&path).unwrap();
        let err = err.unwrap_err();
        assert!(
            matches!(&err, Error::Format(m) if m.ends_with("PLY: header declares 3000000000 vertices and 1 faces, at least 36000000013 bytes of data, but the file has 36 bytes after the header")),
            "{err:?}"
        );
    }

    #[test]
    fn read_mesh_dispatches_on_extension_in_any_case() {
        let path = temp_path("square.OFF");
        std::fs::write(&path, SQUARE).unwrap();
        let mesh = read_mesh(&path);
        std::fs::remove_file(&path).unwrap();
        let mesh = mesh.unwrap();
        assert_eq!(mesh.positions.len(), 12);
        assert_eq!(mesh.triangles, vec![0, 1, 2, 0, 2, 3]);
        assert_eq!(mesh.polygons_triangulated, 1);
    }

    #[test]
    fn read_mesh_refuses_unknown_extensions_before_opening() {
        for name in ["mesh.stl", "mesh", "mesh.off.gz"] {
            let err = read_mesh(Path::new(name)).unwrap_err();
            assert!(matches!(err, Error::InvalidArgument(_)), "{name}: {err:?}");
        }
    }

    #[test]
    fn read_mesh_reports_missing_files_as_io_with_the_path() {
        let path = temp_path("absent.ply");
        let err = read_mesh(&path).unwrap_err();
        assert!(
            matches!(&err, Error::Io(m) if m.contains("absent.ply")),
            "{err:?}"
        );
    }

    #[test]
    fn read_mesh_puts_the_path_in_front_of_format_errors() {
        let path = temp_path("broken.obj");
        std::fs::write(&path, "v 0 0\n").unwrap();
        let err = read_mesh(&path);
        std::fs::remove_file(&path).unwrap();
        let err = err.unwrap_err();
        let Error::Format(message) = &err else {
            panic!("expected a format error, got {err:?}")
        };
        assert!(
            message.starts_with(&path.display().to_string()),
            "{message}"
        );
        assert!(message.contains("OBJ: line 1"), "{message}");
    }

    #[test]
    fn write_mesh_then_read_mesh_round_trips_every_format() {
        let positions = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.25, 0.5, 2.0];
        let triangles = [0, 1, 2, 0, 2, 3];
        for ext in ["off", "obj", "ply", "PLY"] {
            let path = temp_path(&format!("round.{ext}"));
            write_mesh(&path, &positions, &triangles).unwrap();
            let mesh = read_mesh(&path);
            std::fs::remove_file(&path).unwrap();
            let mesh = mesh.unwrap();
            // These values are exact in f32 too, so PLY gives them back unchanged.
            assert_eq!(mesh.positions, positions, "{ext}");
            assert_eq!(mesh.triangles, triangles, "{ext}");
            assert_eq!(mesh.polygons_triangulated, 0, "{ext}");
        }
    }

    #[test]
    fn write_mesh_refuses_unknown_extensions() {
        let err = write_mesh(Path::new("out.stl"), &[], &[]).unwrap_err();
        assert!(matches!(err, Error::InvalidArgument(_)));
    }

    #[test]
    fn write_mesh_reports_uncreatable_files_as_io() {
        let path = temp_path("no-such-folder").join("out.off");
        let err = write_mesh(&path, &[], &[]).unwrap_err();
        assert!(
            matches!(&err, Error::Io(m) if m.contains("no-such-folder")),
            "{err:?}"
        );
    }
}
