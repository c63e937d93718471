#!/usr/bin/env bash
# The dense map on the cotan and on the intrinsic Delaunay Laplacian (dense_eval's
# variants `cotan` and `idt`, one process per mesh set so both maps share the features),
# on the originals and on every remeshed variant of scripts/remesh-variants.sh, with the
# same pairs, model, scorer and thread count as that script, the variants' maps beside
# the oracle's (the floor of the carried ground truth). Reads the remeshed shapes, their
# oracle maps and the pair files from REMESHED (made by scripts/remesh-variants.sh;
# nothing is remeshed here) and writes the tables to OUT (never into REMESHED):
#
#     benches/intrinsic_laplacian/dense-operators.sh [SET...]   # default: faust_r scape
#
# Environment: DATA (default ../shared/data), MODELS (default eval), REMESHED (default
# ../remeshed), OUT (default target/dense-operators), THREADS (default 2), VARIANTS
# (default "isotropic decimated marching_cubes anisotropic"), SCORE_VERTICES (default:
# scape 2000, else 0 = all).
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=${DATA:-../shared/data}
MODELS=${MODELS:-eval}
REMESHED=${REMESHED:-../remeshed}
OUT=${OUT:-target/dense-operators}
THREADS=${THREADS:-2}
VARIANTS=${VARIANTS:-isotropic decimated marching_cubes anisotropic}
SETS=("$@")
[ ${#SETS[@]} -eq 0 ] && SETS=(faust_r scape)
cargo build --release --example dense_eval
BIN=target/release/examples/dense_eval
mkdir -p "$OUT"
for set in "${SETS[@]}"; do
    case "$set" in
        faust_r) model="$MODELS/faust_r/model-supervised-0.ldf"; score=${SCORE_VERTICES:-0} ;;
        *) model="$MODELS/scape/model-supervised-0.ldf"; score=${SCORE_VERTICES:-2000} ;;
    esac
    pairs="$REMESHED/$set-pairs.txt"
    "$BIN" "$DATA/$set" --model "$model" --pairs "$pairs" --threads "$THREADS" \
        --variants cotan,idt --score-vertices "$score" \
        --table "$OUT/$set-original.md" --csv "$OUT/$set-original.csv"
    for v in $VARIANTS; do
        "$BIN" "$REMESHED/$set/$v" --model "$model" --pairs "$pairs" --threads "$THREADS" \
            --variants cotan,idt --score-vertices "$score" \
            --external "oracle=$REMESHED/$set/$v/oracle" \
            --table "$OUT/$set-$v.md" --csv "$OUT/$set-$v.csv"
    done
done
for set in "${SETS[@]}"; do
    for v in original $VARIANTS; do echo "## $set $v"; cat "$OUT/$set-$v.md"; done
done
