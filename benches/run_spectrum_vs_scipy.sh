#!/usr/bin/env bash
# Builds libldf (release), makes benches/.venv with numpy and scipy, and runs
# benches/spectrum_vs_scipy.py (arguments are passed on). By hand only: not a test.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
(cd "$here/.." && cargo build --release --lib)
[ -x "$here/.venv/bin/python" ] || python3 -m venv "$here/.venv"
"$here/.venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy scipy
"$here/.venv/bin/python" "$here/spectrum_vs_scipy.py" "$@"
