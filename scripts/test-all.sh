#!/usr/bin/env bash
# The one command that runs every test of libldf (CI runs it through .ci/run):
#
#   scripts/test-all.sh
#
#  1. system packages  installs what is missing (apt-get, as root or with sudo; otherwise
#                      stops and prints the command to run)
#  2. cargo test       cargo build --release, the Rust unit/integration tests and the
#                      C smoke test (cargo test --release), then the main job's example
#  2b. memcheck        the C smoke test's programs under valgrind (skipped if not installed)
#  3. header           scripts/gen-header.sh --check (include/ldf.h matches src/ffi)
#  4. cmake install    top-level CMakeLists.txt: cargo build, install into build/test-prefix
#  5. cpp_tests        C++ tests (OpenMesh, CGAL) against the installed package, via ctest
#  6. examples         examples/c and examples/openmesh built with find_package(ldf), run
#  7. pkg-config       examples/c built through pkg-config, shared and static, run
#  8. python           python/run-tests.sh: a virtual environment, the package built with
#                      maturin in the same target/, pytest
#
# Works from any directory and can be rerun (the install prefix is recreated each run;
# build directories are reused). Everything goes under build/ (git-ignored), and the
# Rust build under cargo's target/ (CARGO_TARGET_DIR, when set, is honoured by both
# cargo test and the CMake build, so nothing is compiled twice). JOBS=N sets parallelism.
# TEST_ALL_SKIP="cargo header" skips steps by key (packages cargo memcheck header cmake
# cpp_tests examples pkgconfig python), reported as skipped: for local use while a step is known broken.
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
BUILD="$ROOT/build"
PREFIX="$BUILD/test-prefix"
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
export CMAKE_BUILD_PARALLEL_LEVEL="$JOBS"
PACKAGES=(cmake make gcc g++ binutils pkg-config valgrind libopenmesh-dev libcgal-dev fonts-dejavu-core
          python3 python3-venv python3-pip)

# ---- step bookkeeping ------------------------------------------------------------------
LINES=()     # summary lines, in order
PASSED=0
SKIPPED=0
CURRENT=""
STEP_START=0
T0=$(date +%s)

run_step() {  # run_step KEY "title": runs function step_KEY, timed, unless skipped
  local key="$1" title="$2"
  printf '\n==== [%d] %s ====\n' "$((${#LINES[@]} + 1))" "$title"
  if [[ " ${TEST_ALL_SKIP:-} " == *" $key "* ]]; then
    echo "SKIPPED (TEST_ALL_SKIP)"
    LINES+=("$(printf '  skip  %-16s' "$title")")
    SKIPPED=$((SKIPPED + 1))
    return 0
  fi
  CURRENT="$title"
  STEP_START=$(date +%s)
  "step_$key"
  LINES+=("$(printf '  ok    %-16s %4ss' "$title" "$(($(date +%s) - STEP_START))")")
  PASSED=$((PASSED + 1))
  CURRENT=""
}
on_exit() {
  local rc=$? line failed=0 extra=""
  printf '\n==== summary ====\n'
  for line in "${LINES[@]}"; do echo "$line"; done
  if [ "$rc" -ne 0 ]; then
    failed=1
    printf '  FAIL  %-16s %4ss   (exit %d)\n' "${CURRENT:-?}" "$(($(date +%s) - STEP_START))" "$rc"
  fi
  [ "$SKIPPED" -gt 0 ] && extra=", $SKIPPED skipped"
  printf 'total %ss\n' "$(($(date +%s) - T0))"
  printf 'test-all: %d passed, %d failed%s\n' "$PASSED" "$failed" "$extra"
  exit "$rc"
}
trap on_exit EXIT

check_needed() {  # check_needed EXE 0|1: does EXE's dynamic section need libldf.so.<ABI>?
  local exe="$1" want="$2" soname="libldf.so.$ABI" dyn
  dyn=$(readelf -d "$exe")  # (not piped into grep -q: with pipefail, SIGPIPE could fail it)
  if grep -qF "[$soname]" <<<"$dyn"; then
    [ "$want" = 1 ] || { echo "error: $exe needs $soname, but should be linked statically" >&2; return 1; }
  else
    [ "$want" = 0 ] || { echo "error: $exe does not need $soname" >&2; return 1; }
  fi
  echo "  ok: $exe $([ "$want" = 1 ] && echo needs || echo does not need) $soname"
}

