//! The main job of this release: read (or make) a mesh, clean it, build its
//! Laplace–Beltrami operators, and say what happened.
//!
//!     cargo run --release --example mesh_report                 # a generated default, no download
//!     cargo run --release --example mesh_report -- shape.ply    # any OFF / PLY / OBJ file
//!
//! The default is a torus with the defects that real files have: a stray vertex, a
//! repeated-index triangle, a duplicate triangle and a small floating piece.

use std::time::Instant;

use ldf::shapes::{concat, icosphere, torus, translate};
use ldf::Mesh;

fn default_mesh() -> (Vec<f64>, Vec<u32>) {
    let (mut p, mut t) = concat(&[
        torus(2.0, 0.6, 96, 48),
        translate(icosphere(1), [0.0, 0.0, 5.0]),
    ]);
    let first = [t[0], t[1], t[2]];
    t.extend([first[0], first[0], first[1]]); // repeated index
    t.extend([first[1], first[2], first[0]]); // duplicate
    p.extend([10.0, 10.0, 10.0]); // referenced by nothing
    (p, t)
}

fn main() {
    let arg = std::env::args().nth(1);
    let started = Instant::now();
    let built = match &arg {
        Some(path) => Mesh::read(path),
        None => {
            let (p, t) = default_mesh();
            Mesh::new(&p, &t)
        }
    };
    let mesh = match built {
        Ok(m) => m,
        Err(e) => {
            eprintln!(
                "cannot use {}: {e}",
                arg.as_deref().unwrap_or("the default mesh")
            );
            std::process::exit(1);
        }
    };
    let t_mesh = started.elapsed();
    let started = Instant::now();
    let ops = mesh.operators();
    let t_ops = started.elapsed();

    let r = mesh.report();
    println!(
        "mesh: {}",
        arg.as_deref().unwrap_or("generated torus with defects")
    );
    println!(
        "  input           {} vertices, {} triangles",
        r.input_vertices, r.input_triangles
    );
    println!(
        "  kept            {} vertices, {} triangles, {} edges",
        r.vertices, r.triangles, r.edges
    );
    println!(
        "  dropped         {} repeated-index, {} zero-area, {} duplicate triangles",
        r.repeated_index_triangles, r.zero_area_triangles, r.duplicate_triangles
    );
    println!("  left out        {} unreferenced vertices; {} other component(s): {} vertices, {} triangles",
        r.unreferenced_vertices, r.components.saturating_sub(1), r.dropped_component_vertices, r.dropped_component_triangles);
    println!(
        "  topology        euler {}, {} boundary edges in {} loop(s)",
        r.euler_characteristic, r.boundary_edges, r.boundary_loops
    );
    println!(
        "  non-manifold    {} edges, {} vertices; {} inconsistently oriented edges",
        r.nonmanifold_edges, r.nonmanifold_vertices, r.inconsistently_oriented_edges
    );
    let b = mesh.bounding_box();
    println!(
        "  geometry        area {:.6}, mean edge {:.6}, bbox diagonal {:.6}",
        mesh.total_area(),
        mesh.mean_edge_length(),
        b.diagonal()
    );
    let mass_sum: f64 = ops.mass.iter().sum();
    println!("operators");
    println!(
        "  L               {} x {}, {} stored entries (PSD cotangent)",
        ops.stiffness.nrows(),
        ops.stiffness.ncols(),
        ops.stiffness_nnz()
    );
    println!("  M               lumped, sum {:.6} (= area)", mass_sum);
    println!(
        "timing            mesh {:.1} ms, operators {:.1} ms",
        t_mesh.as_secs_f64() * 1e3,
        t_ops.as_secs_f64() * 1e3
    );
}
