#!/usr/bin/env bash
# DBN training speed: libldf's RBM epoch against scikit-learn's BernoulliRBM on the same
# data (20,000 x 5,050 values in [0, 1], one 5,050 -> 1,000 layer, batch 100, 5 epochs),
# libldf's GFLOP/s against the f32 GEMM peak measured in the same run (numpy and faer,
# 2048^3), and the paper's 5050-1000-800-400 DBN on 80,000 rows (1 epoch per layer).
#
#   benches/run_dbn_vs_sklearn.sh
#
# Environment: ROWS, EPOCHS, SK_EPOCHS (sklearn's epochs, default EPOCHS), DBN_ROWS,
# DBN_EPOCHS (DBN_ROWS=0 skips the DBN); RAYON_NUM_THREADS / OPENBLAS_NUM_THREADS to pin threads (default: both
# sides use every core). Needs about 3 GB of RAM and 2 GB of /tmp. Makes its own venv
# (benches/.venv-dbn) with numpy and scikit-learn from PyPI. Never fails on a time.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=benches/.venv-dbn
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install --quiet numpy scikit-learn
fi
cargo build --release --quiet --example dbn_bench
exec "$VENV/bin/python" benches/dbn_vs_sklearn.py
