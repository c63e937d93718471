//! Validation and cleaning of the caller's arrays: what is refused, what is dropped and
//! reported, and that per-vertex results go back in the caller's numbering.

use ldf::shapes::{concat, grid, icosphere, torus, translate};
use ldf::{Error, Mesh, TriangleStatus, VertexStatus};

fn invalid_mesh(r: ldf::Result<Mesh>) -> String {
    match r {
        Err(Error::InvalidMesh(m)) => m,
        Err(e) => panic!("expected InvalidMesh, got {e:?}"),
        Ok(_) => panic!("expected InvalidMesh, got a mesh"),
    }
}

#[test]
fn a_clean_sphere_is_untouched_closed_and_has_euler_characteristic_two() {
    let (p, t) = icosphere(2);
    let mesh = Mesh::new(&p, &t).unwrap();
    let r = mesh.report();
    assert!(r.is_untouched() && r.is_closed_manifold(), "{r:?}");
    assert_eq!((r.vertices, r.triangles, r.edges), (162, 320, 480));
    assert_eq!(
        (r.components, r.boundary_loops, r.euler_characteristic),
        (1, 0, 2)
    );
    assert!(mesh
        .vertex_status()
        .iter()
        .all(|&s| s == VertexStatus::Kept));
}

#[test]
fn torus_and_grid_topology() {
    let (p, t) = torus(2.0, 0.5, 24, 12);
    let r = *Mesh::new(&p, &t).unwrap().report();
    assert!(r.is_closed_manifold());
    assert_eq!(r.euler_characteristic, 0);
    let (p, t) = grid(5, 4, 1.0, 1.0);
    let r = *Mesh::new(&p, &t).unwrap().report();
    assert_eq!(
        (r.boundary_edges, r.boundary_loops, r.euler_characteristic),
        (18, 1, 1)
    );
    assert_eq!(
        (
            r.nonmanifold_edges,
            r.nonmanifold_vertices,
            r.inconsistently_oriented_edges
        ),
        (0, 0, 0)
    );
}

#[test]
fn empty_inputs_are_refused() {
    let (p, t) = icosphere(0);
    assert!(invalid_mesh(Mesh::new(&[], &t)).contains("no vertices"));
    assert!(invalid_mesh(Mesh::new(&p, &[])).contains("no triangles"));
    assert!(matches!(
        Mesh::new(&p[..7], &t),
        Err(Error::InvalidArgument(_))
    ));
    assert!(matches!(
        Mesh::new(&p, &t[..4]),
        Err(Error::InvalidArgument(_))
    ));
}

#[test]
fn non_finite_coordinates_are_refused_with_the_vertex_named() {
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let (mut p, t) = icosphere(0);
        p[3 * 5 + 1] = bad;
        let msg = invalid_mesh(Mesh::new(&p, &t));
        assert!(msg.contains("vertex 5"), "{msg}");
    }
    let (p, t) = icosphere(0);
    let mut p32: Vec<f32> = p.iter().map(|&x| x as f32).collect();
    p32[0] = f32::NAN;
    assert!(invalid_mesh(Mesh::from_f32(&p32, &t)).contains("vertex 0"));
}

#[test]
fn an_index_out_of_range_is_refused_with_the_triangle_named() {
    let (p, mut t) = icosphere(0);
    t[3 * 7 + 2] = 12;
    let msg = invalid_mesh(Mesh::new(&p, &t));
    assert!(
        msg.contains("triangle 7") && msg.contains("below 12"),
        "{msg}"
    );
    t[3 * 7 + 2] = u32::MAX;
    invalid_mesh(Mesh::new(&p, &t));
}

