#!/usr/bin/env bash
# The one test command: sets up what the tests need on a fresh machine, then
# runs every test. Usage: bash tests/run-all.sh
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

step "toolchain: rustfmt, clippy, thumbv7em-none-eabihf, aarch64-unknown-linux-gnu"
rustup component add rustfmt clippy >/dev/null 2>&1 || true
for target in thumbv7em-none-eabihf aarch64-unknown-linux-gnu; do
    rustup target list --installed | grep -qx "$target" || rustup target add "$target"
done

step "format"
cargo fmt --all -- --check

step "clippy (workspace, all targets, warnings are errors)"
cargo clippy --workspace --all-targets --release -- -D warnings

step "core builds for a microcontroller (no std, no alloc)"
cargo build -p omnisurf-core --release --target thumbv7em-none-eabihf
(cd boards/link-check && cargo build --release)

step "the host program checks for the boards' aarch64 target"
cargo check --release --target aarch64-unknown-linux-gnu -p omnisurf

step "firmware: the core on Cortex-M4F and M7 under QEMU, events equal to the host's, budgets kept"
bash boards/qemu-mps2/run-test.sh

step "robot-controller outputs against real clients (python-can, cantools, pyserial, python-osc over socat)"
bash tests/clients/run.sh

step "kernel tests in a QEMU VM with Debian's kernel: SocketCAN on vcan0, the uinput touchscreen read back from evdev"
bash tests/vm/kernel-tests.sh

step "tests (unit, property, integration, end to end)"
cargo test --workspace --release

step "fuzzing: every fuzz target for a short fixed time, and the seeds and regressions replayed"
bash tests/fuzz.sh
cargo test --release --manifest-path core/fuzz/Cargo.toml

step "demo runs"
demo_dir=$(mktemp -d)
cargo run --release -q -p omnisurf -- demo --out "$demo_dir" >/dev/null
test -s "$demo_dir/demo.png"
rm -rf "$demo_dir"

echo
echo "all test steps passed"
