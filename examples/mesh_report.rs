//! One mesh, every stage below the network: read (or make) a mesh, clean it, build its
//! Laplace–Beltrami operators, its spectrum, SI-HKS, farthest point samples, geodesic
//! diameter and AGD, say what happened, and write the AGD as a coloured PLY
//! (`mesh_report_agd.ply`, blue = central, red = extremal) to look at in MeshLab.
//!
//!     cargo run --release --example mesh_report                 # a generated default, no download
//!     cargo run --release --example mesh_report -- shape.ply    # any OFF / PLY / OBJ file
//!
//! The default is a torus with the defects that real files have: a stray vertex, a
//! repeated-index triangle, a duplicate triangle and a small floating piece.

use std::time::Instant;

use ldf::progress::NoProgress;
use ldf::shapes::{concat, icosphere, torus, translate};
use ldf::spectrum::SihksParams;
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
    if let Err(e) = describe(&mesh) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

/// The spectral and geodesic stages, each timed.
fn describe(mesh: &Mesh) -> ldf::Result<()> {
    let k = 100.min(mesh.vertex_count());
    let t = Instant::now();
    let pairs = mesh.spectrum(k)?;
    let low: Vec<String> = pairs.eigenvalues[1..6.min(k)]
        .iter()
        .map(|l| format!("{l:.4}"))
        .collect();
    println!("spectrum");
    println!(
        "  k = {k}          {:.0} ms, lambda_1.. = {}, max relative residual {:.1e}",
        t.elapsed().as_secs_f64() * 1e3,
        low.join(" "),
        pairs.max_residual
    );
    let t = Instant::now();
    let sihks = mesh.sihks(k, &SihksParams::default(), &NoProgress)?;
    println!(
        "  SI-HKS          {:.0} ms, {} x 6 values",
        t.elapsed().as_secs_f64() * 1e3,
        sihks.len() / 6
    );
    let samples = mesh.default_sample_count();
    let t = Instant::now();
    let fps = mesh.sampling(samples, 0, &NoProgress)?;
    let agd = mesh.agd(samples, 0, &NoProgress)?;
    println!("geodesics");
    println!(
        "  FPS({samples}) + AGD  {:.0} ms, diameter D = {:.4}, covering radius {:.4} D",
        t.elapsed().as_secs_f64() * 1e3,
        fps.diameter,
        fps.covering_radius / fps.diameter
    );
    let (lo, hi) = agd
        .values
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), &v| (l.min(v), h.max(v)));
    println!("  AGD             range [{lo:.3}, {hi:.3}], area-weighted mean 1");

    let colors: Vec<u8> = agd
        .values
        .iter()
        .flat_map(|&v| {
            let x = ((v - lo) / (hi - lo).max(1e-12)).clamp(0.0, 1.0);
            [
                (255.0 * x) as u8,
                (64.0 + 96.0 * (1.0 - (2.0 * x - 1.0).abs())) as u8,
                (255.0 * (1.0 - x)) as u8,
            ]
        })
        .collect();
    let positions: Vec<f64> = mesh.positions().iter().flatten().copied().collect();
    let triangles: Vec<u32> = mesh.triangles().iter().flatten().copied().collect();
    let path = "mesh_report_agd.ply";
    let file = std::fs::File::create(path).map_err(|e| ldf::Error::Io(format!("{path}: {e}")))?;
    ldf::mesh::io::write_ply(
        std::io::BufWriter::new(file),
        &positions,
        &triangles,
        Some(&colors),
    )?;
    println!("wrote             {path} (the kept mesh coloured by AGD)");
    Ok(())
}