#[test]
fn repeated_index_zero_area_and_duplicate_triangles_are_dropped_and_reported() {
    let (mut p, mut t) = grid(3, 3, 3.0, 3.0);
    let n = (p.len() / 3) as u32;
    t.extend([0, 0, 5]); // repeated index
    t.extend([0, 1, 2]); // collinear along the bottom row: zero area
    t.extend([5, 0, 1]); // the first triangle again, other rotation
    t.extend([0, 5, 1]); // ... and flipped
    p.extend([9.0, 9.0, 9.0]); // an extra vertex nothing uses
    let mesh = Mesh::new(&p, &t).unwrap();
    let r = mesh.report();
    assert_eq!(
        (
            r.repeated_index_triangles,
            r.zero_area_triangles,
            r.duplicate_triangles
        ),
        (1, 1, 2)
    );
    assert_eq!(
        (r.unreferenced_vertices, r.triangles, r.vertices),
        (1, 18, n as usize)
    );
    let s = mesh.triangle_status();
    assert_eq!(
        &s[18..],
        &[
            TriangleStatus::RepeatedIndex,
            TriangleStatus::ZeroArea,
            TriangleStatus::Duplicate,
            TriangleStatus::Duplicate,
        ]
    );
    assert_eq!(mesh.vertex_status()[n as usize], VertexStatus::Unreferenced);
    assert_eq!(mesh.working_index(n as usize), None);
    let mass = mesh.mass_diagonal();
    assert!(mass[n as usize].is_nan());
    assert!((mass[..n as usize].iter().sum::<f64>() - 9.0).abs() < 1e-12);
    let areas = mesh.input_triangle_areas();
    assert!(areas[18..].iter().all(|a| a.is_nan()));
    assert!((areas[..18].iter().sum::<f64>() - 9.0).abs() < 1e-12);
}

#[test]
fn an_all_degenerate_mesh_is_refused_with_counts() {
    let p = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0];
    let msg = invalid_mesh(Mesh::new(&p, &[0, 1, 2, 0, 0, 1, 2, 2, 2]));
    assert!(
        msg.contains("1 repeat") || msg.contains("2 repeat"),
        "{msg}"
    );
    assert!(msg.contains("1 have zero area"), "{msg}");
    // Coincident corners are zero area too.
    invalid_mesh(Mesh::new(&[1.0; 9], &[0, 1, 2]));
}

#[test]
fn a_single_triangle_is_a_valid_mesh_with_one_boundary_loop() {
    let mesh = Mesh::new(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0], &[0, 1, 2]).unwrap();
    let r = mesh.report();
    assert_eq!(
        (r.boundary_edges, r.boundary_loops, r.euler_characteristic),
        (3, 1, 1)
    );
    assert!((mesh.total_area() - 0.5).abs() < 1e-15);
    assert_eq!(mesh.face_normals()[0], [0.0, 0.0, 1.0]);
}

#[test]
fn two_pieces_keep_the_larger_and_report_the_other() {
    let small = translate(icosphere(1), [5.0, 0.0, 0.0]);
    let big = {
        let (mut p, t) = icosphere(1);
        p.iter_mut().for_each(|x| *x *= 2.0);
        (p, t)
    };
    // Small piece first, so "largest" cannot mean "first".
    let (p, t) = concat(&[small, big]);
    let mesh = Mesh::new(&p, &t).unwrap();
    let r = mesh.report();
    assert_eq!(
        (r.components, r.vertices, r.dropped_component_vertices),
        (2, 42, 42)
    );
    assert_eq!(r.dropped_component_triangles, 80);
    assert!(mesh.vertex_status()[..42]
        .iter()
        .all(|&s| s == VertexStatus::OtherComponent));
    assert!(mesh.triangle_status()[..80]
        .iter()
        .all(|&s| s == TriangleStatus::OtherComponent));
    assert_eq!(mesh.to_input()[0], 42);
    // Per-vertex output in the caller's numbering: NaN on the dropped piece.
    let x: Vec<f64> = mesh.positions().iter().map(|q| q[0]).collect();
    let back = mesh.scatter_to_input(&x, 1);
    assert!(back[..42].iter().all(|v| v.is_nan()));
    for i in 42..84 {
        assert_eq!(back[i], p[3 * i]);
    }
}

