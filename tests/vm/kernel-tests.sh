#!/usr/bin/env bash
# The tests that need a Linux kernel with CAN and uinput, in one boot of the
# kernel test rig (tests/vm/run.sh): the SocketCAN sink on vcan0 over the
# demo recording, the uinput touchscreen read back from evdev, and the
# `omnisurf` program itself with both sinks on the same recording.
# Cost: `omnisurf demo` for the fixture (~45 s), static builds of the test
# programs (minutes the first time, seconds after), the VM (~25 s).
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$root"

fixture="$(mktemp -d "${TMPDIR:-/tmp}/omnisurf-vm-fixture.XXXXXX")"
trap 'rm -rf "$fixture"' EXIT
# The recording and calibration the SocketCAN test runs, made here by the
# host program as a user would.
cargo run --release -q -p omnisurf -- demo --out "$fixture" >/dev/null
test -s "$fixture/calib.toml" && test -d "$fixture/demo"
# The program as a user on a board with CAN would build it, statically.
RUSTFLAGS="-C target-feature=+crt-static" cargo build --release -q \
    --target x86_64-unknown-linux-gnu -p omnisurf --features socketcan --bin omnisurf
program="${CARGO_TARGET_DIR:-$root/target}/x86_64-unknown-linux-gnu/release/omnisurf"

bash tests/vm/run.sh \
    --module can-raw --module vcan \
    --module uinput --module evdev \
    --bin omnisurf-vm-guest:vm-socketcan \
    --bin omnisurf-vm-guest:vm-uinput \
    --bin omnisurf-vm-guest:vm-cli \
    --file "$program:/data/bin/omnisurf" \
    --file "$fixture/demo:/data/demo/recording" \
    --file "$fixture/calib.toml:/data/demo/calib.toml" \
    "$@"
