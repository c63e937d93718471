#!/usr/bin/env bash
# LGA-BoF benchmark (issue 5): 400 farthest point samples on SCAPE mesh000 (12.5k
# vertices) and TOSCA david0 (52k), after the mesh's geodesic products are cached, on
# all cores (RAYON_NUM_THREADS overrides), plus the anchor-density study on SCAPE (time
# and error against the exact all-pairs sum). Never fails on a time.
#   benches/run_lgabof_bench.sh [data dir, default ../shared/data]
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../shared/data}
cargo build --release --example lgabof_bench
BIN=target/release/examples/lgabof_bench
for mesh in "$DATA/scape/meshes/mesh000.ply" "$DATA/tosca/meshes/david0.ply"; do
  if [ -f "$mesh" ]; then
    "$BIN" "$mesh"
  else
    echo "skipped: $mesh not found"
  fi
done
if [ -f "$DATA/scape/meshes/mesh000.ply" ]; then
  echo "---- anchor density study (SCAPE mesh000) ----"
  "$BIN" "$DATA/scape/meshes/mesh000.ply" --study
fi
