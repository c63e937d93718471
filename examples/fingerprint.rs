//! A fingerprint of the library's outputs, to show that a refactoring changed nothing:
//! on SCAPE meshes and a saved model it computes the spectrum, the spectral signatures
//! (HKS, SI-HKS, WKS), the LDF features, the raw + orientation matches of a pair, the
//! cycle-consistent picks and the collection's voted maps, plus a small model trained on
//! generated tubes (its file and its features), and prints an FNV-1a hash of each
//! (over the bits of every value). Two runs on two trees print the same lines when the
//! outputs are the same to the bit.
//!
//!     cargo run --release --example fingerprint -- ../shared/data/scape eval/scape/model.ldf
//!
//! Meshes: `meshes/mesh000.ply` .. `mesh003.ply` of the data set's folder (four shapes:
//! the vote needs two between a pair).

use std::path::PathBuf;
use std::time::Instant;

use ldf::codebook::kmeans::ClusterParams;
use ldf::codebook::CodebookParams;
use ldf::dbn::DbnParams;
use ldf::extract::{ExtractParams, Features};
use ldf::matching::cycle::{
    consistent_picks, match_collection_features, CycleParams, PairCandidates,
};
use ldf::matching::{match_features, Match, MatchParams, PointSet};
use ldf::model::{Model, ModelParams};
use ldf::progress::NoProgress;
use ldf::shapes::{articulated_tube_with, ASYMMETRIC_BUMPS};
use ldf::spectrum::SihksParams;
use ldf::Mesh;

/// FNV-1a, 64 bits.
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
    fn f32s(&mut self, v: &[f32]) {
        for x in v {
            self.bytes(&x.to_bits().to_le_bytes());
        }
    }
    fn u32s(&mut self, v: &[u32]) {
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
    fn usizes(&mut self, v: &[usize]) {
        for &x in v {
            self.bytes(&(x as u64).to_le_bytes());
        }
    }
}

fn matches_hash(h: &mut Fnv, m: &[Match]) {
    for x in m {
        h.u32s(&[x.source, x.target]);
        h.f64s(&[x.confidence]);
    }
}

fn features_hash(f: &Features) -> u64 {
    let mut h = Fnv::new();
    h.u32s(&f.vertices);
    h.usizes(&[f.dim]);
    h.f32s(&f.data);
    h.f64s(&f.distances);
    h.f64s(&[f.diameter]);
    for (p, n) in f.positions.iter().zip(&f.normals) {
        h.f64s(p);
        h.f64s(n);
    }
    h.0
}

fn line(what: &str, hash: u64, extra: String) {
    println!("{what:<32} {hash:016x}  {extra}");
}

