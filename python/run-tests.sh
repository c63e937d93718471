#!/usr/bin/env bash
# The Python package's tests: creates python/.venv (once), builds the extension with
# maturin (release) and installs it there, then runs pytest. Extra arguments go to
# pytest (e.g. -k batch).
#
# The extension is built in the repository's target/ (or CARGO_TARGET_DIR), beside the
# library: Cargo.toml names the features pyo3 and numpy turn on in shared dependencies,
# so the ldf crate is compiled once for both. The tests call that build's libldf.so
# through ctypes to check Python against the C ABI bit for bit.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(dirname "$here")"
venv="$here/.venv"
py="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
    "$py" -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check \
    "maturin>=1.7,<2" "numpy>=1.21" "pytest>=7" psutil "safetensors>=0.4" tqdm "dask[distributed]>=2023.1"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"
(cd "$here" && "$venv/bin/maturin" develop --release -q)
cd "$here"
exec "$venv/bin/python" -m pytest -q -p no:cacheprovider tests "$@"
