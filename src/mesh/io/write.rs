//! The writers: ASCII OFF, OBJ, and binary little-endian PLY in the layout OpenMesh and
//! MeshLab read. Each checks the arrays first, so that nothing is written for arrays
//! that no reader would take back, and buffers its output, so that a `File` can be
//! handed over as it is.
//!
//! Coordinates go to OFF and OBJ in Rust's shortest round-trip notation, so reading
//! the file back gives the same f64 values; PLY stores them as f32.

use crate::error::{Error, Result};
use std::io::{BufWriter, Write};

/// Writes ASCII OFF: `OFF`, the counts, one vertex and one `3 a b c` face a line.
pub fn write_off<W: Write>(w: W, positions: &[f64], triangles: &[u32]) -> Result<()> {
    let (n, m) = check_arrays(positions, triangles)?;
    let io = |e| io_error("OFF", e);
    let mut w = BufWriter::new(w);
    writeln!(w, "OFF\n{n} {m} 0").map_err(io)?;
    for p in positions.chunks_exact(3) {
        writeln!(w, "{} {} {}", p[0], p[1], p[2]).map_err(io)?;
    }
    for t in triangles.chunks_exact(3) {
        writeln!(w, "3 {} {} {}", t[0], t[1], t[2]).map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Writes OBJ: `v x y z` lines, then `f a b c` lines with 1-based indices.
pub fn write_obj<W: Write>(w: W, positions: &[f64], triangles: &[u32]) -> Result<()> {
    let (n, m) = check_arrays(positions, triangles)?;
    let io = |e| io_error("OBJ", e);
    let mut w = BufWriter::new(w);
    writeln!(w, "# {n} vertices, {m} triangles").map_err(io)?;
    for p in positions.chunks_exact(3) {
        writeln!(w, "v {} {} {}", p[0], p[1], p[2]).map_err(io)?;
    }
    for t in triangles.chunks_exact(3) {
        let [a, b, c] = [t[0], t[1], t[2]].map(|i| u64::from(i) + 1);
        writeln!(w, "f {a} {b} {c}").map_err(io)?;
    }
    w.flush().map_err(io)
}

/// Binary little-endian PLY: float x y z (f32), optional per-vertex uchar red green blue
/// (colors.len() == n*3), faces as `uchar` count + `int` vertex_indices (the layout OpenMesh, MeshLab read).
pub fn write_ply<W: Write>(
    w: W,
    positions: &[f64],
    triangles: &[u32],
    colors: Option<&[u8]>,
) -> Result<()> {
    let (n, m) = check_arrays(positions, triangles)?;
    if let Some(colors) = colors {
        if colors.len() != positions.len() {
            return Err(Error::InvalidArgument(format!(
                "write_ply: {} colour values for {n} vertices (expected {}, red green blue each)",
                colors.len(),
                positions.len()
            )));
        }
    }
    // `int` indices: a vertex beyond i32's range could not be named.
    if i32::try_from(n).is_err() {
        return Err(Error::InvalidArgument(format!(
            "write_ply: {n} vertices are more than PLY's int indices can address"
        )));
    }
    let io = |e| io_error("PLY", e);
    let mut w = BufWriter::new(w);
    let color_properties = if colors.is_some() {
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
    } else {
        ""
    };
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\nelement vertex {n}\n\
         property float x\nproperty float y\nproperty float z\n{color_properties}\
         element face {m}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    .map_err(io)?;
    for (v, p) in positions.chunks_exact(3).enumerate() {
        for &x in p {
            // Rounds to the nearest f32 (the format's precision).
            w.write_all(&(x as f32).to_le_bytes()).map_err(io)?;
        }
        if let Some(colors) = colors {
            w.write_all(&colors[3 * v..3 * v + 3]).map_err(io)?;
        }
    }
    for t in triangles.chunks_exact(3) {
        w.write_all(&[3]).map_err(io)?;
        for &i in t {
            // Fits: `check_arrays` bounded `i` by `n`, which fits in i32.
            let i = i32::try_from(i).unwrap_or(i32::MAX);
            w.write_all(&i.to_le_bytes()).map_err(io)?;
        }
    }
    w.flush().map_err(io)
}

fn io_error(format: &str, error: std::io::Error) -> Error {
    Error::Io(format!("writing {format}: {error}"))
}

/// Checks that the arrays hold whole vertices and triangles and that every index names a
/// vertex; returns the vertex and triangle counts.
fn check_arrays(positions: &[f64], triangles: &[u32]) -> Result<(usize, usize)> {
    let n = positions.len() / 3;
    if positions.len() != 3 * n {
        return Err(Error::InvalidArgument(format!(
            "positions hold {} values, not a multiple of 3",
            positions.len()
        )));
    }
    let m = triangles.len() / 3;
    if triangles.len() != 3 * m {
        return Err(Error::InvalidArgument(format!(
            "triangles hold {} indices, not a multiple of 3",
            triangles.len()
        )));
    }
    if let Some(k) = triangles.iter().position(|&i| i as usize >= n) {
        return Err(Error::InvalidMesh(format!(
            "triangle {} refers to vertex {}, but there are {n} vertices",
            k / 3,
            triangles[k]
        )));
    }
    Ok((n, m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::io::{read_obj, read_off, read_ply};

    /// Coordinates that f32 does not hold exactly, and that a fixed number of decimals would
    /// not give back either.
    fn mesh() -> (Vec<f64>, Vec<u32>) {
        let positions = vec![
            0.1,
            -2.0 / 3.0,
            1e-12,
            12345.678901234567,
            1e300,
            -0.0,
            std::f64::consts::PI,
            5e-324,
            7.0,
            0.3,
            0.2,
            0.1,
        ];
        (positions, vec![0, 1, 2, 0, 2, 3, 3, 2, 1])
    }

    #[test]
    fn off_round_trips_exactly() {
        let (positions, triangles) = mesh();
        let mut bytes = Vec::new();
        write_off(&mut bytes, &positions, &triangles).unwrap();
        let back = read_off(&bytes[..]).unwrap();
        assert_eq!(back.positions, positions);
        assert_eq!(back.triangles, triangles);
        assert!(String::from_utf8(bytes)
            .unwrap()
            .starts_with("OFF\n4 3 0\n0.1 "));
    }

    #[test]
    fn obj_round_trips_exactly() {
        let (positions, triangles) = mesh();
        let mut bytes = Vec::new();
        write_obj(&mut bytes, &positions, &triangles).unwrap();
        let back = read_obj(&bytes[..]).unwrap();
        assert_eq!(back.positions, positions);
        assert_eq!(back.triangles, triangles);
        assert!(String::from_utf8(bytes).unwrap().ends_with("f 4 3 2\n"));
    }

    #[test]
    fn ply_round_trips_to_f32_precision() {
        let (positions, triangles) = mesh();
        for colors in [None, Some(&[1u8, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12][..])] {
            let mut bytes = Vec::new();
            write_ply(&mut bytes, &positions, &triangles, colors).unwrap();
            let back = read_ply(&bytes[..]).unwrap();
            let expected: Vec<f64> = positions.iter().map(|&x| f64::from(x as f32)).collect();
            assert_eq!(back.positions, expected);
            assert_eq!(back.triangles, triangles);
        }
    }

    #[test]
    fn ply_has_the_layout_openmesh_and_meshlab_read() {
        let positions = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0];
        let mut bytes = Vec::new();
        write_ply(
            &mut bytes,
            &positions,
            &[0, 1, 2],
            Some(&[10, 20, 30, 40, 50, 60, 70, 80, 90]),
        )
        .unwrap();
        let header = "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        assert_eq!(&bytes[..header.len()], header.as_bytes());
        let body = &bytes[header.len()..];
        assert_eq!(body.len(), 3 * (12 + 3) + 1 + 12);
        assert_eq!(&body[..4], &1.0f32.to_le_bytes());
        assert_eq!(&body[12..15], &[10, 20, 30]);
        assert_eq!(&body[45..], &[3, 0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
    }

    #[test]
    fn empty_arrays_write_files_that_read_back_empty() {
        let mut bytes = Vec::new();
        write_ply(&mut bytes, &[], &[], None).unwrap();
        assert_eq!(read_ply(&bytes[..]).unwrap(), Default::default());
        let mut bytes = Vec::new();
        write_off(&mut bytes, &[], &[]).unwrap();
        assert_eq!(read_off(&bytes[..]).unwrap(), Default::default());
    }

    #[test]
    fn refuses_arrays_no_reader_would_take_back() {
        let positions = [0.0; 9];
        let mut sink = Vec::new();
        for (p, t) in [
            (&positions[..8], &[0u32, 1, 2][..]),
            (&positions[..], &[0, 1][..]),
        ] {
            assert!(matches!(
                write_off(&mut sink, p, t),
                Err(Error::InvalidArgument(_))
            ));
            assert!(matches!(
                write_obj(&mut sink, p, t),
                Err(Error::InvalidArgument(_))
            ));
            assert!(matches!(
                write_ply(&mut sink, p, t, None),
                Err(Error::InvalidArgument(_))
            ));
        }
        let err = write_off(&mut sink, &positions, &[0, 1, 2, 0, 1, 3]).unwrap_err();
        assert_eq!(
            err,
            Error::InvalidMesh("triangle 1 refers to vertex 3, but there are 3 vertices".into())
        );
        let err = write_ply(&mut sink, &positions, &[0, 1, 2], Some(&[0; 8])).unwrap_err();
        assert!(
            matches!(&err, Error::InvalidArgument(m) if m.contains("8 colour values")),
            "{err:?}"
        );
        assert!(sink.is_empty(), "nothing is written for refused arrays");
    }

    /// A sink that takes a few bytes, then fails, as a full disk does.
    struct FullDisk(usize);

    impl Write for FullDisk {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            if self.0 == 0 {
                return Err(std::io::Error::other("no space left"));
            }
            let n = buf.len().min(self.0);
            self.0 -= n;
            Ok(n)
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn write_failures_are_io_errors() {
        let (positions, triangles) = mesh();
        for result in [
            write_off(FullDisk(10), &positions, &triangles),
            write_obj(FullDisk(10), &positions, &triangles),
            write_ply(FullDisk(10), &positions, &triangles, None),
        ] {
            assert!(
                matches!(&result, Err(Error::Io(m)) if m.contains("no space left")),
                "{result:?}"
            );
        }
    }
}