#[test]
fn non_manifold_fans_and_bow_ties_are_kept_and_reported() {
    // Three triangles on the edge (0, 1).
    let p = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.5, 1.0, 0.0, 0.5, -1.0, 0.0, 0.5, 0.0, 1.0,
    ];
    let mesh = Mesh::new(&p, &[0, 1, 2, 1, 0, 3, 0, 1, 4]).unwrap();
    assert_eq!(mesh.report().nonmanifold_edges, 1);
    assert_eq!(mesh.report().triangles, 3);
    // Two triangles touching at vertex 0 only.
    let p = [
        0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, -1.0, 0.0, 0.0, -1.0, -1.0, 0.0,
    ];
    let mesh = Mesh::new(&p, &[0, 1, 2, 0, 3, 4]).unwrap();
    assert_eq!(
        (mesh.report().nonmanifold_vertices, mesh.report().components),
        (1, 1)
    );
}

#[test]
fn a_flipped_triangle_is_reported_as_inconsistent_orientation() {
    let (p, mut t) = grid(3, 3, 1.0, 1.0);
    // Triangle 8 is interior (cell (1,1), lower half): flip it.
    t.swap(8 * 3 + 1, 8 * 3 + 2);
    let r = *Mesh::new(&p, &t).unwrap().report();
    assert_eq!(r.inconsistently_oriented_edges, 3);
}

#[test]
fn cached_geometry_is_right_on_a_grid_and_a_sphere() {
    let (p, t) = grid(4, 2, 2.0, 1.0);
    let mesh = Mesh::new(&p, &t).unwrap();
    assert!((mesh.total_area() - 2.0).abs() < 1e-14);
    let b = mesh.bounding_box();
    assert_eq!((b.min, b.max), ([0.0; 3], [2.0, 1.0, 0.0]));
    // 0.5-by-0.5 cells: 22 axis edges of 0.5 (4x3 horizontal, 5x2 vertical), 8 diagonals.
    let expected = (22.0 * 0.5 + 8.0 * 0.5f64.hypot(0.5)) / 30.0;
    assert_eq!(mesh.edges().len(), 30);
    assert!((mesh.mean_edge_length() - expected).abs() < 1e-14);

    let (p, t) = icosphere(3);
    let mesh = Mesh::new(&p, &t).unwrap();
    let area = mesh.total_area();
    assert!(area < 4.0 * std::f64::consts::PI && area > 0.99 * 4.0 * std::f64::consts::PI);
    // Outward normals: each points away from the centre.
    for (tri, n) in mesh.triangles().iter().zip(mesh.face_normals()) {
        let c = mesh.positions()[tri[0] as usize];
        assert!(n[0] * c[0] + n[1] * c[1] + n[2] * c[2] > 0.9);
    }
}

#[test]
fn single_and_double_precision_inputs_agree() {
    let (p, t) = torus(1.0, 0.3, 16, 8);
    let p32: Vec<f32> = p.iter().map(|&x| x as f32).collect();
    let (a, b) = (
        Mesh::new(&p, &t).unwrap(),
        Mesh::from_f32(&p32, &t).unwrap(),
    );
    assert_eq!(a.report(), b.report());
    assert!((a.total_area() - b.total_area()).abs() < 1e-6 * a.total_area());
}

#[test]
fn mesh_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Mesh>();
}

