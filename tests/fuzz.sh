#!/usr/bin/env bash
# Short fuzz runs of every target in tests/fuzz/fuzz: installs what it needs
# on a fresh machine (nightly, cargo-fuzz), builds the targets once, runs
# each for FUZZ_SECONDS (default 20) from its checked-in seeds and saved
# crashes (tests/fuzz/seeds/<target>, tests/fuzz/regressions/<target>: run
# first, with AddressSanitizer and overflow checks), and fails on any crash.
# Crashing inputs are left in tests/fuzz/fuzz/artifacts/<target>/.
#
# Usage: bash tests/fuzz.sh [target...]        (default: every target)
#        FUZZ_SECONDS=600 bash tests/fuzz.sh pipeline   (a longer campaign)
set -euo pipefail
cd "$(dirname "$0")/fuzz/fuzz"

seconds=${FUZZ_SECONDS:-20}
step() { printf '\n==> %s\n' "$*"; }

step "toolchain: nightly and cargo-fuzz"
rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
command -v cargo-fuzz >/dev/null 2>&1 || cargo +nightly install cargo-fuzz --locked

step "build the fuzz targets"
cargo +nightly fuzz build

if [ "$#" -gt 0 ]; then targets=("$@"); else mapfile -t targets < <(cargo +nightly fuzz list); fi
for t in "${targets[@]}"; do
    step "fuzz $t for ${seconds}s"
    mkdir -p "corpus/$t"
    seeds=()
    for d in "../seeds/$t" "../regressions/$t"; do [ -d "$d" ] && seeds+=("$d"); done
    # The working corpus (corpus/, not checked in) grows; the checked-in
    # seeds and regressions are only read.
    # -rss_limit_mb: a target that allocates without bound is a finding too.
    if ! cargo +nightly fuzz run "$t" "corpus/$t" "${seeds[@]}" -- \
        -max_total_time="$seconds" -rss_limit_mb=2048 -print_final_stats=1 \
        2>"corpus/$t.log"; then
        tail -n 40 "corpus/$t.log"
        echo "fuzz target $t failed: crashing input in tests/fuzz/fuzz/artifacts/$t/" >&2
        exit 1
    fi
    grep -E '^(stat::number_of_executed_units|Done)' "corpus/$t.log" || true
done

echo
echo "fuzzing passed: ${targets[*]}"
