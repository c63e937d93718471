//! What the fuzz targets (fuzz/fuzz_targets/*.rs) and the in-process mutation test
//! (tests/mutation.rs) share: the targets, each bytes -> a status (never a panic, an
//! abort or unbounded work), and the seed inputs, made by the project's own code (small
//! generated meshes in each format, tiny trained codebook, network and model files; no
//! research data).
#![allow(dead_code)]

use ldf::codebook::descriptor::DescriptorKind;
use ldf::codebook::kmeans::ClusterParams;
use ldf::codebook::{Codebook, CodebookParams};
use ldf::dbn::{Dbn, DbnParams, Quiet};
use ldf::extract::{ExtractParams, FeatureKind};
use ldf::lgabof::LgaBofParams;
use ldf::mesh::io::{read_mesh_bytes, write_obj, write_off, write_ply};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::{grid, icosphere, torus};
use ldf::Mesh;

/// The fuzz targets, by name (as in fuzz/Cargo.toml).
pub const TARGETS: &[&str] = &[
    "read_ply",
    "read_off",
    "read_obj",
    "mesh_new",
    "load_codebook",
    "load_dbn",
    "load_model",
];

/// Runs target `name` on `data`; `Ok` or `Err` are both fine, a panic is the finding.
/// Returns whether the input was accepted (for statistics).
pub fn run(name: &str, data: &[u8]) -> bool {
    match name {
        "read_ply" => read_mesh(data, "ply"),
        "read_off" => read_mesh(data, "off"),
        "read_obj" => read_mesh(data, "obj"),
        "mesh_new" => mesh_new(data),
        "load_codebook" => load_codebook(data),
        "load_dbn" => load_dbn(data),
        "load_model" => load_model(data),
        other => panic!("no fuzz target {other}"),
    }
}

/// The reader by content, then a mesh of what it read when it is small.
pub fn read_mesh(data: &[u8], format: &str) -> bool {
    let Ok(arrays) = read_mesh_bytes(data, format) else {
        return false;
    };
    if arrays.positions.len() <= 3 * 4096 {
        let _ = Mesh::new(&arrays.positions, &arrays.triangles);
    }
    true
}

/// Arbitrary arrays to `Mesh::new`: the first two bytes (little-endian) are the vertex
/// count `n`, then `24 n` bytes of coordinates (f64, little-endian; fewer if the input
/// ends), the rest triangle corners (u32).
pub fn mesh_new(data: &[u8]) -> bool {
    if data.len() < 2 {
        return false;
    }
    let n = u16::from_le_bytes([data[0], data[1]]) as usize;
    let rest = &data[2..];
    let (a, b) = rest.split_at((24 * n).min(rest.len()));
    let positions: Vec<f64> = a
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let triangles: Vec<u32> = b
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().unwrap()))
        .collect();
    let n = positions.len() - positions.len() % 3;
    let m = triangles.len() - triangles.len() % 3;
    match Mesh::new(&positions[..n], &triangles[..m]) {
        Ok(mesh) => {
            let _ = (mesh.total_area(), mesh.report(), mesh.mean_edge_length());
            true
        }
        Err(_) => false,
    }
}

/// A small mesh to use what loaded on (42 vertices: every stored count is capped by it).
pub fn small_mesh() -> Mesh {
    let (p, t) = icosphere(1);
    Mesh::new(&p, &t).unwrap()
}

pub fn load_codebook(data: &[u8]) -> bool {
    let Ok(cb) = Codebook::from_bytes(data) else {
        return false;
    };
    match cb.descriptor.kind {
        DescriptorKind::Custom(dim) if dim <= 1 << 12 => {
            let rows: Vec<f64> = (0..3 * dim).map(|i| (i % 5) as f64).collect();
            let _ = cb.assign(&rows);
        }
        DescriptorKind::Custom(_) => {}
        _ if cb.size() <= 256 => {
            let mesh = small_mesh();
            let _ = cb.lgabof(&mesh, &[0, 5, 17], &LgaBofParams::default(), &NoProgress);
        }
        _ => {}
    }
    true
}

pub fn load_dbn(data: &[u8]) -> bool {
    let Ok(dbn) = Dbn::from_bytes(data) else {
        return false;
    };
    let cols = dbn.input_dim();
    if cols <= 1 << 16 {
        let rows = 3;
        let input: Vec<f32> = (0..rows * cols).map(|i| (i % 7) as f32 / 7.0).collect();
        let _ = dbn.forward(&input, rows, cols);
    }
    true
}

pub fn load_model(data: &[u8]) -> bool {
    let Ok(model) = Model::from_bytes(data) else {
        return false;
    };
    if model.codebook.size() <= 256 {
        let mesh = small_mesh();
        for kind in [FeatureKind::Ldf, FeatureKind::LgaBof, FeatureKind::Sihks] {
            let params = ExtractParams {
                kind,
                geometry: true,
                basis: false,
            };
            let _ = model.extract_with(&mesh, None, &params, &NoProgress);
        }
    }
    true
}

/// One seed input: the target it is for, a file name, its bytes.
pub struct Seed {
    pub target: &'static str,
    pub name: String,
    pub bytes: Vec<u8>,
}

fn meshes() -> Vec<(&'static str, ldf::shapes::Arrays)> {
    vec![
        ("icosphere1", icosphere(1)),
        ("grid3", grid(3, 3, 1.0, 1.0)),
        ("torus", torus(1.0, 0.3, 6, 4)),
    ]
}

