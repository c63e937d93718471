#!/usr/bin/env bash
# Remeshed variants of a data set's test shapes and the dense map's error on them
# (issue 27, "robust to the discretization"), one command:
#
#     scripts/remesh-variants.sh [SET...]          # default: faust_r scape
#
# For each set: the harness's test pairs (examples/dense_eval.rs, the evaluate
# harness's split and seeded draw, MAX_PAIRS per class) written to OUT/<set>-pairs.txt;
# the shapes of those pairs remeshed by scripts/remesh_variants.py (pymeshlab from
# PyPI, in a virtual environment made under target/) into OUT/<set>/<variant>/ in the
# FAUST_r layout (meshes/*.ply, corr/*.vts: the template carried to the new vertices
# by nearest points; SCAPE's template is its shared numbering); then dense_eval maps
# the same pairs on the originals and on every variant (both shapes of a pair
# remeshed), the variants' maps scored beside the "oracle" map (the originals' true
# map carried by the same nearest points: the floor the carried ground truth puts
# under any map). Tables in OUT/<set>-<variant>.md.
#
# The meshes are written OUTSIDE the repository (research data: never commit them).
# Environment: DATA (default ../shared/data), MODELS (default eval: the folder holding
# scape/model-supervised-0.ldf and faust_r/model-supervised-0.ldf), OUT (default
# ../remeshed), MAX_PAIRS (default: faust_r 10, scape 5), THREADS (default 2),
# SCORE_VERTICES (default: scape 2000, else 0 = all), VARIANTS (default
# "isotropic decimated marching_cubes anisotropic"), SKIP_REMESH=1 (score only).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${DATA:-../shared/data}
MODELS=${MODELS:-eval}
OUT=${OUT:-../remeshed}
THREADS=${THREADS:-2}
VARIANTS=${VARIANTS:-isotropic decimated marching_cubes anisotropic}
VENV=target/remesh-venv
SETS=("$@")
[ ${#SETS[@]} -eq 0 ] && SETS=(faust_r scape)

if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q pymeshlab scipy  # used: pymeshlab 2025.7.post1, scipy 1.17.1
fi
cargo build --release --example dense_eval
BIN=target/release/examples/dense_eval
mkdir -p "$OUT"

for set in "${SETS[@]}"; do
    case "$set" in
        faust_r) model="$MODELS/faust_r/model-supervised-0.ldf"; pairs_n=${MAX_PAIRS:-10}; score=${SCORE_VERTICES:-0} ;;
        *) model="$MODELS/scape/model-supervised-0.ldf"; pairs_n=${MAX_PAIRS:-5}; score=${SCORE_VERTICES:-2000} ;;
    esac
    pairs="$OUT/$set-pairs.txt"
    "$BIN" "$DATA/$set" --max-pairs "$pairs_n" --write-pairs "$pairs"
    if [ "${SKIP_REMESH:-0}" != 1 ]; then
        "$VENV/bin/python" scripts/remesh_variants.py "$DATA/$set" "$OUT/$set" \
            --pairs "$pairs" --variants "$(echo $VARIANTS | tr ' ' ,)"
    fi
    "$BIN" "$DATA/$set" --model "$model" --pairs "$pairs" --threads "$THREADS" \
        --score-vertices "$score" --table "$OUT/$set-original.md" --csv "$OUT/$set-original.csv"
    for v in $VARIANTS; do
        "$BIN" "$OUT/$set/$v" --model "$model" --pairs "$pairs" --threads "$THREADS" \
            --score-vertices "$score" --external "oracle=$OUT/$set/$v/oracle" \
            --table "$OUT/$set-$v.md" --csv "$OUT/$set-$v.csv"
    done
done
for set in "${SETS[@]}"; do
    for v in original $VARIANTS; do cat "$OUT/$set-$v.md"; done
done
