#!/usr/bin/env bash
# The batch run on SCAPE: features of all 71 poses into OUT (default
# /tmp/ldf-scape-features), on a local Dask cluster of WORKERS processes (default 2),
# resumable: run it again after a kill and it does only what is missing.
#
#     python/examples/batch_scape.sh [OUT] [WORKERS]
#
# MODEL (default eval/scape/model.ldf of the main checkout) and DATA
# (default ../shared/data) may be set in the environment.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
root="$(dirname "$here")"
model="${MODEL:-$root/eval/scape/model.ldf}"
[ -f "$model" ] || model=/work/main/eval/scape/model.ldf
data="${DATA:-$root/../shared/data}"
out="${1:-/tmp/ldf-scape-features}"
workers="${2:-2}"
exec "$here/.venv/bin/python" -m ldf.batch "$model" "$data/scape/meshes" "$out" \
    --workers "$workers" --json "$out.summary.json"