ABI=$(sed -n 's/^abi_major *= *\([0-9]*\).*/\1/p' Cargo.toml | head -n1)
VERSION=$(sed -n 's/^version *= *"\([0-9.]*\)".*/\1/p' Cargo.toml | head -n1)
[ -n "$ABI" ] && [ -n "$VERSION" ] || { echo "error: cannot read version/abi_major from Cargo.toml" >&2; exit 1; }

# ---- 1. system packages ------------------------------------------------------------------
step_packages() {
  if command -v dpkg >/dev/null; then
    local p st missing=() sudo=()
    for p in "${PACKAGES[@]}"; do
      st=$(dpkg -s "$p" 2>/dev/null || true)
      grep -q '^Status: install ok installed' <<<"$st" || missing+=("$p")
    done
    if [ "${#missing[@]}" -eq 0 ]; then
      echo "all present: ${PACKAGES[*]}"
    else
      echo "missing: ${missing[*]}"
      if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
          sudo=(sudo)
        else
          echo "error: not root and no password-less sudo. Run this, then rerun scripts/test-all.sh:" >&2
          echo "  sudo apt-get update && sudo apt-get install -y ${missing[*]}" >&2
          exit 1
        fi
      fi
      "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get update
      "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y "${missing[@]}"
    fi
  else
    echo "warning: no dpkg (not Debian/Ubuntu): make sure these are installed: ${PACKAGES[*]}" >&2
  fi
  local tool
  for tool in cargo rustc cmake ctest pkg-config make cc c++ readelf; do
    command -v "$tool" >/dev/null || { echo "error: $tool not found (for Rust: https://rustup.rs)" >&2; exit 1; }
  done
  cargo --version
  cmake --version | head -n1
  echo "ldf $VERSION, ABI $ABI; cargo target dir $CARGO_TARGET_DIR; $JOBS jobs"
}

# ---- 2. cargo test -----------------------------------------------------------------------
step_cargo() {
  cargo fmt --check || { echo "error: run cargo fmt" >&2; exit 1; }
  # --release: the same build the CMake step uses, so nothing is compiled twice.
  cargo build --release --lib --jobs "$JOBS"
  cargo test --release --jobs "$JOBS"
  echo "--- the main job (README quick start): cargo run --release --example demo"
  cargo run --release --jobs "$JOBS" --example demo -- --out "$BUILD/demo"
  for f in report.md curves.csv curves_strict.png curves_mirror.png pair.png model.ldf \
           dense.csv dense.png; do
    [ -s "$BUILD/demo/$f" ] || { echo "error: the demo wrote no $f" >&2; exit 1; }
  done
  # The README promises the recommended call's result first, then the full table.
  [ "$(grep -m1 '^## ' "$BUILD/demo/report.md")" = "## The recommended call" ] ||
    { echo "error: the demo's report does not open with the recommended call" >&2; exit 1; }
  cargo run --release --jobs "$JOBS" --example mesh_report
}

# ---- 2b. memcheck -----------------------------------------------------------------------
step_memcheck() {
  # The C smoke test's programs (built by `cargo test` under target/tmp) under valgrind:
  # no invalid read or write, no definitely lost block, whatever the linkage.
  if ! command -v valgrind >/dev/null; then
    echo "valgrind not installed: memcheck skipped (apt-get install -y valgrind to run it)"
    return 0
  fi
  # The two run side by side (each takes a few minutes under valgrind: the smoke test
  # computes spectra, signatures and geodesics), each with its own scratch folder.
  # Only definitely lost blocks are reported: the "possibly lost" blocks of a passing
  # run are the worker pool's thread stacks, alive until the process exits.
  local exe pids=() failed=0
  for exe in smoke-shared smoke-static; do
    echo "--- valgrind $exe"
    mkdir -p "$BUILD/memcheck/$exe"
    valgrind --quiet --error-exitcode=9 --leak-check=full --errors-for-leak-kinds=definite \
      --show-leak-kinds=definite \
      "$CARGO_TARGET_DIR/tmp/$exe.exe" "$BUILD/memcheck/$exe" &
    pids+=($!)
  done
  for pid in "${pids[@]}"; do
    wait "$pid" || failed=1
  done
  return "$failed"
}

