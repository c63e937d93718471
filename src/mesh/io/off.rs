//! The OFF reader, written by hand: the format is a few lines of text, and a reader of
//! our own can say exactly which line is wrong.
//!
//! Accepted: the `OFF` keyword alone on its line or followed by the counts
//! (`OFF 8 6 0`), no keyword at all (the file starts with the counts, which the format
//! allows), the `ST`, `C` and `N` prefixes (`COFF`, `NOFF`, `CNOFF`...) whose extra
//! per-vertex columns (texture coordinates, colour, normal) are ignored, an edge count
//! that is missing, `#` comments, blank lines, and numbers after a face's indices (a
//! face colour), which are ignored. Each vertex and each face is on a line of its own.
//! Refused with a message: binary OFF, 4-dimensional (`4OFF`) and n-dimensional
//! (`nOFF`) files.

use super::{check_index, reserve_for, too_few_corners, MeshArrays, TextLines, TriangleSink};
use crate::error::{Error, Result};
use std::io::BufRead;

/// Reads an ASCII OFF mesh (see the module doc for what is accepted).
pub fn read_off<R: BufRead>(reader: R) -> Result<MeshArrays> {
    let mut lines = TextLines::new(reader, "OFF", 0);
    let (vertex_count, face_count) = read_counts(&mut lines)?;

    let mut positions = Vec::with_capacity(3 * reserve_for(vertex_count));
    for vertex in 0..vertex_count {
        let Some((line, text)) = lines.next_content()? else {
            return Err(format_error(format!(
                "header declares {vertex_count} vertices but the file ends after {vertex}"
            )));
        };
        let mut tokens = text.split_ascii_whitespace();
        for found in 0..3 {
            let Some(token) = tokens.next() else {
                return Err(format_error(format!(
                    "line {line}: vertex {vertex}: expected 3 coordinates, found {found}"
                )));
            };
            // f64's parser reads `nan` and `inf` too: those pass, for the later check.
            let value: f64 = token.parse().map_err(|_| {
                format_error(format!(
                    "line {line}: vertex {vertex}: '{token}' is not a number"
                ))
            })?;
            positions.push(value);
        }
    }

    let mut sink = TriangleSink::with_faces(face_count);
    let mut corners = Vec::new();
    for face in 0..face_count {
        let Some((line, text)) = lines.next_content()? else {
            return Err(format_error(format!(
                "header declares {face_count} faces but the file ends after {face}"
            )));
        };
        let at = |message: String| format_error(format!("line {line}: {message}"));
        let mut tokens = text.split_ascii_whitespace();
        // `next_content` only yields lines with content, so there is a first token.
        let first = tokens.next().unwrap_or_default();
        let declared: usize = first.parse().map_err(|_| {
            at(format!(
                "face {face}: corner count '{first}' is not a non-negative integer"
            ))
        })?;
        if let Some(message) = too_few_corners(face, declared) {
            return Err(at(message));
        }
        corners.clear();
        // Taking at most `declared` tokens bounds the work by the line's length, whatever
        // the count says; numbers after them (a face colour) are ignored.
        for token in tokens.by_ref().take(declared) {
            let raw: i64 = token
                .parse()
                .map_err(|_| at(format!("face {face}: '{token}' is not a vertex index")))?;
            let index =
                check_index(raw, vertex_count).map_err(|m| at(format!("face {face}: {m}")))?;
            corners.push(index);
        }
        if corners.len() < declared {
            return Err(at(format!(
                "face {face} declares {declared} vertices but lists {}",
                corners.len()
            )));
        }
        sink.push(&corners);
    }
    // Anything after the last face is ignored, as other readers do.
    Ok(sink.finish(positions))
}

fn format_error(message: String) -> Error {
    Error::Format(format!("OFF: {message}"))
}

/// Reads the keyword and the vertex and face counts, which may share its line.
fn read_counts<R: BufRead>(lines: &mut TextLines<R>) -> Result<(usize, usize)> {
    let Some((line, text)) = lines.next_content()? else {
        return Err(format_error("the file is empty".to_string()));
    };
    let mut tokens = text.split_ascii_whitespace();
    let first = tokens.next().unwrap_or_default();
    if first.bytes().all(|b| b.is_ascii_digit()) {
        // No keyword: the counts open the file.
        return parse_counts(line, text.split_ascii_whitespace());
    }
    check_keyword(line, first)?;
    let rest: Vec<&str> = tokens.collect();
    if rest
        .first()
        .is_some_and(|t| t.eq_ignore_ascii_case("BINARY"))
    {
        return Err(format_error(format!(
            "line {line}: binary OFF is not supported; convert the file to ASCII OFF or PLY"
        )));
    }
    if !rest.is_empty() {
        return parse_counts(line, rest.into_iter());
    }
    let Some((line, text)) = lines.next_content()? else {
        return Err(format_error(
            "the file ends before the vertex and face counts".to_string(),
        ));
    };
    parse_counts(line, text.split_ascii_whitespace())
}

