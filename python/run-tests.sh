#!/usr/bin/env bash
# The Python package's tests: creates python/.venv (once), builds the extension with
# maturin (release) and installs it there, then runs pytest. Extra arguments go to
# pytest (e.g. -k batch).
#
# The extension is built in target/python (not target/): with pyo3 and numpy in the
# build, some shared dependencies get other features (syn's extra-traits, num-traits'
# and once_cell's defaults), so the ldf crate is compiled with another fingerprint,
# and since its outputs (cdylib, staticlib, rlib) are not hashed, a shared directory
# would rebuild ldf every time one switches between `cargo build` and this script.
# That build also makes target/python/release/libldf.so, which the tests call through
# ctypes to check Python against the C ABI bit for bit.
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
export CARGO_TARGET_DIR="${LDF_PYTHON_TARGET_DIR:-$root/target/python}"
(cd "$here" && "$venv/bin/maturin" develop --release -q)
cd "$here"
exec "$venv/bin/python" -m pytest -q -p no:cacheprovider tests "$@"