fn main() -> ldf::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let data = PathBuf::from(
        args.first()
            .map(String::as_str)
            .unwrap_or("../shared/data/scape"),
    );
    let model_path = PathBuf::from(
        args.get(1)
            .map(String::as_str)
            .unwrap_or("eval/scape/model.ldf"),
    );
    let t0 = Instant::now();
    let meshes: Vec<Mesh> = (0..4)
        .map(|i| Mesh::read(data.join(format!("meshes/mesh{i:03}.ply"))))
        .collect::<ldf::Result<_>>()?;
    let model = Model::load(&model_path)?;

    // The spectrum and the signatures of the first two meshes.
    for (i, mesh) in meshes.iter().take(2).enumerate() {
        let s = mesh.spectrum(100)?;
        let mut h = Fnv::new();
        h.f64s(&s.eigenvalues);
        h.f64s(&s.eigenvectors);
        h.f64s(&[s.max_residual]);
        h.usizes(&[s.recovered]);
        line(
            &format!("mesh{i} spectrum(100)"),
            h.0,
            format!("lambda_99 {:.12e}", s.eigenvalues[99]),
        );
        let mut h = Fnv::new();
        h.f64s(&mesh.sihks(100, &SihksParams::default(), &NoProgress)?);
        line(&format!("mesh{i} sihks"), h.0, String::new());
        let mut h = Fnv::new();
        h.f64s(&mesh.hks(100, &[1e-3, 1e-2, 1e-1], &NoProgress)?);
        line(&format!("mesh{i} hks"), h.0, String::new());
        let mut h = Fnv::new();
        h.f64s(&mesh.wks(100, 8, &NoProgress)?);
        line(&format!("mesh{i} wks"), h.0, String::new());
    }

    // The LDF features of every mesh (the model's sampling, with geometry).
    let features: Vec<Features> = meshes
        .iter()
        .map(|m| model.extract_with(m, None, &ExtractParams::default(), &NoProgress))
        .collect::<ldf::Result<_>>()?;
    for (i, f) in features.iter().enumerate() {
        line(
            &format!("mesh{i} features"),
            features_hash(f),
            format!("{} x {}", f.len(), f.dim),
        );
    }

    // Raw matches, with and without the orientation refinement.
    let raw_only = MatchParams {
        orient: None,
        ..MatchParams::default()
    };
    let raw = match_features(&features[0], &features[1], &raw_only)?;
    let mut h = Fnv::new();
    matches_hash(&mut h, &raw);
    line("0->1 raw", h.0, format!("{} matches", raw.len()));
    let oriented = match_features(&features[0], &features[1], &MatchParams::default())?;
    let mut h = Fnv::new();
    matches_hash(&mut h, &oriented);
    line(
        "0->1 raw+orient",
        h.0,
        format!("{} matches", oriented.len()),
    );

    // Cycle consistency on three shapes: each ordered pair has two candidates (raw,
    // raw + orientation), the pairs' own pick the raw one.
    let sets: Vec<PointSet> = features.iter().take(3).map(|f| f.point_set()).collect();
    let pairs: Vec<(usize, usize)> = (0..3)
        .flat_map(|x| (0..3).filter(move |&y| y != x).map(move |y| (x, y)))
        .collect();
    let candidates: Vec<Vec<Vec<Match>>> = pairs
        .iter()
        .map(|&(x, y)| {
            Ok(vec![
                match_features(&features[x], &features[y], &raw_only)?,
                match_features(&features[x], &features[y], &MatchParams::default())?,
            ])
        })
        .collect::<ldf::Result<_>>()?;
    let eligible = [true, true];
    let pcs: Vec<PairCandidates> = pairs
        .iter()
        .zip(&candidates)
        .map(|(&(from, to), results)| PairCandidates {
            from,
            to,
            results,
            eligible: &eligible,
            pick: 0,
        })
        .collect();
    let picks = consistent_picks(&sets, &pcs, &CycleParams::default())?;
    let mut h = Fnv::new();
    h.usizes(&picks.picks);
    h.usizes(&picks.changed);
    line(
        "3 shapes consistent_picks",
        h.0,
        format!("{:?} {:?}", picks.picks, picks.changed),
    );

    // The collection's maps on all four shapes (every ordered pair; the vote has two
    // shapes between each pair).
    let all: Vec<&Features> = features.iter().collect();
    let pairs4: Vec<(usize, usize)> = (0..4)
        .flat_map(|x| (0..4).filter(move |&y| y != x).map(move |y| (x, y)))
        .collect();
    let coll = match_collection_features(
        &all,
        &pairs4,
        &MatchParams::default(),
        &CycleParams::default(),
        &NoProgress,
    )?;
    let mut h = Fnv::new();
    for m in &coll.maps {
        matches_hash(&mut h, m);
    }
    h.usizes(&coll.picks.picks);
    line(
        "4 shapes match_collection",
        h.0,
        format!("{} maps", coll.maps.len()),
    );

    // A small model trained on generated tubes: k-means, the codebook, the network.
    let tubes: Vec<Mesh> = [[0.0, 0.0, 0.0], [30.0, -20.0, 25.0]]
        .iter()
        .map(|d: &[f64; 3]| {
            let (p, t) = articulated_tube_with(d.map(f64::to_radians), 40, 24, &ASYMMETRIC_BUMPS);
            Mesh::new(&p, &t)
        })
        .collect::<ldf::Result<_>>()?;
    let params = ModelParams {
        codebook: CodebookParams {
            clustering: ClusterParams {
                k: 6,
                ..ClusterParams::default()
            },
            ..CodebookParams::default()
        },
        dbn: DbnParams {
            hidden: vec![16, 8],
            epochs: 5,
            batch_size: 20,
            ..DbnParams::default()
        },
        samples: 40,
        ..ModelParams::default()
    };
    let small = Model::train(&[&tubes[0], &tubes[1]], &params, &NoProgress)?;
    let mut h = Fnv::new();
    h.bytes(&small.to_file().to_bytes()?);
    line("tube model file", h.0, String::new());
    let tf = small.extract(&tubes[1], None, &NoProgress)?;
    line(
        "tube model features",
        features_hash(&tf),
        format!("{} x {}", tf.len(), tf.dim),
    );

    eprintln!("fingerprint: {:.1} s", t0.elapsed().as_secs_f64());
    Ok(())
}
