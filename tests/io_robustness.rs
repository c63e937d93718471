//! Corrupted mesh files never crash or hang the readers: every truncation and a few
//! thousand random byte edits of valid OFF, OBJ, ASCII PLY and binary PLY files give
//! either arrays or an error.

use ldf::mesh::io::{read_obj, read_off, read_ply, write_obj, write_off, write_ply, MeshArrays};
use ldf::shapes::icosphere;

type Reader = fn(&[u8]) -> ldf::Result<MeshArrays>;

fn files() -> Vec<(&'static str, Vec<u8>, Reader)> {
    let (p, t) = icosphere(1);
    let mut off = Vec::new();
    write_off(&mut off, &p, &t).unwrap();
    let mut obj = Vec::new();
    write_obj(&mut obj, &p, &t).unwrap();
    let mut ply = Vec::new();
    write_ply(&mut ply, &p, &t, None).unwrap();
    let ascii_ply = {
        let mut s = String::from(
            "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n",
        );
        s += "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n";
        s += "0 0 0\n1 0 0\n0 1 0\n1 1 0\n3 0 1 2\n3 1 3 2\n";
        s.into_bytes()
    };
    vec![
        ("OFF", off, |b| read_off(b)),
        ("OBJ", obj, |b| read_obj(b)),
        ("binary PLY", ply, |b| read_ply(b)),
        ("ASCII PLY", ascii_ply, |b| read_ply(b)),
    ]
}

#[test]
fn every_truncation_is_read_or_refused() {
    for (name, bytes, read) in files() {
        assert!(read(&bytes).is_ok(), "{name}: the intact file must read");
        for len in 0..bytes.len() {
            // Either outcome is fine; a panic fails the test.
            let _ = read(&bytes[..len]);
        }
    }
}

#[test]
fn random_byte_edits_are_read_or_refused() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for (_, bytes, read) in files() {
        for _ in 0..1500 {
            let mut b = bytes.clone();
            for _ in 0..1 + next() % 4 {
                let at = (next() % b.len() as u64) as usize;
                b[at] = match next() % 4 {
                    0 => b'\n',
                    1 => b'9',
                    2 => 0xff,
                    _ => next() as u8,
                };
            }
            if let Ok(m) = read(&b) {
                // Whatever was read is internally consistent.
                let n = (m.positions.len() / 3) as u32;
                assert!(m.positions.len() % 3 == 0 && m.triangles.len() % 3 == 0);
                assert!(m.triangles.iter().all(|&i| i < n));
                // And the mesh builder takes it or refuses it cleanly.
                let _ = ldf::Mesh::new(&m.positions, &m.triangles);
            }
        }
    }
}
