#!/usr/bin/env bash
# Runs libldf under the sanitizers (issue 25), each step reporting what it found:
#
#   asan-c     the C smoke test (tests/c/smoke*.c) built with gcc
#              -fsanitize=address,undefined against libldf.a, and run: the C side
#              instrumented, the library's heap watched by ASan's allocator.
#   asan-rust  the same against a libldf.a built with nightly -Zsanitizer=address, so
#              the library's own reads and writes are checked too (nightly only).
#   fuzz       every fuzz corpus (fuzz/corpus, made by fuzz/make_corpus.sh) run once
#              through its target under cargo fuzz's ASan build (nightly, cargo-fuzz).
#   miri       `cargo miri test` on the pure parsers and the container (the mesh
#              readers' and container's unit tests), where a nightly with miri exists.
#   tsan       tests/handles.rs (8 threads sharing handles) and the container's
#              concurrent-save test under -Zsanitizer=thread with an instrumented
#              standard library (-Zbuild-std: nightly with rust-src).
#
#   scripts/sanitize.sh [STEP...]     (default: all five; a missing tool skips its step)
#
# Exit status: 0 when every step that ran found nothing, 1 otherwise. Each step's log is
# in $SANITIZE_OUT (default target/sanitize/). Builds go to target/sanitize/* folders of
# their own; CARGO_TARGET_DIR is honoured for the plain build.
set -uo pipefail
cd "$(dirname "$0")/.."
root=$PWD
out=${SANITIZE_OUT:-$root/target/sanitize}
mkdir -p "$out"
steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(asan-c asan-rust fuzz miri tsan)
host=$(rustc -vV | sed -n 's/^host: //p')
plain_target=${CARGO_TARGET_DIR:-$root/target}
failed=0
have_nightly() { rustup toolchain list 2>/dev/null | grep -q '^nightly'; }
say() { echo "== $*" >&2; }
result() { # step status message
    echo "$1: $2${3:+ ($3)}" | tee -a "$out/summary.txt" >&2
    [ "$2" = FOUND ] && failed=1
    return 0
}
: >"$out/summary.txt"

# Builds the C smoke test with gcc's ASan + UBSan against LIB (a libldf.a) and runs it.
run_c_smoke() { # name lib
    local name=$1 lib=$2 exe="$out/smoke-$1" files="$out/files-$1" log="$out/$1.log"
    mkdir -p "$files"
    if ! gcc -std=c99 -g -O1 -fno-omit-frame-pointer -fsanitize=address,undefined \
        -fno-sanitize-recover=undefined -Iinclude tests/c/smoke.c tests/c/smoke_dbn.c \
        tests/c/smoke_model.c "$lib" -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc \
        -o "$exe" >"$log" 2>&1; then
        result "$name" ERROR "the C smoke test did not compile: $log"
        failed=1
        return
    fi
    ASAN_OPTIONS=detect_leaks=1:abort_on_error=0:halt_on_error=1:detect_stack_use_after_return=1 \
        UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 "$exe" "$files" >>"$log" 2>&1
    local rc=$?
    local summary
    summary=$(grep -E "^SUMMARY: |runtime error:" "$log" | head -n 3 | tr '\n' ' ')
    local counts
    counts=$(grep -E "[0-9]+ checks, [0-9]+ failed" "$log" | tail -n1)
    if [ $rc -eq 0 ] && [ -z "$summary" ]; then
        result "$name" clean "$counts"
    else
        result "$name" FOUND "exit $rc; ${summary:-see $log}; $counts"
    fi
}

