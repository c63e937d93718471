#!/usr/bin/env bash
# Builds the geodesic_bench example (release), makes benches/.venv with numpy,
# potpourri3d and pygeodesic (exact geodesics; skipped if it does not install), and runs
# benches/geodesic_vs_potpourri3d.py (arguments are passed on). By hand only: not a test.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
(cd "$here/.." && cargo build --release --example geodesic_bench)
[ -x "$here/.venv/bin/python" ] || python3 -m venv "$here/.venv"
"$here/.venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy potpourri3d
"$here/.venv/bin/python" -m pip install --quiet --disable-pip-version-check pygeodesic \
    || echo "pygeodesic did not install: accuracy against exact geodesics is skipped" >&2
"$here/.venv/bin/python" "$here/geodesic_vs_potpourri3d.py" "$@"
