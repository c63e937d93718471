//! Every integration test of libldf in one test binary: one link instead of one per
//! file, and one harness that keeps both cores busy across files. Each file of `tests/`
//! is a module here (run one with `cargo test --release --test suite MODULE::`);
//! `autotests = false` in Cargo.toml, so a new file must be added below.

#[path = "c_smoke.rs"]
mod c_smoke;
#[path = "dbn.rs"]
mod dbn;
#[path = "dense.rs"]
mod dense;
#[path = "end_to_end.rs"]
mod end_to_end;
#[path = "ffi_boundary.rs"]
mod ffi_boundary;
#[path = "finetune.rs"]
mod finetune;
#[path = "geodesic_fixture.rs"]
mod geodesic_fixture;
#[path = "geodesic_heat.rs"]
mod geodesic_heat;
#[path = "geodesic_local.rs"]
mod geodesic_local;
#[path = "handles.rs"]
mod handles;
#[path = "hardening.rs"]
mod hardening;
#[path = "identity.rs"]
mod identity;
#[path = "io_robustness.rs"]
mod io_robustness;
#[path = "kmeans.rs"]
mod kmeans;
#[path = "lgabof.rs"]
mod lgabof;
#[path = "matching.rs"]
mod matching;
#[path = "mesh_cleaning.rs"]
mod mesh_cleaning;
#[path = "model.rs"]
mod model;
#[path = "mutation.rs"]
mod mutation;
#[path = "operators.rs"]
mod operators;
#[path = "recognition.rs"]
mod recognition;
#[path = "resource_bounds.rs"]
mod resource_bounds;
#[path = "signatures.rs"]
mod signatures;
#[path = "spectrum.rs"]
mod spectrum;
#[path = "threads.rs"]
mod threads;
#[path = "zoomout.rs"]
mod zoomout;
