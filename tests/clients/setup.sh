#!/usr/bin/env bash
# The real third-party clients of the serial, CAN (SLCAN), TUIO, Zenoh and
# ROS 2 (rmw_zenoh) sinks' tests. Sets up on a fresh machine: socat from apt
# (as root), and a Python venv at tests/clients/.venv with python-can 4,
# cantools, pyserial, python-osc, eclipse-zenoh 1.10 (the release line of
# the zenoh crate), and zenoh-ros2-sdk 0.1.8 with rosbags 0.11 (a ROS 2
# client that needs no ROS: rmw_zenoh's conventions, rosbags' CDR).
# The Rust integration tests that drive those clients are part of
# `cargo test --workspace` (tests/run-all.sh); a missing client makes them
# fail, never skip. To run them alone after this script, for example:
#   cargo test --release -p omnisurf-can --test slcan_python
#   cargo test --release -p omnisurf --features zenoh --test zenoh_python
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
cd "$root"

if ! command -v socat >/dev/null; then
    if [ "$(id -u)" = 0 ]; then
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq socat >/dev/null
    else
        echo "socat is missing and we are not root: apt-get install socat" >&2
        exit 1
    fi
fi

venv="$here/.venv"
if ! "$venv/bin/python" -c 'import can, cantools, serial, pythonosc, zenoh, zenoh_ros2_sdk, rosbags' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check \
        'python-can==4.*' cantools pyserial python-osc 'eclipse-zenoh==1.10.*' \
        'zenoh-ros2-sdk==0.1.8' 'rosbags==0.11.*'
fi
"$venv/bin/python" -c 'import can, cantools, serial, pythonosc; print("clients: python-can", can.__version__, "cantools", cantools.__version__)'
"$venv/bin/pip" show eclipse-zenoh | sed -n 's/^Version: /clients: eclipse-zenoh /p'
"$venv/bin/pip" show zenoh-ros2-sdk rosbags | sed -n 's/^Name: /clients: /p; s/^Version: /  version /p'
