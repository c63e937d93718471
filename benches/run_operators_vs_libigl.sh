#!/usr/bin/env bash
# Builds libldf (release), makes benches/.venv with libigl, numpy and scipy, and runs
# benches/operators_vs_libigl.py with libldf on 1 thread, then on 2.
# Extra arguments go to the script (e.g. --data DIR, --mesh david0, --reps 11).
# By hand only: never part of the tests.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
venv="$here/.venv"

(cd "$repo" && cargo build --release --lib)

if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check libigl numpy scipy

for threads in 1 2; do
    echo
    echo "######## libldf threads = $threads"
    "$venv/bin/python" "$here/operators_vs_libigl.py" --threads "$threads" "$@"
done
