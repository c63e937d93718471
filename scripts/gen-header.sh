#!/usr/bin/env bash
# Regenerates include/ldf.h from src/ffi with the pinned cbindgen, filling the version
# macros from Cargo.toml.  `--check` regenerates into a temporary file and fails if the
# committed header differs (CI runs this).  Installs the pinned cbindgen when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
CBINDGEN_VERSION=0.29.4   # point releases change the output: keep pinned

if ! command -v cbindgen >/dev/null || [ "$(cbindgen --version)" != "cbindgen $CBINDGEN_VERSION" ]; then
    echo "installing cbindgen $CBINDGEN_VERSION (cargo install --locked)..." >&2
    cargo install --quiet --locked cbindgen --version "$CBINDGEN_VERSION" >&2
fi

version=$(sed -n 's/^version *= *"\([0-9.]*\)".*/\1/p' Cargo.toml | head -n1)
abi=$(sed -n 's/^abi_major *= *\([0-9]*\).*/\1/p' Cargo.toml | head -n1)
IFS=. read -r major minor patch <<<"$version"

tmp=$(mktemp)
trap 'rm -f "$tmp"' EXIT
cbindgen --quiet --config cbindgen.toml --crate ldf --output "$tmp" .
sed -i -e "s/@LDF_VERSION_MAJOR@/$major/" -e "s/@LDF_VERSION_MINOR@/$minor/" \
       -e "s/@LDF_VERSION_PATCH@/$patch/" -e "s/@LDF_VERSION_STRING@/$version/" \
       -e "s/@LDF_ABI_VERSION@/$abi/" "$tmp"

if [ "${1:-}" = "--check" ]; then
    if ! diff -u include/ldf.h "$tmp"; then
        echo "include/ldf.h is stale: run scripts/gen-header.sh and commit the result" >&2
        exit 1
    fi
    echo "include/ldf.h is up to date"
else
    cp "$tmp" include/ldf.h
    echo "wrote include/ldf.h"
fi
