#!/usr/bin/env bash
# The one test command: sets up what the tests need on a fresh machine, then
# runs every test. Usage: bash tests/run-all.sh
set -euo pipefail
cd "$(dirname "$0")/.."

# Each step says when it starts, minutes:seconds since the script did, so a
# CI log shows where the time goes.
step() { printf '\n==> [%02d:%02d] %s\n' $((SECONDS / 60)) $((SECONDS % 60)) "$*"; }

step "toolchain: rustfmt, clippy, thumbv7em-none-eabihf, aarch64-unknown-linux-gnu"
rustup component add rustfmt clippy >/dev/null 2>&1 || true
for target in thumbv7em-none-eabihf aarch64-unknown-linux-gnu; do
    rustup target list --installed | grep -qx "$target" || rustup target add "$target"
done

step "system packages of the live sources: libopenni2-0 (OpenNI2 runtime, for the openni2 tests), clang and libclang-dev (bindgen of the v4l crate)"
live_need=()
for p in libopenni2-0 clang libclang-dev; do dpkg -s "$p" >/dev/null 2>&1 || live_need+=("$p"); done
if [ ${#live_need[@]} -gt 0 ]; then
    [ "$(id -u)" = 0 ] || { echo "missing ${live_need[*]}: apt-get install ${live_need[*]}" >&2; exit 1; }
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${live_need[@]}" >/dev/null
fi

step "system packages of the console's browser test: chromium and chromium-driver (headless Chromium over WebDriver)"
browser_need=()
for p in chromium chromium-driver; do dpkg -s "$p" >/dev/null 2>&1 || browser_need+=("$p"); done
if [ ${#browser_need[@]} -gt 0 ]; then
    [ "$(id -u)" = 0 ] || { echo "missing ${browser_need[*]}: apt-get install ${browser_need[*]}" >&2; exit 1; }
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${browser_need[@]}" >/dev/null
fi

step "system packages of the aarch64 sensor node: qemu-user-static (user-mode emulation), gcc-aarch64-linux-gnu and libc6-dev-arm64-cross (cross linker and C library, .cargo/config.toml)"
cross_need=()
for p in qemu-user-static gcc-aarch64-linux-gnu libc6-dev-arm64-cross; do dpkg -s "$p" >/dev/null 2>&1 || cross_need+=("$p"); done
if [ ${#cross_need[@]} -gt 0 ]; then
    [ "$(id -u)" = 0 ] || { echo "missing ${cross_need[*]}: apt-get install ${cross_need[*]}" >&2; exit 1; }
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${cross_need[@]}" >/dev/null
fi

step "format"
cargo fmt --all -- --check

# Every cargo step on the host builds with the same packages and features,
# so one build serves them all (a different feature set rebuilds the
# dependencies it changes: Zenoh alone is minutes).
features="omnisurf/zenoh,omnisurf/openni2,omnisurf/v4l2,omnisurf/usb"

step "clippy (workspace, all targets, the program with Zenoh and every live source, warnings are errors)"
cargo clippy --workspace --all-targets --release --features "$features" -- -D warnings

step "core builds for a microcontroller (no std, no alloc)"
cargo build -p omnisurf-core --release --target thumbv7em-none-eabihf
(cd boards/link-check && cargo build --release)

step "the program with Zenoh built for the boards' aarch64 target (profile cross-node), to run as a sensor node under qemu-user below"
cargo build --profile cross-node --target aarch64-unknown-linux-gnu -p omnisurf --features zenoh
export OMNISURF_AARCH64_BIN="${CARGO_TARGET_DIR:-$PWD/target}/aarch64-unknown-linux-gnu/cross-node/omnisurf"

step "firmware: the core on Cortex-M4F and M7 under QEMU, events equal to the host's, budgets kept"
bash boards/qemu-mps2/run-test.sh

step "the real clients the output tests talk to: socat, and a venv with python-can, cantools, pyserial, python-osc, eclipse-zenoh, zenoh-ros2-sdk"
bash tests/clients/setup.sh

step "kernel tests in a QEMU VM with Debian's kernel: SocketCAN on vcan0, the uinput touchscreen read back from evdev"
bash tests/vm/kernel-tests.sh

# Among them: the serial, CAN, TUIO, Zenoh and ROS 2 outputs against the
# real clients; remote sensors over Zenoh on loopback (two sensor-node
# processes, one the aarch64 build under qemu-user, and a fusing node give
# the one-process touches; a killed node is lost within 200 ms and back when
# restarted; nodes go on through a router killed and restarted); the live
# sources on an OpenNI2 recording; the fuzz targets' seeds and regressions.
step "tests (unit, property, integration, end to end, real clients, remote sensors, live sources)"
cargo test --workspace --release --features "$features"

step "live sources in the kernel test rig: vivid Y16 through the v4l2 source; USB enumeration and hot-plug with QEMU's xHCI (about 1 min with the VM cached)"
bash tests/vm/run.sh --module vivid --module xhci_pci \
    --bin omnisurf-v4l2:vm-v4l2-vivid --bin omnisurf-usb:vm-usb-hotplug \
    --qemu -device --qemu qemu-xhci,id=xhci --qemu -device --qemu usb-kbd,bus=xhci.0

step "fuzzing: every fuzz target for a short fixed time from its seeds and regressions"
bash tests/fuzz.sh

step "demo runs"
demo_dir=$(mktemp -d)
cargo run --release -q -p omnisurf -- demo --out "$demo_dir" >/dev/null
test -s "$demo_dir/demo.png"
rm -rf "$demo_dir"

step "eval robustness: one randomised rig of each kind, calibrated and scored (the README's figures: --rigs 50)"
robustness_dir=$(mktemp -d)
seed=$((RANDOM % 1000))
echo "seed $seed"
cargo run --release -q -p omnisurf -- eval robustness --rigs 1 --seed "$seed" \
    --out "$robustness_dir" --pictures "$robustness_dir" | tail -n 25
test -s "$robustness_dir/eval-robustness.json"
rm -rf "$robustness_dir"

echo
echo "all test steps passed"