/// Accepts `OFF` with the prefixes that only add per-vertex columns: `[ST][C][N]OFF`.
fn check_keyword(line: usize, keyword: &str) -> Result<()> {
    let Some(prefix) = keyword.strip_suffix("OFF") else {
        return Err(format_error(format!(
            "line {line}: expected the 'OFF' keyword, found '{keyword}'"
        )));
    };
    if prefix.contains('4') || prefix.contains('n') {
        return Err(format_error(format!(
            "line {line}: '{keyword}' declares 4- or n-dimensional vertices; only 3D OFF is supported"
        )));
    }
    let rest = prefix.strip_prefix("ST").unwrap_or(prefix);
    let rest = rest.strip_prefix('C').unwrap_or(rest);
    let rest = rest.strip_prefix('N').unwrap_or(rest);
    if !rest.is_empty() {
        return Err(format_error(format!(
            "line {line}: unknown OFF variant '{keyword}'"
        )));
    }
    Ok(())
}

/// Parses `vertices faces [edges]`; the edge count is not needed and may be absent.
fn parse_counts<'a>(
    line: usize,
    mut tokens: impl Iterator<Item = &'a str>,
) -> Result<(usize, usize)> {
    let mut count = |what: &str| -> Result<usize> {
        let Some(token) = tokens.next() else {
            return Err(format_error(format!(
                "line {line}: expected the vertex and face counts, the {what} count is missing"
            )));
        };
        token.parse().map_err(|_| {
            format_error(format!(
                "line {line}: {what} count '{token}' is not a non-negative integer"
            ))
        })
    };
    let vertices = count("vertex")?;
    let faces = count("face")?;
    Ok((vertices, faces))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<MeshArrays> {
        read_off(text.as_bytes())
    }

    /// The message of a format error; panics on success or another kind.
    fn format_message(text: &str) -> String {
        match read(text) {
            Err(Error::Format(m)) => m,
            other => panic!("expected a format error, got {other:?}"),
        }
    }

    const TETRA: &str =
        "OFF\n4 4 6\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";

    #[test]
    fn reads_a_plain_file() {
        let mesh = read(TETRA).unwrap();
        assert_eq!(
            mesh.positions,
            [0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 0., 1.]
        );
        assert_eq!(mesh.triangles, [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3]);
        assert_eq!(mesh.polygons_triangulated, 0);
    }

    #[test]
    fn reads_counts_on_the_keyword_line_comments_blank_lines_and_no_edge_count() {
        let text =
            "# made by hand\nOFF 3 1\n\n0 0 0 # origin\n  1 0 0\n\n# last one\n0 1 0\n3 0 1 2\n";
        let mesh = read(text).unwrap();
        assert_eq!(mesh.positions.len(), 9);
        assert_eq!(mesh.triangles, [0, 1, 2]);
    }

    #[test]
    fn reads_a_file_without_keyword() {
        let mesh = read("3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2]);
    }

    #[test]
    fn ignores_vertex_colours_normals_and_face_colours() {
        let text = "CNOFF\n3 1 0\n0 0 0 0 0 1 255 0 0 255\n1 0 0 0 0 1 0 255 0 255\n0 1 0 0 0 1 0 0 255 255\n3 0 1 2 0.5 0.5 0.5\n";
        let mesh = read(text).unwrap();
        assert_eq!(mesh.positions, [0., 0., 0., 1., 0., 0., 0., 1., 0.]);
        assert_eq!(mesh.triangles, [0, 1, 2]);
        assert!(read(&text.replacen("CNOFF", "COFF", 1)).is_ok());
        assert!(read(&text.replacen("CNOFF", "NOFF", 1)).is_ok());
        assert!(read(&text.replacen("CNOFF", "STOFF", 1)).is_ok());
    }

    #[test]
    fn keeps_unreferenced_vertices_in_file_order() {
        let mesh = read("OFF\n5 1 0\n9 9 9\n0 0 0\n8 8 8\n1 0 0\n0 1 0\n3 4 1 3\n").unwrap();
        assert_eq!(mesh.positions.len(), 15);
        assert_eq!(&mesh.positions[..3], [9., 9., 9.]);
        assert_eq!(mesh.triangles, [4, 1, 3]);
    }

    #[test]
    fn fan_triangulates_polygons() {
        let text = "OFF\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 2 0\n4 0 1 2 3\n3 3 2 4\n";
        let mesh = read(text).unwrap();
        assert_eq!(mesh.triangles, [0, 1, 2, 0, 2, 3, 3, 2, 4]);
        assert_eq!(mesh.polygons_triangulated, 1);
    }

    #[test]
    fn passes_nan_and_infinity_through_as_values() {
        let mesh = read("OFF\n3 1 0\nnan 0 0\n1 inf 0\n0 1 -Infinity\n3 0 1 2\n").unwrap();
        assert!(mesh.positions[0].is_nan());
        assert_eq!(mesh.positions[4], f64::INFINITY);
        assert_eq!(mesh.positions[8], f64::NEG_INFINITY);
    }

    #[test]
    fn refuses_too_few_vertices() {
        let m = format_message("OFF\n4 1 0\n0 0 0\n1 0 0\n");
        assert_eq!(
            m,
            "OFF: header declares 4 vertices but the file ends after 2"
        );
    }

    #[test]
    fn refuses_too_few_faces() {
        let m = format_message("OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert_eq!(m, "OFF: header declares 2 faces but the file ends after 1");
    }

    #[test]
    fn refuses_a_vertex_with_two_coordinates() {
        let m = format_message("OFF\n3 1 0\n0 0 0\n# gap\n1 0\n0 1 0\n3 0 1 2\n");
        assert_eq!(m, "OFF: line 5: vertex 1: expected 3 coordinates, found 2");
    }

    #[test]
    fn refuses_non_numeric_tokens() {
        let m = format_message("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n");
        assert_eq!(m, "OFF: line 4: vertex 1: 'x' is not a number");
        let m = format_message("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 one 2\n");
        assert_eq!(m, "OFF: line 6: face 0: 'one' is not a vertex index");
        let m = format_message("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\nthree 0 1 2\n");
        assert!(m.contains("line 6: face 0: corner count 'three'"), "{m}");
        let m = format_message("OFF\nthree 1 0\n");
        assert!(m.contains("line 2: vertex count 'three'"), "{m}");
        let m = format_message("OFF\n3\n");
        assert!(
            m.contains("line 2") && m.contains("face count is missing"),
            "{m}"
        );
    }

    #[test]
    fn refuses_negative_and_out_of_range_indices_naming_the_face() {
        let head = "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
        let m = format_message(&format!("{head}3 0 -1 2\n"));
        assert_eq!(m, "OFF: line 7: face 1: vertex index -1 is negative");
        let m = format_message(&format!("{head}3 0 1 3\n"));
        assert_eq!(
            m,
            "OFF: line 7: face 1: vertex index 3 is out of range (the file has 3 vertices)"
        );
    }

    #[test]
    fn refuses_faces_with_fewer_than_three_corners() {
        let m = format_message("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n");
        assert_eq!(
            m,
            "OFF: line 6: face 0 has 2 vertices, at least 3 are needed"
        );
    }

    #[test]
    fn refuses_a_face_listing_fewer_indices_than_it_declares() {
        let m = format_message("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n");
        assert_eq!(m, "OFF: line 6: face 0 declares 4 vertices but lists 3");
        // A huge corner count costs nothing: the line holds the indices, not the count.
        let m = format_message("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n1000000000000 0 1 2\n");
        assert!(
            m.contains("declares 1000000000000 vertices but lists 3"),
            "{m}"
        );
    }

    #[test]
    fn absurd_counts_fail_when_the_data_runs_out() {
        let m = format_message("OFF\n1000000000000000 1 0\n0 0 0\n");
        assert_eq!(
            m,
            "OFF: header declares 1000000000000000 vertices but the file ends after 1"
        );
        let m = format_message("OFF\n3 1000000000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
        assert!(
            m.contains("1000000000000000 faces but the file ends after 1"),
            "{m}"
        );
    }

    #[test]
    fn refuses_binary_off() {
        let m = format_message("OFF BINARY\n\u{0}\u{0}\u{0}\u{3}");
        assert!(m.contains("line 1: binary OFF is not supported"), "{m}");
        let mut bytes = b"OFF\n3 1 0\n".to_vec();
        bytes.extend_from_slice(&[0x80, 0xff, 0x00, 0x3f, b'\n']);
        let err = read_off(&bytes[..]).unwrap_err();
        assert!(
            matches!(&err, Error::Format(m) if m.contains("line 3 is not UTF-8")),
            "{err}"
        );
    }

    #[test]
    fn refuses_other_keywords_and_dimensions() {
        assert_eq!(format_message(""), "OFF: the file is empty");
        assert_eq!(
            format_message("# only a comment\n"),
            "OFF: the file is empty"
        );
        let m = format_message("ply\nformat ascii 1.0\n");
        assert_eq!(m, "OFF: line 1: expected the 'OFF' keyword, found 'ply'");
        assert!(format_message("4OFF\n1 0 0\n0 0 0 0\n").contains("4- or n-dimensional"));
        assert!(format_message("nOFF\n4\n1 0 0\n").contains("4- or n-dimensional"));
        assert!(format_message("XOFF\n1 0 0\n").contains("unknown OFF variant 'XOFF'"));
        assert!(format_message("OFF\n").contains("ends before the vertex and face counts"));
    }

    #[test]
    fn a_byte_order_mark_does_not_hide_the_keyword() {
        let mesh = read(&format!("\u{feff}{TETRA}")).unwrap();
        assert_eq!(mesh.triangles.len(), 12);
    }

    #[test]
    fn ignores_content_after_the_last_face() {
        let mesh = read(&format!("{TETRA}3 0 1 2\nwhatever\n")).unwrap();
        assert_eq!(mesh.triangles.len(), 12);
    }
}
