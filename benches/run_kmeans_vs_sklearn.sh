#!/usr/bin/env bash
# Builds the kmeans_bench example (release), makes benches/.venv-kmeans with numpy and
# scikit-learn from PyPI, and runs benches/kmeans_vs_sklearn.py (arguments are passed on:
# --n, --k, --threads, --seed, --extra "ARGS FOR THE MWK RUN"). By hand only: not a test,
# never fails on a time.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
(cd "$here/.." && cargo build --release --example kmeans_bench)
venv="$here/.venv-kmeans"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import numpy, sklearn, threadpoolctl" 2>/dev/null ||
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check numpy scikit-learn
"$venv/bin/python" "$here/kmeans_vs_sklearn.py" "$@"
