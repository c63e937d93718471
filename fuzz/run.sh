#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each (default 60) under libFuzzer with
# AddressSanitizer (cargo fuzz, nightly Rust), from the seed corpora of
# fuzz/make_corpus.sh, and prints each target's executions. A crash, panic, abort,
# leak or hang (> 10 s per input, -timeout) stops that target; its input lands in
# fuzz/artifacts/<target>/ and the script exits 1 at the end.
#
#   fuzz/run.sh [SECONDS] [TARGET...]
#
# Needs a nightly toolchain (`rustup toolchain list`); installs cargo-fuzz when missing.
# Without nightly, cargo fuzz cannot run: the script says so and exits 2 (the stable
# in-process mutation test, `cargo test --release --test suite mutation::`, still covers the
# same targets). Memory: -rss_limit_mb=2048 (a target past 2 GB is a finding);
# -max_len=65536 (the model seeds are a few KB).
set -euo pipefail
cd "$(dirname "$0")"
seconds=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(read_ply read_off read_obj mesh_new load_codebook load_dbn load_model)
fi
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
    echo "no nightly Rust toolchain: cargo fuzz (libFuzzer, -Zsanitizer) cannot run here." >&2
    echo "Run the stable mutation test instead: cargo test --release --test suite mutation::" >&2
    exit 2
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "installing cargo-fuzz (cargo install --locked)..." >&2
    cargo install --locked cargo-fuzz >&2
fi
if [ ! -d corpus ]; then
    ./make_corpus.sh
fi
# The fuzz build has its own target folder (sanitizer flags differ from the main build).
export CARGO_TARGET_DIR="${FUZZ_TARGET_DIR:-$PWD/target}"
failed=0
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t"
    log=$(mktemp)
    echo "== $t: $seconds s" >&2
    if cargo +nightly fuzz run "$t" "corpus/$t" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
        -print_final_stats=1 >"$log" 2>&1; then
        status=ok
    else
        status=FAILED
        failed=1
    fi
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n1)
    echo "$t: $status, ${execs:-?} executions, corpus $(ls "corpus/$t" | wc -l) inputs" >&2
    if [ "$status" = FAILED ]; then
        tail -n 40 "$log" >&2
    fi
    rm -f "$log"
done
exit $failed
