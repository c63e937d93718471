//! Heat-method and fast-marching distances against exact polyhedral geodesics
//! (pygeodesic, stored by tests/fixtures/make_geodesic_fixture.py) on the project's own
//! bumpy ellipsoid, and against each other. Errors are relative, over vertices more than
//! two mean edge lengths from the source (closer in, both methods' O(h) error is a
//! large fraction of a small distance). The measured values are printed.

use std::path::Path;

use ldf::Mesh;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// `(sources, rows)`: the distances from each source, one row per vertex.
fn exact() -> (Vec<u32>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(fixture("bumpy_ellipsoid.exact_geodesics.txt")).unwrap();
    let mut sources = Vec::new();
    let mut rows = Vec::new();
    for line in text.lines() {
        if let Some(s) = line.strip_prefix("# sources ") {
            sources = s.split_whitespace().map(|x| x.parse().unwrap()).collect();
        } else if !line.starts_with('#') {
            rows.push(
                line.split_whitespace()
                    .map(|x| x.parse().unwrap())
                    .collect(),
            );
        }
    }
    (sources, rows)
}

/// (mean, max) relative error of `got` against `want`, where `want > cutoff`.
fn errors(got: &[f64], want: &[f64], cutoff: f64) -> (f64, f64) {
    let (mut sum, mut count, mut worst) = (0.0, 0usize, 0.0f64);
    for (g, w) in got.iter().zip(want) {
        if *w > cutoff {
            let e = (g - w).abs() / w;
            sum += e;
            count += 1;
            worst = worst.max(e);
        }
    }
    (sum / count as f64, worst)
}

#[test]
fn heat_and_fast_marching_match_exact_geodesics_and_each_other() {
    let mesh = Mesh::read(fixture("bumpy_ellipsoid.off")).unwrap();
    let (sources, rows) = exact();
    assert_eq!(mesh.vertex_count(), rows.len(), "nothing is cleaned away");
    let cutoff = 2.0 * mesh.mean_edge_length();
    for (c, &s) in sources.iter().enumerate() {
        let want: Vec<f64> = rows.iter().map(|r| r[c]).collect();
        let heat = mesh.geodesic_distance(&[s]).unwrap();
        let fmm = mesh.local_geodesics().distances(&[s]).unwrap();
        let (heat_mean, heat_max) = errors(&heat, &want, cutoff);
        let (fmm_mean, fmm_max) = errors(&fmm, &want, cutoff);
        let (between_mean, _) = errors(&heat, &fmm, cutoff);
        eprintln!(
            "source {s}: heat mean {:.2}% max {:.2}%; fast marching mean {:.2}% max {:.2}%; \
             heat vs fast marching mean {:.2}%",
            100.0 * heat_mean,
            100.0 * heat_max,
            100.0 * fmm_mean,
            100.0 * fmm_max,
            100.0 * between_mean
        );
        assert_eq!(heat[s as usize], 0.0);
        assert_eq!(fmm[s as usize], 0.0);
        assert!(
            heat_mean < HEAT_MEAN && heat_max < HEAT_MAX,
            "heat, source {s}"
        );
        assert!(
            fmm_mean < FMM_MEAN && fmm_max < FMM_MAX,
            "fast marching, source {s}"
        );
        assert!(
            between_mean < HEAT_MEAN + FMM_MEAN,
            "heat vs fast marching, source {s}"
        );
    }
}

// Bounds about 1.5x the errors measured on this 642-vertex mesh: heat mean 1.4-1.9%,
// max 7.3-10.7%; fast marching mean 2.0-3.3%, max 8.3-22.3% (both worst near the
// cutoff); heat vs fast marching mean 3.3-4.5%.
const HEAT_MEAN: f64 = 0.03;
const HEAT_MAX: f64 = 0.16;
const FMM_MEAN: f64 = 0.05;
const FMM_MAX: f64 = 0.34;
