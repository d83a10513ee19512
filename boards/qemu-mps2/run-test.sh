#!/usr/bin/env bash
# The qemu-mps2 firmware as a test: builds it (release), runs it under QEMU on
# mps2-an386 (Cortex-M4F) and mps2-an500 (Cortex-M7) with `-icount shift=0`,
# and checks, for each machine:
#   - it exits with success and its last line is `ok`;
#   - its output, less the `measure` lines, equals expected/firmware-output.txt
#     (less its `measure` lines);
#   - its event, stats and summary lines equal expected/host-events.txt, the
#     host pipeline's output for the same frames (bit-exact: the summary line
#     holds a digest over the events' float bits), and so do its gesture
#     lines and the summary lines' gesture, wire and CAN digests;
#   - the SysTick instruction clock reads a 1,000,000-instruction loop right;
#   - each figure of budgets.toml (RAM, flash, instructions per frame) has not
#     grown more than 10 % over it, and none is over its target.
# Then the `defmt` feature: builds the firmware with it (DEFMT_LOG=trace), runs
# it on mps2-an386 with semihosting stdout (raw defmt frames) to a file,
# decodes that with `defmt-print -e <elf>`, and checks the decoded log: its
# event/stats/summary lines equal expected/host-events.txt, the core's debug
# lines name every touch start/end/cancel of it, there is one trace line per
# frame, and it ends with `ok`.
#
#   bash boards/qemu-mps2/run-test.sh              # the test
#   bash boards/qemu-mps2/run-test.sh --update     # rewrite firmware-output.txt and budgets.toml
#   bash boards/qemu-mps2/run-test.sh --regenerate # first rewrite the fixture and
#                                                  # host-events.txt from the host
#
# Installs what it needs on a fresh machine: the thumbv7em-none-eabihf target
# (rustup), qemu-system-arm and binutils (readelf) from apt, and defmt-print
# (cargo install, kept in ~/.cargo/bin) if missing.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
update=0
regenerate=0
for arg in "$@"; do
    case "$arg" in
        --update) update=1 ;;
        --regenerate) regenerate=1; update=1 ;;
        *) echo "usage: $0 [--update | --regenerate]" >&2; exit 2 ;;
    esac
done

say() { printf 'qemu-mps2: %s\n' "$*"; }
fail() { printf 'qemu-mps2: FAIL: %s\n' "$*" >&2; exit 1; }

# --- Tools ---------------------------------------------------------------
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
    say "adding the rustup target thumbv7em-none-eabihf"
    rustup target add thumbv7em-none-eabihf