# ---- 3. header ---------------------------------------------------------------------------
step_header() {
  scripts/gen-header.sh --check
}

# ---- 4. cmake build + install ------------------------------------------------------------
step_cmake() {
  rm -rf "$PREFIX"
  cmake -S "$ROOT" -B "$BUILD/cmake" -DCMAKE_INSTALL_PREFIX="$PREFIX" \
        -DLDF_CARGO_TARGET_DIR="$CARGO_TARGET_DIR"
  cmake --build "$BUILD/cmake"
  cmake --install "$BUILD/cmake"
  local f
  for f in "lib/libldf.so.$ABI" lib/libldf.a include/ldf.h lib/cmake/ldf/ldfConfig.cmake \
           lib/cmake/ldf/ldfConfigVersion.cmake lib/pkgconfig/ldf.pc; do
    [ -f "$PREFIX/$f" ] || { echo "error: $PREFIX/$f not installed" >&2; exit 1; }
  done
  [ "$(readlink "$PREFIX/lib/libldf.so")" = "libldf.so.$ABI" ] ||
    { echo "error: lib/libldf.so is not a symlink to libldf.so.$ABI" >&2; exit 1; }
  grep -qF "Library soname: [libldf.so.$ABI]" <<<"$(readelf -d "$PREFIX/lib/libldf.so.$ABI")" ||
    { echo "error: libldf.so.$ABI does not have the SONAME libldf.so.$ABI" >&2; exit 1; }
  echo "installed into $PREFIX: libldf.so.$ABI (SONAME ok), libldf.so -> libldf.so.$ABI, libldf.a,"
  echo "  include/ldf.h, lib/cmake/ldf/ldfConfig{,Version}.cmake, lib/pkgconfig/ldf.pc"
}

# ---- 5. cpp_tests ------------------------------------------------------------------------
step_cpp_tests() {
  cmake -S cpp_tests -B "$BUILD/cpp_tests" -DCMAKE_PREFIX_PATH="$PREFIX"
  cmake --build "$BUILD/cpp_tests"
  ctest --test-dir "$BUILD/cpp_tests" --output-on-failure --timeout 300 -j "$JOBS"
}

# ---- 6. examples (CMake) -----------------------------------------------------------------
step_examples() {
  cmake -S examples/c -B "$BUILD/examples-c" -DCMAKE_PREFIX_PATH="$PREFIX"
  cmake --build "$BUILD/examples-c"
  cmake -S examples/openmesh -B "$BUILD/examples-openmesh" -DCMAKE_PREFIX_PATH="$PREFIX"
  cmake --build "$BUILD/examples-openmesh"
  echo "--- mesh_info (ldf::ldf, in-memory cube)"
  "$BUILD/examples-c/mesh_info"
  echo "--- mesh_info_static (ldf::ldf_static, in-memory cube)"
  "$BUILD/examples-c/mesh_info_static"
  check_needed "$BUILD/examples-c/mesh_info" 1
  check_needed "$BUILD/examples-c/mesh_info_static" 0
  local f msg
  for f in sphere.off torus.ply grid_hole.obj; do
    echo "--- mesh_info cpp_tests/data/$f (ldf_mesh_read)"
    "$BUILD/examples-c/mesh_info" "cpp_tests/data/$f"
  done
  echo "--- mesh_info on a missing file: must fail with libldf's message"
  if msg=$("$BUILD/examples-c/mesh_info" "$BUILD/no-such-mesh.off" 2>&1); then
    echo "error: mesh_info succeeded on a missing file" >&2; exit 1
  fi
  echo "$msg"
  grep -q "LDF_ERR_IO" <<<"$msg" || { echo "error: no LDF_ERR_IO message" >&2; exit 1; }
  echo "--- match_dense (the dense map from C, on its built-in pair)"
  (cd "$BUILD/examples-c" && ./match_dense)
  for f in match_dense_map.txt match_dense_a.ply match_dense_b.ply; do
    [ -s "$BUILD/examples-c/$f" ] || { echo "error: match_dense wrote no $f" >&2; exit 1; }
  done
  for f in torus.ply two_pieces.off; do
    echo "--- mesh_info_openmesh cpp_tests/data/$f"
    "$BUILD/examples-openmesh/mesh_info_openmesh" "cpp_tests/data/$f"
  done
  step_readme_program
}

