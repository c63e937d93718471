#!/usr/bin/env bash
# Regenerates include/ldf.h from src/ffi with the pinned cbindgen. The version macros
# live in cbindgen.toml as plain numbers, written there from Cargo.toml by this script,
# so that `cbindgen --config cbindgen.toml --crate ldf .` alone gives include/ldf.h byte
# for byte. `--check` writes nothing and fails if cbindgen.toml's version macros
# disagree with Cargo.toml or the committed header differs from cbindgen's output (CI
# runs this). Installs the pinned cbindgen when missing.
set -euo pipefail
cd "$(dirname "$0")/.."
CBINDGEN_VERSION=0.29.4   # point releases change the output: keep pinned

if ! command -v cbindgen >/dev/null || [ "$(cbindgen --version)" != "cbindgen $CBINDGEN_VERSION" ]; then
    echo "installing the pinned cbindgen $CBINDGEN_VERSION (cargo install --locked; once," >&2
    echo "about 3 minutes on 2 cores)..." >&2
    cargo install --locked cbindgen --version "$CBINDGEN_VERSION" >&2
fi

version=$(sed -n 's/^version *= *"\([0-9.]*\)".*/\1/p' Cargo.toml | head -n1)
abi=$(sed -n 's/^abi_major *= *\([0-9]*\).*/\1/p' Cargo.toml | head -n1)
IFS=. read -r major minor patch <<<"$version"

# cbindgen.toml with its version macros set from Cargo.toml.
config=$(mktemp)
tmp=$(mktemp)
trap 'rm -f "$config" "$tmp"' EXIT
sed -e "s/^#define LDF_VERSION_MAJOR .*/#define LDF_VERSION_MAJOR $major/" \
    -e "s/^#define LDF_VERSION_MINOR .*/#define LDF_VERSION_MINOR $minor/" \
    -e "s/^#define LDF_VERSION_PATCH .*/#define LDF_VERSION_PATCH $patch/" \
    -e "s/^#define LDF_VERSION_STRING .*/#define LDF_VERSION_STRING \"$version\"/" \
    -e "s/^#define LDF_ABI_VERSION .*/#define LDF_ABI_VERSION $abi/" cbindgen.toml >"$config"

if [ "${1:-}" = "--check" ]; then
    if ! diff -u cbindgen.toml "$config"; then
        echo "cbindgen.toml's version macros are stale: run scripts/gen-header.sh and commit the result" >&2
        exit 1
    fi
    cbindgen --quiet --config cbindgen.toml --crate ldf --output "$tmp" .
    if ! diff -u include/ldf.h "$tmp"; then
        echo "include/ldf.h is stale: run scripts/gen-header.sh and commit the result" >&2
        exit 1
    fi
    echo "include/ldf.h is up to date"
else
    cp "$config" cbindgen.toml
    cbindgen --quiet --config cbindgen.toml --crate ldf --output include/ldf.h .
    echo "wrote cbindgen.toml's version macros and include/ldf.h"
fi
