#!/usr/bin/env bash
# Builds libldf (release), makes benches/.venv-spectrum with numpy, scipy and, when
# Debian's libsuitesparse-dev is there or can be installed, scikit-sparse (CHOLMOD), and
# runs benches/spectrum_vs_scipy.py (arguments are passed on). By hand only: not a test.
#
# scikit-sparse: 0.5 needs SuiteSparse 7 (Debian 12 ships 5.12), so 0.4.12 is built
# against numpy < 2 without build isolation; if that fails the CHOLMOD column is empty.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
(cd "$here/.." && cargo build --release --lib)
venv="$here/.venv-spectrum"
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
pip=("$venv/bin/python" -m pip install --quiet --disable-pip-version-check)
"${pip[@]}" "numpy<2" "scipy<1.14"
if ! "$venv/bin/python" -c "import sksparse.cholmod" 2>/dev/null; then
    if [ ! -e /usr/include/suitesparse/cholmod.h ] && [ "$(id -u)" = 0 ]; then
        apt-get install -y -qq libsuitesparse-dev >/dev/null || true
    fi
    if [ -e /usr/include/suitesparse/cholmod.h ]; then
        "${pip[@]}" "cython<3" setuptools wheel
        "${pip[@]}" --no-build-isolation "scikit-sparse==0.4.12" ||
            echo "scikit-sparse did not build: running without CHOLMOD" >&2
    else
        echo "no libsuitesparse-dev (apt-get install libsuitesparse-dev): running without CHOLMOD" >&2
    fi
fi
"$venv/bin/python" "$here/spectrum_vs_scipy.py" "$@"
