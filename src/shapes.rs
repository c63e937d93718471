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

/// A unit sphere of `rings + 1` latitude rings (poles included) of `around` vertices,
/// each ring turned half a step from the last, triangulated ring to ring: with many
/// rings and few vertices around, every triangle between two rings is a sliver with an
/// obtuse angle of about 150 degrees.
pub fn sliver_sphere(rings: usize, around: usize) -> Arrays {
    use std::f64::consts::PI;
    let mut p = vec![0.0, 0.0, 1.0];
    for i in 1..rings {
        let theta = PI * i as f64 / rings as f64;
        for j in 0..around {
            let phi = 2.0 * PI * (j as f64 + 0.5 * (i % 2) as f64) / around as f64;
            p.extend([
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ]);
        }
    }
    p.extend([0.0, 0.0, -1.0]);
    let ring = |i: usize, j: usize| (1 + (i - 1) * around + j % around) as u32;
    let south = (1 + (rings - 1) * around) as u32;
    let mut t = Vec::new();
    for j in 0..around {
        t.extend([0, ring(1, j), ring(1, j + 1)]);
        t.extend([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        // Ring i + 1 is turned half a step forward (i odd) or back (i even) from i.
        for j in 0..around {
            if i % 2 == 1 {
                // Ring i's j, j + 1 lie half a step after ring i + 1's j, j + 1.
                t.extend([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
                t.extend([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
            } else {
                t.extend([ring(i, j), ring(i + 1, j), ring(i, j + 1)]);
                t.extend([ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)]);
            }
        }
    }
    (p, t)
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

/// A bump on an [`articulated_tube_with`]: where along the tube (0 to 4) and around it
/// (radians; 0 points away from the bend plane's centre, pi/2 along +y), its relative
/// height and its width along the tube.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TubeBump {
    /// Where along the tube, from 0 (one end) to 4 (the other).
    pub along: f64,
    /// Where around the tube, in radians (0 away from the bend plane's centre, pi/2
    /// along +y).
    pub around: f64,
    /// Its height, relative to the tube's radius.
    pub height: f64,
    /// Its width along the tube (the Gaussian's scale, in the units of `along`).
    pub width: f64,
}

const fn bump(along: f64, around: f64, height: f64, width: f64) -> TubeBump {
    TubeBump {
        along,
        around,
        height,
        width,
    }
}

/// Three bumps at different places: no two regions of the tube look alike.
pub const ASYMMETRIC_BUMPS: [TubeBump; 3] = [
    bump(0.7, 0.0, 0.45, 0.22),
    bump(2.1, 2.2, 0.35, 0.3),
    bump(3.3, 4.1, 0.55, 0.2),
];

/// Bumps in mirror pairs across the bend plane (`around` and `-around`): the tube has
/// an intrinsic left-right symmetry, as a body does.
pub const SYMMETRIC_BUMPS: [TubeBump; 5] = [
    bump(0.7, 0.0, 0.45, 0.22),
    bump(2.1, 1.2, 0.4, 0.3),
    bump(2.1, -1.2, 0.4, 0.3),
    bump(3.3, 2.4, 0.55, 0.2),
    bump(3.3, -2.4, 0.55, 0.2),
];

/// [`articulated_tube_with`] and the [`ASYMMETRIC_BUMPS`].
pub fn articulated_tube(angles: [f64; 3], rings: usize, around: usize) -> Arrays {
    articulated_tube_with(angles, rings, around, &ASYMMETRIC_BUMPS)
}

/// An articulated tube: a closed, rounded tube of length 4 along a skeleton in the
/// xz-plane with three joints (at a quarter, half and three quarters of its length)
/// bent by `angles` (radians), with a radius that varies along it and `bumps`. Every
/// pose has the same connectivity and numbering (vertex `k` is the same material point),
/// and bending is close to isometric (the joints are wide next to the radius), so a
/// family of poses is a near-isometric data set with known correspondence. With
/// bumps symmetric across the xz-plane, `y -> -y` maps the tube onto itself. `rings`
/// circles of `around` vertices plus two poles: `rings * around + 2` vertices; outward
/// orientation.
pub fn articulated_tube_with(
    angles: [f64; 3],
    rings: usize,
    around: usize,
    bumps: &[TubeBump],
) -> Arrays {
    const LENGTH: f64 = 4.0;
    const JOINT_WIDTH: f64 = 0.6;
    let rings = rings.max(3);
    let around = around.max(3);
    let joints = [LENGTH / 4.0, LENGTH / 2.0, 3.0 * LENGTH / 4.0];
    let smooth = |x: f64| {
        let t = x.clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    let heading = |s: f64| -> f64 {
        joints
            .iter()
            .zip(angles)
            .map(|(&j, a)| a * smooth((s - j) / JOINT_WIDTH + 0.5))
            .sum()
    };
    // The skeleton by the midpoint rule on a fine step; `centre(s)` interpolates it.
    let steps = 4000;
    let h = LENGTH / steps as f64;
    let mut skeleton = vec![[0.0f64; 2]; steps + 1];
    for k in 0..steps {
        let phi = heading((k as f64 + 0.5) * h);
        skeleton[k + 1] = [
            skeleton[k][0] + h * phi.cos(),
            skeleton[k][1] + h * phi.sin(),
        ];
    }
    let centre = |s: f64| -> [f64; 2] {
        let x = (s / h).clamp(0.0, steps as f64);
        let k = (x.floor() as usize).min(steps - 1);
        let f = x - k as f64;
        [
            skeleton[k][0] * (1.0 - f) + skeleton[k + 1][0] * f,
            skeleton[k][1] * (1.0 - f) + skeleton[k + 1][1] * f,
        ]
    };
    let radius = |s: f64, theta: f64| -> f64 {
        let u = 2.0 * s / LENGTH - 1.0;
        let profile = 0.32 + 0.06 * (1.5 * PI * s / LENGTH).sin() + 0.04 * s / LENGTH;
        let cap = (1.0 - u.powi(8)).max(0.0).sqrt();
        let bumps: f64 = bumps
            .iter()
            .map(|b| {
                let mut d = (theta - b.around).rem_euclid(2.0 * PI);
                if d > PI {
                    d -= 2.0 * PI;
                }
                b.height * (-((s - b.along) / b.width).powi(2) - (d / 0.6).powi(2)).exp()
            })
            .sum();
        profile * cap * (1.0 + bumps)
    };
    let point = |s: f64, theta: f64| -> [f64; 3] {
        let c = centre(s);
        let phi = heading(s);
        let (t, r) = (theta, radius(s, theta));
        // Normal in the skeleton's plane, binormal along y.
        let n = [-phi.sin(), phi.cos()];
        [
            c[0] + r * t.cos() * n[0],
            r * t.sin(),
            c[1] + r * t.cos() * n[1],
        ]
    };
    let mut positions = Vec::with_capacity((rings * around + 2) * 3);
    positions.extend(point(0.0, 0.0));
    for i in 0..rings {
        // Rings closer together near the rounded ends, where the surface turns fast.
        let x = (i as f64 + 1.0) / (rings as f64 + 1.0);
        let s = LENGTH * (0.5 - 0.5 * (PI * x).cos());
        for j in 0..around {
            positions.extend(point(s, 2.0 * PI * j as f64 / around as f64));
        }
    }
    positions.extend(point(LENGTH, 0.0));
    let last = (rings * around + 1) as u32;
    let id = |i: usize, j: usize| (1 + i * around + j % around) as u32;
    let mut triangles = Vec::with_capacity(rings * around * 6);
    // Rings advance along the skeleton's tangent T and columns around it; T x (around)
    // points outward, so each quad is (i, j), (i + 1, j), (i + 1, j + 1), ...
    for j in 0..around {
        triangles.extend([0, id(0, j), id(0, j + 1)]);
    }
    for i in 0..rings - 1 {
        for j in 0..around {
            triangles.extend([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            triangles.extend([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
        }
    }
    for j in 0..around {
        triangles.extend([last, id(rings - 1, j + 1), id(rings - 1, j)]);
    }
    (positions, triangles)
}

/// The vertex map of `y -> -y` on an [`articulated_tube_with`] of this resolution: the
/// left-right symmetry when its bumps are symmetric ([`SYMMETRIC_BUMPS`]).
pub fn articulated_tube_mirror(rings: usize, around: usize) -> Vec<u32> {
    let (rings, around) = (rings.max(3), around.max(3));
    let mut map = Vec::with_capacity(rings * around + 2);
    map.push(0);
    for i in 0..rings {
        for j in 0..around {
            map.push((1 + i * around + (around - j) % around) as u32);
        }
    }
    map.push((rings * around + 1) as u32);
    map
}
