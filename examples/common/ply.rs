//! Vertex-coloured binary PLY files a person opens in MeshLab, written with the PLY
//! crate the library reads with.

use std::path::Path;

use ply_rs_bw::ply::{
    Addable, DefaultElement, ElementDef, Encoding, Ply, Property, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;

/// Writes `positions` and `triangles` with one RGB colour per vertex.
pub fn write_coloured(
    path: &Path,
    positions: &[[f64; 3]],
    triangles: &[[u32; 3]],
    colours: &[[u8; 3]],
) -> Result<(), String> {
    assert_eq!(positions.len(), colours.len());
    let mut ply = Ply::<DefaultElement>::new();
    ply.header.encoding = Encoding::BinaryLittleEndian;
    ply.header.comments.push("written by libldf".into());
    let mut vertex = ElementDef::new("vertex".into());
    for name in ["x", "y", "z"] {
        vertex.properties.add(PropertyDef::new(
            name.into(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    for name in ["red", "green", "blue"] {
        vertex.properties.add(PropertyDef::new(
            name.into(),
            PropertyType::Scalar(ScalarType::UChar),
        ));
    }
    ply.header.elements.add(vertex);
    let mut face = ElementDef::new("face".into());
    face.properties.add(PropertyDef::new(
        "vertex_indices".into(),
        PropertyType::List(ScalarType::UChar, ScalarType::Int),
    ));
    ply.header.elements.add(face);
    let vertices = positions
        .iter()
        .zip(colours)
        .map(|(p, c)| {
            let mut e = DefaultElement::new();
            for (name, x) in ["x", "y", "z"].iter().zip(p) {
                e.insert(name.to_string(), Property::Float(*x as f32));
            }
            for (name, x) in ["red", "green", "blue"].iter().zip(c) {
                e.insert(name.to_string(), Property::UChar(*x));
            }
            e
        })
        .collect();
    ply.payload.insert("vertex".into(), vertices);
    let faces = triangles
        .iter()
        .map(|t| {
            let mut e = DefaultElement::new();
            e.insert(
                "vertex_indices".into(),
                Property::ListInt(t.iter().map(|&v| v as i32).collect()),
            );
            e
        })
        .collect();
    ply.payload.insert("face".into(), faces);
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?,
    );
    Writer::new()
        .write_ply(&mut file, &mut ply)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(())
}

/// A colour per vertex that varies smoothly over the shape: the position in the
/// bounding box, each axis one channel, so every region has its own hue.
pub fn position_colours(positions: &[[f64; 3]]) -> Vec<[u8; 3]> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in positions {
        for c in 0..3 {
            lo[c] = lo[c].min(p[c]);
            hi[c] = hi[c].max(p[c]);
        }
    }
    positions
        .iter()
        .map(|p| {
            let mut rgb = [0u8; 3];
            for c in 0..3 {
                let t = if hi[c] > lo[c] {
                    (p[c] - lo[c]) / (hi[c] - lo[c])
                } else {
                    0.5
                };
                rgb[c] = (30.0 + 225.0 * t).round() as u8;
            }
            rgb
        })
        .collect()
}
