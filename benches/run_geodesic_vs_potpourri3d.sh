#!/usr/bin/env bash
# The geodesics benchmark of issue 4, in one command. By hand only: not a test.
#  1. benches/geodesic_vs_potpourri3d.py (arguments are passed on): libldf's heat method
#     against potpourri3d's MeshHeatMethodDistanceSolver on the same sources, accuracy
#     against pygeodesic's exact geodesics (skipped if it does not install).
#  2. examples/geodesic_sampling_bench on SCAPE mesh000 and TOSCA david0: fast marching,
#     FPS(400), diameter, AGD (fast-marching fields and the C API's heat fields), and the
#     400 geodesic balls of radius 0.08 D with their in-ball pairwise distances.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
data="${LDF_DATA:-$here/../../shared/data}"
(cd "$here/.." && cargo build --release --example geodesic_bench --example geodesic_sampling_bench)
[ -x "$here/.venv/bin/python" ] || python3 -m venv "$here/.venv"
"$here/.venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy potpourri3d
"$here/.venv/bin/python" -m pip install --quiet --disable-pip-version-check pygeodesic \
    || echo "pygeodesic did not install: accuracy against exact geodesics is skipped" >&2
"$here/.venv/bin/python" "$here/geodesic_vs_potpourri3d.py" "$@"
bin="${CARGO_TARGET_DIR:-$here/../target}/release/examples/geodesic_sampling_bench"
for mesh in scape/meshes/mesh000.ply tosca/meshes/david0.ply; do
    echo
    "$bin" "$data/$mesh"
done