fn tiny_codebook_params() -> CodebookParams {
    CodebookParams {
        clustering: ClusterParams {
            k: 4,
            ..ClusterParams::default()
        },
        ..CodebookParams::default()
    }
}

/// The seeds of every target.
pub fn seeds() -> Vec<Seed> {
    let mut out = Vec::new();
    let mut push = |target: &'static str, name: String, bytes: Vec<u8>| {
        out.push(Seed {
            target,
            name,
            bytes,
        })
    };
    for (name, (p, t)) in meshes() {
        let mut b = Vec::new();
        write_off(&mut b, &p, &t).unwrap();
        push("read_off", format!("{name}.off"), b);
        let mut b = Vec::new();
        write_obj(&mut b, &p, &t).unwrap();
        push("read_obj", format!("{name}.obj"), b);
        let mut b = Vec::new();
        write_ply(&mut b, &p, &t, None).unwrap();
        push("read_ply", format!("{name}.ply"), b);
        let colors = vec![200u8; p.len()];
        let mut b = Vec::new();
        write_ply(&mut b, &p, &t, Some(&colors)).unwrap();
        push("read_ply", format!("{name}-colors.ply"), b);
        let mut b = ((p.len() / 3) as u16).to_le_bytes().to_vec();
        b.extend(p.iter().flat_map(|x| x.to_le_bytes()));
        b.extend(t.iter().flat_map(|x| x.to_le_bytes()));
        push("mesh_new", format!("{name}.bin"), b);
    }
    // What the writers do not write: comments, polygons, relative and slashed OBJ
    // indices, a byte-order mark, ASCII and big-endian PLY, list types.
    let text: &[(&str, &str, &str)] = &[
        (
            "read_off",
            "quads.off",
            "OFF\n# a comment\n5 2 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n0.5 0.5 1\n4 0 1 2 3\n3 0 1 4\n",
        ),
        (
            "read_off",
            "bom.off",
            "\u{feff}OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
        ),
        (
            "read_obj",
            "slashes.obj",
            "# obj\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\n\
             f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -3//1 -1//1\no part\ng g\nusemtl m\ns off\n",
        ),
        (
            "read_obj",
            "bom.obj",
            "\u{feff}v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        ),
        (
            "read_ply",
            "ascii.ply",
            "ply\nformat ascii 1.0\ncomment made by the seeds\nelement vertex 4\n\
             property float x\nproperty float y\nproperty float z\nelement face 2\n\
             property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n\
             3 0 1 2\n3 0 2 3\n",
        ),
        (
            "read_ply",
            "ascii-quad.ply",
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\n\
             property double z\nproperty uchar red\nelement face 1\n\
             property list ushort uint vertex_index\nend_header\n0 0 0 1\n1 0 0 2\n1 1 0 3\n\
             0 1 0 4\n4 0 1 2 3\n",
        ),
    ];
    for &(target, name, body) in text {
        push(target, name.to_string(), body.as_bytes().to_vec());
    }
    let mut be = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n\
        property float y\nproperty float z\nelement face 1\n\
        property list uchar int vertex_indices\nend_header\n"
        .to_vec();
    for v in [[0f32, 0., 0.], [1., 0., 0.], [0., 1., 0.]] {
        for x in v {
            be.extend(x.to_be_bytes());
        }
    }
    be.push(3);
    for i in 0i32..3 {
        be.extend(i.to_be_bytes());
    }
    push("read_ply", "big-endian.ply".into(), be);

    // A tiny model (its codebook and network also stand alone).
    let (p, t) = icosphere(2);
    let mesh = Mesh::new(&p, &t).unwrap();
    let params = ModelParams {
        codebook: tiny_codebook_params(),
        dbn: DbnParams {
            hidden: vec![6, 3],
            epochs: 2,
            ..DbnParams::default()
        },
        samples: 16,
        ..ModelParams::default()
    };
    let model = Model::train(&[&mesh], &params, &NoProgress).unwrap();
    push(
        "load_model",
        "tiny.ldfm".into(),
        model.to_file().to_bytes().unwrap(),
    );
    push(
        "load_codebook",
        "tiny.ldfc".into(),
        model.codebook.to_file().to_bytes().unwrap(),
    );
    push(
        "load_dbn",
        "tiny.ldfn".into(),
        model.dbn.to_file().to_bytes().unwrap(),
    );
    // A codebook of caller-computed descriptors, and a network on Gaussian inputs.
    let rows = 40;
    let descriptors: Vec<f64> = (0..rows * 3).map(|i| ((i * 37) % 11) as f64).collect();
    let params = tiny_codebook_params();
    if let Ok(cb) = Codebook::train_on_descriptors(&[&descriptors], 3, &params, &NoProgress) {
        push(
            "load_codebook",
            "custom.ldfc".into(),
            cb.to_file().to_bytes().unwrap(),
        );
    }
    let data: Vec<f32> = (0..rows * 5).map(|i| ((i * 13) % 9) as f32 / 9.0).collect();
    let dbn = Dbn::train(
        &data,
        rows,
        5,
        &DbnParams {
            hidden: vec![4],
            epochs: 1,
            ..DbnParams::default()
        },
        &Quiet,
    )
    .unwrap();
    push(
        "load_dbn",
        "five.ldfn".into(),
        dbn.to_file().to_bytes().unwrap(),
    );
    out
}
