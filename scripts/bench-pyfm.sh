#!/usr/bin/env bash
# The dense-map side-by-side with pyFM (issue 27), one command:
#
#     scripts/bench-pyfm.sh [SET...]          # default: scape faust_r tosca
#
# For each set: the harness's test pairs (examples/dense_eval.rs, the evaluate
# harness's split and seeded draw, MAX_PAIRS per class), pyFM (PyPI `pyfmaps`, in a
# virtual environment made under target/, its Quickstart settings: WKS, orientation
# term, ZoomOut; scripts/pyfm_bench.py) writing its vertex maps, then dense_eval
# mapping the same pairs with libldf and scoring both by the same code; on 1 and on 2
# threads (THREADS). Tables in target/bench-pyfm/<set>-t<N>.md.
#
# Environment: DATA (default ../shared/data), MODELS (default eval: the folder holding
# scape/model-supervised-0.ldf and faust_r/model-supervised-0.ldf), MAX_PAIRS (default
# 10), THREADS (default "1 2"), SCORE_VERTICES (default 0 = every vertex with a ground
# truth; TOSCA uses 3000 unless set), VARIANTS (default "default").
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-../shared/data}
MODELS=${MODELS:-eval}
MAX_PAIRS=${MAX_PAIRS:-10}
THREADS=${THREADS:-1 2}
VARIANTS=${VARIANTS:-default}
OUT=target/bench-pyfm
VENV=target/pyfm-venv
SETS=("$@")
[ ${#SETS[@]} -eq 0 ] && SETS=(scape faust_r tosca)

if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q pyfmaps potpourri3d
fi
cargo build --release --example dense_eval
BIN=target/release/examples/dense_eval
mkdir -p "$OUT"

for set in "${SETS[@]}"; do
    case "$set" in
        faust_r) model="$MODELS/faust_r/model-supervised-0.ldf" ;;
        *) model="$MODELS/scape/model-supervised-0.ldf" ;;
    esac
    score=${SCORE_VERTICES:-0}
    [ "$set" = tosca ] && score=${SCORE_VERTICES:-3000}
    pairs="$OUT/$set-pairs.txt"
    "$BIN" "$DATA/$set" --max-pairs "$MAX_PAIRS" --write-pairs "$pairs"
    for t in $THREADS; do
        maps="$OUT/$set-pyfm-t$t"
        OMP_NUM_THREADS=$t OPENBLAS_NUM_THREADS=$t MKL_NUM_THREADS=$t \
            "$VENV/bin/python" scripts/pyfm_bench.py "$pairs" "$maps" --threads "$t"
        "$BIN" "$DATA/$set" --model "$model" --max-pairs "$MAX_PAIRS" --threads "$t" \
            --variants "$VARIANTS" --external "pyFM=$maps" --score-vertices "$score" \
            --table "$OUT/$set-t$t.md" --csv "$OUT/$set-t$t.csv"
    done
done
cat "$OUT"/*-t*.md