/// Random triangle soups (repeated indices, duplicates, collinear points, several
/// pieces, stray vertices) never panic, and the report always adds up.
#[test]
fn random_soups_are_cleaned_consistently() {
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut next = move |n: u64| {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state % n
    };
    let mut built = 0;
    for _ in 0..300 {
        let n = 3 + next(30) as usize;
        let m = 1 + next(60) as usize;
        // Coordinates on a coarse lattice, so coincident and collinear points happen.
        let p: Vec<f64> = (0..3 * n).map(|_| next(4) as f64).collect();
        let t: Vec<u32> = (0..3 * m).map(|_| next(n as u64) as u32).collect();
        let Ok(mesh) = Mesh::new(&p, &t) else {
            continue;
        };
        built += 1;
        // A naive reference for the per-triangle verdicts (lattice coordinates make the
        // zero-area test exact).
        let mut seen = std::collections::HashSet::new();
        for (k, c) in t.chunks(3).enumerate() {
            let q = |i: u32| {
                [
                    p[3 * i as usize],
                    p[3 * i as usize + 1],
                    p[3 * i as usize + 2],
                ]
            };
            let (a, b, d) = (q(c[0]), q(c[1]), q(c[2]));
            let (u, v) = (
                [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                [d[0] - a[0], d[1] - a[1], d[2] - a[2]],
            );
            let cross = [
                u[1] * v[2] - u[2] * v[1],
                u[2] * v[0] - u[0] * v[2],
                u[0] * v[1] - u[1] * v[0],
            ];
            let mut key = [c[0], c[1], c[2]];
            key.sort_unstable();
            let want = if c[0] == c[1] || c[1] == c[2] || c[0] == c[2] {
                TriangleStatus::RepeatedIndex
            } else if cross == [0.0; 3] {
                TriangleStatus::ZeroArea
            } else if !seen.insert(key) {
                TriangleStatus::Duplicate
            } else {
                TriangleStatus::Kept
            };
            let got = mesh.triangle_status()[k];
            let agrees = got == want
                || (want == TriangleStatus::Kept && got == TriangleStatus::OtherComponent);
            assert!(agrees, "triangle {k} {c:?}: got {got:?}, want {want:?}");
        }
        let r = mesh.report();
        let dropped = r.repeated_index_triangles
            + r.zero_area_triangles
            + r.duplicate_triangles
            + r.dropped_component_triangles;
        assert_eq!(r.triangles + dropped, m);
        assert_eq!(
            r.vertices + r.unreferenced_vertices + r.dropped_component_vertices,
            n
        );
        assert_eq!(
            mesh.vertex_status()
                .iter()
                .filter(|&&s| s == VertexStatus::Kept)
                .count(),
            r.vertices
        );
        assert_eq!(
            r.euler_characteristic,
            r.vertices as i64 - r.edges as i64 + r.triangles as i64
        );
        let mass: f64 = mesh.mass_diagonal().iter().filter(|x| !x.is_nan()).sum();
        assert!((mass - mesh.total_area()).abs() <= 1e-12 * mesh.total_area().max(1.0));
        let l = mesh.stiffness_csr();
        assert!(l.values.iter().all(|v| v.is_finite()));
        for i in 0..l.n {
            let row: f64 = l.values[l.row_ptr[i]..l.row_ptr[i + 1]].iter().sum();
            assert!(row.abs() < 1e-9, "row {i} sums to {row}");
        }
    }
    assert!(
        built > 150,
        "only {built} of 300 soups gave a mesh: the generator is too harsh"
    );
}

/// Issue 25: a mesh scaled by 1e100 had an infinite area and one at 1e-100 was refused as
/// "zero area"; outside the accepted coordinate range both are refused naming the range,
/// and well inside it the area is finite and scales as it should.
#[test]
fn coordinates_outside_the_accepted_range_are_refused_naming_it() {
    let (p, t) = icosphere(1);
    let scaled = |s: f64| p.iter().map(|x| x * s).collect::<Vec<f64>>();
    let m = invalid_mesh(Mesh::new(&scaled(1e100), &t));
    assert!(
        m.contains("outside the accepted coordinate range (magnitude at most 1e30"),
        "{m}"
    );
    let m = invalid_mesh(Mesh::new(&scaled(1e-100), &t));
    assert!(
        m.contains("outside the accepted coordinate range (an extent of at least 1e-30"),
        "{m}"
    );
    assert!(!m.contains("zero area"), "{m}");
    // One far unreferenced vertex is refused too: every coordinate must be in range.
    let mut far = p.clone();
    far.extend_from_slice(&[0.0, -1e31, 0.0]);
    assert!(invalid_mesh(Mesh::new(&far, &t)).contains("vertex 42 is (0e0, -1e31, 0e0)"));
    let unit = Mesh::new(&p, &t).unwrap().total_area();
    for s in [1e25, 1e-25] {
        let mesh = Mesh::new(&scaled(s), &t).unwrap();
        assert!(mesh.report().is_untouched(), "{s}");
        let ratio = mesh.total_area() / (unit * s * s);
        assert!((ratio - 1.0).abs() < 1e-12, "{s}: {ratio}");
    }
}
