#!/usr/bin/env bash
# The peer check of the intrinsic Delaunay Laplacian: libldf
# (examples/intrinsic_laplacian_dump.rs) against robust_laplacian.mesh_laplacian
# (PyPI `robust-laplacian`, Sharp and Crane's package) on the same triangles: L, M and
# the 20 smallest eigenvalues. By default two generated meshes (`sliver-sphere`,
# `t-junction`: non-manifold), one SCAPE shape and one marching-cubes remesh (made by
# scripts/remesh-variants.sh; docs/benchmarks.md has the figures). By hand
# only, never part of the tests. Makes the virtual environment VENV (default
# target/robust-laplacian-venv; pip install robust-laplacian numpy scipy) unless it
# exists. Environment: DATA (default ../shared/data), REMESHED
# (default ../remeshed), REPS (default 5), RAYON_NUM_THREADS (default 1; robust_laplacian
# is single-threaded).
#
#     benches/intrinsic_laplacian/compare.sh [MESH...]
set -euo pipefail
cd "$(dirname "$0")/../.."
DATA=${DATA:-../shared/data}
REMESHED=${REMESHED:-../remeshed}
REPS=${REPS:-5}
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
VENV=${VENV:-target/robust-laplacian-venv}
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
    "$VENV/bin/pip" install -q robust-laplacian numpy scipy
fi
"$VENV/bin/pip" list 2>/dev/null | grep -iE "^(robust.laplacian|numpy|scipy) " || true
cargo build --release --example intrinsic_laplacian_dump
MESHES=("$@")
[ ${#MESHES[@]} -eq 0 ] && MESHES=(sliver-sphere t-junction "$DATA/scape/meshes/mesh000.ply" \
    "$REMESHED/faust_r/marching_cubes/meshes/tr_reg_087.ply")
echo "| mesh | vertices | L: max rel. diff. | L: max abs. diff. / max abs. L | M: max rel. diff. | eigenvalues 1-19: max rel. diff. | ours (ms) | robust_laplacian (ms) | ratio |"
echo "|---|---|---|---|---|---|---|---|---|"
for m in "${MESHES[@]}"; do
    name=$(basename "$m" .ply)
    out=target/robust-laplacian-check/$name
    target/release/examples/intrinsic_laplacian_dump "$m" "$out" "$REPS" >&2
    "$VENV/bin/python" benches/intrinsic_laplacian/compare.py "$out" "$REPS"
done
