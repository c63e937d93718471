//! The OBJ reader, written by hand: only `v` and `f` lines matter here.
//!
//! Why not tobj: it numbers vertices per model, in the order faces first use them
//! (`add_vertex` in tobj 4.0.5 with `single_index: false, triangulate: false`), so it
//! reorders even a one-group file, drops unreferenced vertices, splits the file at every
//! `o`/`g` into models with their own numbering and duplicates the vertices that models
//! share. Ground truth is stated in the file's vertex numbering, which none of its load
//! options preserves; parsing `v` and `f` ourselves does, and takes less code than
//! undoing tobj's renumbering.
//!
//! `v x y z` takes the first three numbers (an optional `w` or a colour is ignored).
//! `f` takes corners written `i`, `i/t`, `i//n` or `i/t/n`; `i` is 1-based, or, when
//! negative, relative to the vertices defined so far (`-1` is the last one). A positive
//! index may name a vertex defined later in the file, as most readers allow; it is
//! checked once the whole file is read. `o`, `g`, `vt`, `vn`, `usemtl`, `mtllib`, `s`,
//! `l`, `p` and everything else are ignored, as are `#` comments.

use super::{too_few_corners, MeshArrays, TextLines, TriangleSink};
use crate::error::{Error, Result};
use std::io::BufRead;

/// Reads an OBJ mesh, keeping the file's vertex numbering (see the module doc).
pub fn read_obj<R: BufRead>(reader: R) -> Result<MeshArrays> {
    let mut lines = TextLines::new(reader, "OBJ", 0);
    let mut positions: Vec<f64> = Vec::new();
    let mut sink = TriangleSink::default();
    let mut corners = Vec::new();
    // Faces naming a vertex not yet defined, to check against the final count.
    let mut forward = Vec::new();
    let mut face = 0;
    while let Some((line, text)) = lines.next_content()? {
        let mut tokens = text.split_ascii_whitespace();
        match tokens.next() {
            Some("v") => {
                let vertex = positions.len() / 3;
                for found in 0..3 {
                    let Some(token) = tokens.next() else {
                        return Err(format_error(format!(
                            "line {line}: vertex {vertex}: expected 3 coordinates, found {found}"
                        )));
                    };
                    // f64's parser reads `nan` and `inf` too: those pass, for the later check.
                    let value = token.parse().map_err(|_| {
                        format_error(format!(
                            "line {line}: vertex {vertex}: '{token}' is not a number"
                        ))
                    })?;
                    positions.push(value);
                }
            }
            Some("f") => {
                let defined = positions.len() / 3;
                corners.clear();
                for token in tokens {
                    let index = resolve(token, defined)
                        .map_err(|m| format_error(format!("line {line}: face {face}: {m}")))?;
                    corners.push(index);
                }
                if let Some(message) = too_few_corners(face, corners.len()) {
                    return Err(format_error(format!("line {line}: {message}")));
                }
                if let Some(&last) = corners.iter().filter(|&&i| i as usize >= defined).max() {
                    forward.push(Forward { line, face, last });
                }
                sink.push(&corners);
                face += 1;
            }
            _ => {}
        }
    }
    let vertex_count = positions.len() / 3;
    if let Some(f) = forward.iter().find(|f| f.last as usize >= vertex_count) {
        return Err(format_error(format!(
            "line {}: face {}: vertex index {} is out of range (the file has {vertex_count} vertices)",
            f.line,
            f.face,
            u64::from(f.last) + 1
        )));
    }
    Ok(sink.finish(positions))
}

fn format_error(message: String) -> Error {
    Error::Format(format!("OBJ: {message}"))
}

/// A face that names a vertex defined after it: its line, number and largest 0-based index.
struct Forward {
    line: usize,
    face: usize,
    last: u32,
}

