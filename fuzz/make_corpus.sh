#!/usr/bin/env bash
# Writes the fuzz targets' seed corpora to fuzz/corpus/<target>/ from the project's own
# code (tests/fuzzing/mod.rs: small generated meshes in OFF, OBJ and PLY, tiny trained
# codebook, network and model files; no research data), through an ignored test of
# tests/mutation.rs, on stable Rust. CARGO_TARGET_DIR is honoured.
set -euo pipefail
cd "$(dirname "$0")/.."
export LDF_FUZZ_CORPUS="$PWD/fuzz/corpus"
cargo test --release --quiet --test suite -- --ignored mutation::write_fuzz_corpus >&2
for d in fuzz/corpus/*/; do
    echo "$(basename "$d"): $(ls "$d" | wc -l) seeds" >&2
done