for step in "${steps[@]}"; do
    case $step in
    asan-c)
        say "asan-c: cargo build --release, gcc -fsanitize=address,undefined"
        if cargo build --release --lib >"$out/asan-c-build.log" 2>&1; then
            run_c_smoke asan-c "$plain_target/release/libldf.a"
        else
            result asan-c ERROR "cargo build failed: $out/asan-c-build.log"
            failed=1
        fi
        ;;
    asan-rust)
        if ! have_nightly; then
            result asan-rust unavailable "no nightly toolchain"
            continue
        fi
        say "asan-rust: cargo +nightly build -Zsanitizer=address"
        dir=$root/target/sanitize/asan
        if RUSTFLAGS="-Zsanitizer=address" CARGO_TARGET_DIR=$dir \
            cargo +nightly build --release --lib --target "$host" >"$out/asan-rust-build.log" 2>&1; then
            run_c_smoke asan-rust "$dir/$host/release/libldf.a"
        else
            result asan-rust ERROR "build failed: $out/asan-rust-build.log"
            failed=1
        fi
        ;;
    fuzz)
        if ! have_nightly || ! cargo fuzz --version >/dev/null 2>&1; then
            result fuzz unavailable "needs nightly and cargo-fuzz (fuzz/run.sh installs it)"
            continue
        fi
        [ -d fuzz/corpus ] || fuzz/make_corpus.sh
        say "fuzz: each corpus once under ASan"
        status=clean
        note=""
        for d in fuzz/corpus/*/; do
            t=$(basename "$d")
            (cd fuzz && CARGO_TARGET_DIR=${FUZZ_TARGET_DIR:-$root/fuzz/target} \
                cargo +nightly fuzz run "$t" "corpus/$t" -- -runs=0) >"$out/fuzz-$t.log" 2>&1
            rc=$?
            n=$(ls "$d" | wc -l)
            if [ $rc -ne 0 ]; then
                status=FOUND
                note="$note $t: exit $rc ($out/fuzz-$t.log);"
            else
                note="$note $t: $n inputs;"
            fi
        done
        result fuzz "$status" "$note"
        ;;
    miri)
        if ! have_nightly || ! cargo +nightly miri --version >/dev/null 2>&1; then
            result miri unavailable "no nightly with the miri component"
            continue
        fi
        say "miri: the container's and the mesh readers' unit tests"
        # Isolation off: the container tests write and read files. Skipped: the
        # 8-thread save test (thousands of saves) and the tests that read a megabyte
        # line, a 256 KiB PLY header or /dev/zero, and the research-data readers (hours
        # under the interpreter).
        if MIRIFLAGS="-Zmiri-disable-isolation" CARGO_TARGET_DIR=$root/target/sanitize/miri \
            cargo +nightly miri test --lib -- container:: mesh::io:: identity:: \
            --skip concurrent_saves --skip without_end --skip endless \
            --skip not_a_regular_file --skip research_data --skip header_read_is_bounded \
            >"$out/miri.log" 2>&1; then
            result miri clean "$(grep -E '^test result' "$out/miri.log" | tail -n1)"
        else
            ub=$(grep -E "Undefined Behavior|error: unsupported operation" "$out/miri.log" | head -n2 | tr '\n' ' ')
            result miri FOUND "${ub:-see $out/miri.log}"
        fi
        ;;
    tsan)
        if ! have_nightly || ! rustup +nightly component list --installed 2>/dev/null | grep -q rust-src; then
            result tsan unavailable "needs nightly with rust-src (-Zbuild-std)"
            continue
        fi
        say "tsan: -Zsanitizer=thread -Zbuild-std, tests/handles.rs and the concurrent saves"
        if RUSTFLAGS="-Zsanitizer=thread" RUSTDOCFLAGS="-Zsanitizer=thread" \
            CARGO_TARGET_DIR=$root/target/sanitize/tsan TSAN_OPTIONS=halt_on_error=1 \
            cargo +nightly test -Zbuild-std --target "$host" --release --test suite handles:: \
            >"$out/tsan.log" 2>&1 &&
            RUSTFLAGS="-Zsanitizer=thread" CARGO_TARGET_DIR=$root/target/sanitize/tsan \
                TSAN_OPTIONS=halt_on_error=1 cargo +nightly test -Zbuild-std --target "$host" \
                --release --lib -- concurrent_saves >>"$out/tsan.log" 2>&1; then
            result tsan clean "$(grep -E '^test result' "$out/tsan.log" | tr '\n' ' ')"
        else
            race=$(grep -E "WARNING: ThreadSanitizer|SUMMARY: ThreadSanitizer" "$out/tsan.log" | head -n2 | tr '\n' ' ')
            result tsan FOUND "${race:-see $out/tsan.log}"
        fi
        ;;
    *)
        echo "unknown step $step (asan-c asan-rust fuzz miri tsan)" >&2
        exit 2
        ;;
    esac
done
cat "$out/summary.txt"
exit $failed
