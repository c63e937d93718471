//! Meshes the library can make by itself, with known geometry: for tests, examples and
//! benchmarks that must run without any data download. Each returns row-major
//! `(positions, triangles)` arrays as a caller of [`crate::Mesh::new`] would pass them.

use std::collections::HashMap;
use std::f64::consts::PI;

/// Row-major positions (`n x 3`) and triangles (`m x 3`).
pub type Arrays = (Vec<f64>, Vec<u32>);

/// A flat `nx x ny`-cell grid on `[0, width] x [0, height]` in the plane z = 0, each
/// cell split along the same diagonal, counter-clockwise seen from +z. Vertex
/// `(i, j)` (column i, row j) has index `j * (nx + 1) + i`.
pub fn grid(nx: usize, ny: usize, width: f64, height: f64) -> Arrays {
    let mut positions = Vec::with_capacity((nx + 1) * (ny + 1) * 3);
    for j in 0..=ny {
        for i in 0..=nx {
            positions.extend([
                width * i as f64 / nx as f64,
                height * j as f64 / ny as f64,
                0.0,
            ]);
        }
    }
    let id = |i: usize, j: usize| (j * (nx + 1) + i) as u32;
    let mut triangles = Vec::with_capacity(nx * ny * 6);
    for j in 0..ny {
        for i in 0..nx {
            triangles.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.extend([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (positions, triangles)
}

/// The unit icosphere: an icosahedron with each triangle split in four `subdivisions`
/// times and the vertices pushed to the unit sphere; `10 * 4^s + 2` vertices, outward
/// (counter-clockwise) orientation.
pub fn icosphere(subdivisions: usize) -> Arrays {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    #[rustfmt::skip]
    let mut points: Vec<[f64; 3]> = [
        [-1.0, t, 0.0], [1.0, t, 0.0], [-1.0, -t, 0.0], [1.0, -t, 0.0],
        [0.0, -1.0, t], [0.0, 1.0, t], [0.0, -1.0, -t], [0.0, 1.0, -t],
        [t, 0.0, -1.0], [t, 0.0, 1.0], [-t, 0.0, -1.0], [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|&p| unit(p))
    .collect();
    #[rustfmt::skip]
    let mut faces: Vec<[u32; 3]> = vec![
        [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
        [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
        [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
        [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let mut midpoint: HashMap<(u32, u32), u32> = HashMap::new();
        let mut mid = |a: u32, b: u32, points: &mut Vec<[f64; 3]>| {
            *midpoint.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let (p, q) = (points[a as usize], points[b as usize]);
                points.push(unit([p[0] + q[0], p[1] + q[1], p[2] + q[2]]));
                (points.len() - 1) as u32
            })
        };
        let mut next = Vec::with_capacity(faces.len() * 4);
        for [a, b, c] in faces {
            let (ab, bc, ca) = (
                mid(a, b, &mut points),
                mid(b, c, &mut points),
                mid(c, a, &mut points),
            );
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        faces = next;
    }
    (
        points.into_iter().flatten().collect(),
        faces.into_iter().flatten().collect(),
    )
}

/// A torus of tube radius `r` around a circle of radius `big_r` in the xy-plane, `nu`
/// segments around the big circle and `nv` around the tube; outward orientation.
pub fn torus(big_r: f64, r: f64, nu: usize, nv: usize) -> Arrays {
    let mut positions = Vec::with_capacity(nu * nv * 3);
    for i in 0..nu {
        let u = 2.0 * PI * i as f64 / nu as f64;
        for j in 0..nv {
            let v = 2.0 * PI * j as f64 / nv as f64;
            let rho = big_r + r * v.cos();
            positions.extend([rho * u.cos(), rho * u.sin(), r * v.sin()]);
        }
    }
    let id = |i: usize, j: usize| ((i % nu) * nv + (j % nv)) as u32;
    let mut triangles = Vec::with_capacity(nu * nv * 6);
    for i in 0..nu {
        for j in 0..nv {
            triangles.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            triangles.extend([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (positions, triangles)
}

/// Concatenates meshes into one array pair (indices shifted), e.g. to make a mesh of
/// several disconnected pieces.
pub fn concat(parts: &[Arrays]) -> Arrays {
    let (mut positions, mut triangles) = (Vec::new(), Vec::new());
    for (p, t) in parts {
        let offset = (positions.len() / 3) as u32;
        positions.extend_from_slice(p);
        triangles.extend(t.iter().map(|&i| i + offset));
    }
    (positions, triangles)
}

/// Moves every vertex by `offset`.
pub fn translate((mut positions, triangles): Arrays, offset: [f64; 3]) -> Arrays {
    for p in positions.chunks_exact_mut(3) {
        for k in 0..3 {
            p[k] += offset[k];
        }
    }
    (positions, triangles)
}

fn unit(p: [f64; 3]) -> [f64; 3] {
    let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / n, p[1] / n, p[2] / n]
}