fi
missing=()
command -v qemu-system-arm >/dev/null || missing+=(qemu-system-arm)
command -v readelf >/dev/null || missing+=(binutils)
if ((${#missing[@]})); then
    sudo=()
    [[ $(id -u) -eq 0 ]] || sudo=(sudo)
    say "installing ${missing[*]}"
    "${sudo[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# --- Fixture (only with --regenerate) --------------------------------------
if ((regenerate)); then
    say "regenerating the fixture and host-events.txt from the host"
    (cd "$repo" && cargo run --release -q -p omnisurf --example board_fixture -- "$here")
fi

# --- Build ---------------------------------------------------------------
cd "$here"
cargo build --release -q
# The firmware is its own workspace; CARGO_TARGET_DIR moves its output too.
target_dir=${CARGO_TARGET_DIR:-$here/target}
elf="$target_dir/thumbv7em-none-eabihf/release/omnisurf-qemu-mps2"

# Section sizes: what is loaded into flash, and static RAM.
section() {
    local hex
    hex=$(readelf -SW "$elf" | awk -v name="$1" '
        { for (i = 1; i <= NF; i++) if ($i == name) { print $(i + 4); exit } }')
    echo $((16#${hex:-0}))
}
flash_total=0
for s in .vector_table .text .rodata .data .gnu.sgstubs; do
    flash_total=$((flash_total + $(section "$s")))
done
static_ram=0
for s in .data .bss .uninit; do
    static_ram=$((static_ram + $(section "$s")))
done

# --- Run on both machines --------------------------------------------------
out_dir="$target_dir/qemu-out"
mkdir -p "$out_dir"
machines=("mps2-an386 cortex-m4" "mps2-an500 cortex-m7")
for entry in "${machines[@]}"; do
    read -r machine cpu <<<"$entry"
    out="$out_dir/$machine.txt"
    start=$(date +%s%N)
    status=0
    timeout 300 qemu-system-arm -machine "$machine" -cpu "$cpu" \
        -display none -monitor none -serial null \
        -icount shift=0 -semihosting-config enable=on,target=native \
        -kernel "$elf" </dev/null >"$out" || status=$?
    ms=$((($(date +%s%N) - start) / 1000000))
    say "$machine ($cpu): exit $status in ${ms} ms, $(grep -c '^event ' "$out" || true) events"
    [[ $status -eq 0 ]] || { tail -5 "$out" >&2; fail "$machine exited with $status"; }
    [[ "$(tail -n 1 "$out")" == ok ]] || fail "$machine: last line is not \`ok\`"
done

ref="$out_dir/mps2-an386.txt"
if ((update)); then
    cp "$ref" "$here/expected/firmware-output.txt"
    say "wrote expected/firmware-output.txt"
fi

for entry in "${machines[@]}"; do
    read -r machine _ <<<"$entry"
    out="$out_dir/$machine.txt"
    diff -u <(grep -v '^measure ' "$here/expected/firmware-output.txt") <(grep -v '^measure ' "$out") \
        || fail "$machine: output differs from expected/firmware-output.txt"
    diff -u "$here/expected/host-events.txt" <(grep -E '^(event|gesture|stats|summary) ' "$out") \
        || fail "$machine: events differ from the host's (expected/host-events.txt)"
done
say "both machines: output as expected, events equal to the host's ($(grep -m 1 '^summary ' "$ref"))"

# --- Budgets ---------------------------------------------------------------
# `measure` lines are `measure GROUP key=value ...`; keys are unique.
measured() {
    local v
    v=$(grep '^measure ' "$ref" | tr ' ' '\n' | sed -n "s/^$1=//p" | head -n 1)
    [[ -n "$v" ]] || fail "no measured figure \`$1\`"
    echo "$v"
}
for entry in "${machines[@]}"; do
    read -r machine _ <<<"$entry"
    cmp -s <(grep '^measure ' "$ref") <(grep '^measure ' "$out_dir/$machine.txt") \
        || say "note: $machine measures differently from mps2-an386"
done
check_expected=$(measured check_loop_expected)
check_measured=$(measured check_loop_measured)
((check_measured >= check_expected - 40 && check_measured <= check_expected + 40)) \
    || fail "instruction clock: a $check_expected-instruction loop measured $check_measured"

fixture_bytes=$(measured fixture_bytes)
declare -A now=(
    [state_plus_scratch_bytes]=$(measured state_plus_scratch_bytes)
    [pipeline_bytes]=$(measured pipeline_bytes)
    [process_stack_bytes]=$(measured process_stack_bytes)
    [events_bytes]=$(measured events_bytes)
    [stack_peak_bytes]=$(measured peak_bytes)
    [static_ram_bytes]=$static_ram
    [firmware_bytes]=$((flash_total - fixture_bytes))
    [fixture_bytes]=$fixture_bytes
    [per_frame_max]=$(measured per_frame_max)
    [per_frame_mean]=$(measured per_frame_mean)
)
declare -A target=(
    [state_plus_scratch_bytes]=65536
    [firmware_bytes]=131072
    [per_frame_max]=3000000
)
order=(state_plus_scratch_bytes pipeline_bytes process_stack_bytes events_bytes stack_peak_bytes
    static_ram_bytes firmware_bytes fixture_bytes per_frame_max per_frame_mean)

budgets="$here/budgets.toml"
if ((update)); then
    cat >"$budgets" <<EOF
# Budgets of the qemu-mps2 firmware, as measured by run-test.sh (both QEMU
# machines give the same figures). The test fails when a figure grows more
# than 10 % over the one here, or over its target. After a deliberate change,
# rerun \`bash boards/qemu-mps2/run-test.sh --update\` and commit this file.

[ram]
# Pipeline state (static) + event queue + gesture recogniser, gesture queue
# and encoders + the deeper of the stacks process() and the gesture/wire/CAN
# step use (the core's scratch: ccl's row buffers, the contact list).
# Target 64 KiB.
state_plus_scratch_bytes = ${now[state_plus_scratch_bytes]}
# size_of::<Pipeline<1024, 32, 10, 16>>(): zone points, labels, zone segments, tracker.
pipeline_bytes = ${now[pipeline_bytes]}
# Deepest stack below the frame loop during Pipeline::process.
process_stack_bytes = ${now[process_stack_bytes]}
# heapless::Vec<TouchEvent, 32>.
events_bytes = ${now[events_bytes]}
# Deepest stack of the whole run from the stack top (start-up's by-value
# Pipeline::new dominates; includes the fixture source's inflater, 10 KiB).
stack_peak_bytes = ${now[stack_peak_bytes]}
# .data + .bss: includes the 614400-byte 640x480 frame buffer (the camera's
# DMA target) and the 64050-byte inflate staging buffer of the test harness.
static_ram_bytes = ${now[static_ram_bytes]}

[flash]
# Everything loaded into flash except the frame fixture. Target 128 KiB.
firmware_bytes = ${now[firmware_bytes]}
# fixtures/frames.bin and its index.
fixture_bytes = ${now[fixture_bytes]}

[instructions]
# Instructions per lateral frame: Pipeline::process, then the gesture
# recogniser and the wire (COBS) and CAN encoding of the frame's messages;
# worst and mean over the fixture's frames, by SysTick under -icount
# shift=0. Target 3000000.
per_frame_max = ${now[per_frame_max]}
per_frame_mean = ${now[per_frame_mean]}
EOF
    say "wrote budgets.toml"
fi

budget() {
    local v
    v=$(sed -n "s/^$1 *= *\([0-9]*\).*/\1/p" "$budgets" | head -n 1)
    [[ -n "$v" ]] || fail "budgets.toml has no \`$1\`"
    echo "$v"
}
over=0
for key in "${order[@]}"; do
    b=$(budget "$key")
    v=${now[$key]}
    limit=$((b + b / 10))
    t=${target[$key]:-}
    note="budget $b"
    [[ -n "$t" ]] && note="$note, target $t"
    if ((v > limit)); then
        say "  $key = $v: more than 10 % over the $note"
        over=1
    elif [[ -n "$t" ]] && ((v > t)); then
        say "  $key = $v: over its target ($note)"
        over=1
    else
        say "  $key = $v ($note)"
    fi
done
((over == 0)) || fail "a budget is exceeded (after a deliberate change: --update, and commit budgets.toml)"

# --- defmt: the log as raw defmt frames, decoded by defmt-print -------------
# defmt-print 1.2 reads defmt's wire format of defmt 1.x (Cargo.lock: 1.2).
defmt_print_version=1.2.0
defmt_print="$(command -v defmt-print || echo "${CARGO_HOME:-$HOME/.cargo}/bin/defmt-print")"
if [[ ! -x "$defmt_print" ]]; then
    say "installing defmt-print $defmt_print_version (cargo install --locked; a few minutes)"
    cargo install defmt-print --locked --version "$defmt_print_version" -q
fi
start=$(date +%s%N)
# DEFMT_LOG sets at build time which levels are kept: trace keeps the core's
# trace (one line per frame) and debug (touch start/end/cancel) messages.
DEFMT_LOG=trace cargo build --release -q --features defmt
defmt_elf="$out_dir/omnisurf-qemu-mps2-defmt"
cp "$elf" "$defmt_elf"
# Put the default ELF back (both builds are cached: this only relinks the file).
cargo build --release -q
status=0
timeout 300 qemu-system-arm -machine mps2-an386 -cpu cortex-m4 \
    -display none -monitor none -serial null \
    -icount shift=0 -semihosting-config enable=on,target=native \
    -kernel "$defmt_elf" </dev/null >"$out_dir/defmt.bin" || status=$?
[[ $status -eq 0 ]] || fail "defmt firmware exited with $status"
"$defmt_print" -e "$defmt_elf" --show-skipped-frames <"$out_dir/defmt.bin" \
    >"$out_dir/defmt.txt" 2>"$out_dir/defmt-print.err" \
    || { cat "$out_dir/defmt-print.err" >&2; fail "defmt-print failed"; }
decoded="$out_dir/defmt.txt"
! grep -qi 'skip\|malformed' "$decoded" "$out_dir/defmt-print.err" \
    || fail "defmt-print skipped malformed frames (see $out_dir/defmt-print.err)"
[[ "$(tail -n 1 "$decoded")" == ok ]] || fail "defmt: the decoded log does not end with \`ok\`"
diff -u "$here/expected/host-events.txt" <(grep -E '^(event|gesture|stats|summary) ' "$decoded") \
    || fail "defmt: the decoded events differ from the host's (expected/host-events.txt)"
diff -u <(sed -En 's/^event frame=([0-9]+) .* id=([0-9]+) phase=(start|end|cancel) .*/DEBUG frame \1: touch \2 \3/p' \
    "$here/expected/host-events.txt") <(grep '^DEBUG frame .*: touch ' "$decoded" | sed 's/ at (.*)$//') \
    || fail "defmt: the core's debug lines do not name the touches' start/end/cancel"
frames=$(sed -n 's/^stats frames=\([0-9]*\) .*/\1/p' "$here/expected/host-events.txt")
traced=$(grep -cE '^TRACE frame [0-9]+: [0-9]+ points, ' "$decoded" || true)
((traced == frames)) || fail "defmt: $traced trace lines \`frame N: ...\` for $frames frames"
ms=$((($(date +%s%N) - start) / 1000000))
say "defmt: $(wc -c <"$out_dir/defmt.bin") bytes of defmt frames decoded by defmt-print into" \
    "$(wc -l <"$decoded") lines as expected ($traced trace, $(grep -c '^DEBUG ' "$decoded") debug) in ${ms} ms"
say "passed"