# The README's C++ program ("Using it from C++"), exactly as printed there: its cmake and
# cpp blocks are written out, built against the installed package and run on two of the
# demo's tubes with the demo's model (written by the cargo step).
step_readme_program() {
  local dir="$BUILD/readme-cpp"
  mkdir -p "$dir"
  awk '/^## Using it from C\+\+/{on=1} on && /^```cmake$/{grab=1; next} grab && /^```$/{exit} grab' \
    README.md >"$dir/CMakeLists.txt"
  awk '/^## Using it from C\+\+/{on=1} on && /^```cpp$/{grab=1; next} grab && /^```$/{exit} grab' \
    README.md >"$dir/match_two.cpp"
  [ -s "$dir/CMakeLists.txt" ] && [ -s "$dir/match_two.cpp" ] ||
    { echo "error: the README's C++ program was not found" >&2; exit 1; }
  cmake -S "$dir" -B "$dir/build" -DCMAKE_PREFIX_PATH="$PREFIX"
  cmake --build "$dir/build"
  local model="$BUILD/demo/model.ldf" tubes="$BUILD/demo/tubes/meshes"
  if [ -f "$model" ]; then
    echo "--- the README's match_two on the demo's tubes"
    "$dir/build/match_two" "$model" "$tubes/tube4.ply" "$tubes/tube7.ply" "$dir/map.txt"
    [ -s "$dir/map.txt" ] || { echo "error: match_two wrote no map" >&2; exit 1; }
  else
    echo "(no demo model: the cargo step was skipped; match_two built, not run)"
  fi
}

# ---- 7. pkg-config -----------------------------------------------------------------------
step_pkgconfig() {
  export PKG_CONFIG_PATH="$PREFIX/lib/pkgconfig"
  local out="$BUILD/examples-pkgconfig" v
  v=$(pkg-config --modversion ldf)
  echo "pkg-config --modversion ldf:   $v"
  [ "$v" = "$VERSION" ] || { echo "error: ldf.pc says $v, Cargo.toml $VERSION" >&2; exit 1; }
  echo "pkg-config --cflags --libs ldf: $(pkg-config --cflags --libs ldf)"
  echo "pkg-config --static --libs ldf: $(pkg-config --static --libs ldf)"
  rm -f "$out/mesh_info" "$out/mesh_info_static" "$out/mesh_info_plain"
  # The Makefile: shared with an rpath to ldf.pc's libdir, and static (libldf.a + Libs.private).
  make -f examples/c/Makefile O="$out" all static
  # The one-liner of the README/comments, run with LD_LIBRARY_PATH instead of an rpath.
  mkdir -p "$out"
  # shellcheck disable=SC2046  # word splitting of pkg-config's output is intended
  cc -std=c99 examples/c/mesh_info.c $(pkg-config --cflags --libs ldf) -o "$out/mesh_info_plain"
  echo "--- mesh_info (pkg-config, shared, rpath)"
  "$out/mesh_info"
  echo "--- mesh_info_plain (pkg-config one-liner, shared, LD_LIBRARY_PATH)"
  LD_LIBRARY_PATH="$(pkg-config --variable=libdir ldf)" "$out/mesh_info_plain"
  echo "--- mesh_info_static (pkg-config, libldf.a + Libs.private)"
  "$out/mesh_info_static"
  check_needed "$out/mesh_info" 1
  check_needed "$out/mesh_info_plain" 1
  check_needed "$out/mesh_info_static" 0
}

# ---- 8. python ---------------------------------------------------------------------------
step_python() {
  python/run-tests.sh
}

# ---- run -----------------------------------------------------------------------------------
run_step packages  "system packages"
run_step cargo     "cargo test"
run_step memcheck  "memcheck"
run_step header    "header check"
run_step cmake     "cmake install"
run_step cpp_tests "cpp_tests"
run_step examples  "examples"
run_step pkgconfig "pkg-config"
run_step python    "python"