/// Turns a corner (`i`, `i/t`, `i//n`, `i/t/n`) into a 0-based vertex index, given how
/// many vertices are defined before it. The error is a message fragment.
fn resolve(token: &str, defined: usize) -> std::result::Result<u32, String> {
    let vertex = token.split('/').next().unwrap_or_default();
    let raw: i64 = vertex
        .parse()
        .map_err(|_| format!("'{token}' does not start with a vertex index"))?;
    let index = match raw {
        0 => {
            return Err(format!(
                "vertex index 0 in '{token}' (OBJ indices start at 1)"
            ))
        }
        1.. => raw - 1,
        _ => {
            let defined = i64::try_from(defined).unwrap_or(i64::MAX);
            if raw < -defined {
                return Err(format!(
                    "relative vertex index {raw} reaches before the first vertex ({defined} defined so far)"
                ));
            }
            defined + raw
        }
    };
    u32::try_from(index).map_err(|_| format!("vertex index {raw} does not fit in 32 bits"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<MeshArrays> {
        read_obj(text.as_bytes())
    }

    fn format_message(text: &str) -> String {
        match read(text) {
            Err(Error::Format(m)) => m,
            other => panic!("expected a format error, got {other:?}"),
        }
    }

    #[test]
    fn reads_vertices_and_faces_ignoring_the_rest() {
        let text = "# comment\nmtllib a.mtl\nv 0 0 0\nv 1 0 0 1.0\nv 0 1 0 0.5 0.5 0.5\nvt 0 0\nvn 0 0 1\nvp 0.5\ns off\nusemtl red\nl 1 2\np 3\nf 1 2 3 # tail\n";
        let mesh = read(text).unwrap();
        assert_eq!(mesh.positions, [0., 0., 0., 1., 0., 0., 0., 1., 0.]);
        assert_eq!(mesh.triangles, [0, 1, 2]);
        assert_eq!(mesh.polygons_triangulated, 0);
    }

    #[test]
    fn reads_every_corner_form() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvn 0 0 1\nf 1 2 3\nf 1/1 2/1 3/1\nf 2//1 4//1 3//1\nf 2/1/1 4/1/1 3/1/1\n";
        let mesh = read(text).unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 1, 2, 1, 3, 2, 1, 3, 2]);
    }

    #[test]
    fn negative_indices_count_back_from_the_last_vertex_so_far() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -3/1 -1//2 -2\n";
        let mesh = read(text).unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2, 1, 3, 2]);
    }

    #[test]
    fn keeps_file_numbering_across_groups_and_unreferenced_vertices() {
        // Two objects sharing vertex 2, vertices 0 and 5 unused, faces naming vertices
        // out of first-use order: a per-model renumbering would change all of this.
        let text = "v 9 9 9\nv 1 0 0\nv 0 1 0\no first\ng part\nv 0 0 1\nf 4 3 2\no second\nv 2 2 2\nv 8 8 8\nf -3 -2 3\ng other\nf 5 4 2/1/1\n";
        let mesh = read(text).unwrap();
        assert_eq!(
            mesh.positions,
            [9., 9., 9., 1., 0., 0., 0., 1., 0., 0., 0., 1., 2., 2., 2., 8., 8., 8.]
        );
        assert_eq!(mesh.triangles, [3, 2, 1, 3, 4, 2, 4, 3, 1]);
    }

    #[test]
    fn allows_indices_of_vertices_defined_later() {
        let mesh = read("f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n").unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2]);
        let m = format_message("v 0 0 0\nf 1 2 3\nv 1 0 0\nf 1 2 4\nv 0 1 0\n");
        assert_eq!(
            m,
            "OBJ: line 4: face 1: vertex index 4 is out of range (the file has 3 vertices)"
        );
    }

    #[test]
    fn fan_triangulates_polygons() {
        let text =
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 2 0\nf 1 2 3 4\nf 1 2 3 5 4\nf 3 5 4\n";
        let mesh = read(text).unwrap();
        assert_eq!(
            mesh.triangles,
            [0, 1, 2, 0, 2, 3, 0, 1, 2, 0, 2, 4, 0, 4, 3, 2, 4, 3]
        );
        assert_eq!(mesh.polygons_triangulated, 2);
    }

    #[test]
    fn passes_nan_and_infinity_through_as_values() {
        let mesh = read("v nan 0 0\nv 1 inf 0\nv 0 1 -inf\nf 1 2 3\n").unwrap();
        assert!(mesh.positions[0].is_nan());
        assert_eq!(mesh.positions[4], f64::INFINITY);
        assert_eq!(mesh.positions[8], f64::NEG_INFINITY);
    }

    #[test]
    fn refuses_short_or_non_numeric_vertices() {
        assert_eq!(
            format_message("v 0 0 0\n\nv 1 0\n"),
            "OBJ: line 3: vertex 1: expected 3 coordinates, found 2"
        );
        assert_eq!(
            format_message("v 0 x 0\n"),
            "OBJ: line 1: vertex 0: 'x' is not a number"
        );
    }

    #[test]
    fn refuses_bad_indices_naming_the_face() {
        let head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
        assert_eq!(
            format_message(&format!("{head}f 1 2 4\n")),
            "OBJ: line 5: face 1: vertex index 4 is out of range (the file has 3 vertices)"
        );
        assert!(format_message(&format!("{head}f 0 1 2\n"))
            .starts_with("OBJ: line 5: face 1: vertex index 0 in '0'"));
        assert_eq!(
            format_message(&format!("{head}f 1 2 -4\n")),
            "OBJ: line 5: face 1: relative vertex index -4 reaches before the first vertex (3 defined so far)"
        );
        assert_eq!(
            format_message(&format!("{head}f 1 2 x/1\n")),
            "OBJ: line 5: face 1: 'x/1' does not start with a vertex index"
        );
        assert!(format_message(&format!("{head}f 1 2 /1/1\n")).contains("'/1/1' does not start"));
        assert!(format_message(&format!("{head}f 1 2 99999999999\n"))
            .contains("does not fit in 32 bits"));
    }

    #[test]
    fn refuses_faces_with_fewer_than_three_corners() {
        let head = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
        assert_eq!(
            format_message(&format!("{head}f 1 2\n")),
            "OBJ: line 4: face 0 has 2 vertices, at least 3 are needed"
        );
        assert!(format_message(&format!("{head}f\n")).contains("face 0 has 0 vertices"));
    }

    #[test]
    fn a_byte_order_mark_does_not_hide_the_first_vertex() {
        let mesh = read("\u{feff}v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n").unwrap();
        assert_eq!(mesh.positions, [0., 0., 0., 1., 0., 0., 0., 1., 0.]);
        assert_eq!(mesh.triangles, [0, 1, 2]);
    }

    #[test]
    fn reads_an_empty_file_as_an_empty_mesh() {
        // Whether no triangles is acceptable is the later validation's call.
        assert_eq!(read("# nothing\n").unwrap(), MeshArrays::default());
    }
}
