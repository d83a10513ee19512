#!/usr/bin/env bash
# Real third-party client tests of the serial, CAN (SLCAN), TUIO and Zenoh
# sinks. Sets up on a fresh machine: socat from apt (as root), and a Python
# venv at tests/clients/.venv with python-can 4, cantools, pyserial,
# python-osc and eclipse-zenoh 1.10 (the release line of the zenoh crate).
# Then runs the Rust integration tests that drive those clients. A missing
# client makes the tests fail, never skip.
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
if ! "$venv/bin/python" -c 'import can, cantools, serial, pythonosc, zenoh' 2>/dev/null; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check \
        'python-can==4.*' cantools pyserial python-osc 'eclipse-zenoh==1.10.*'
fi
"$venv/bin/python" -c 'import can, cantools, serial, pythonosc; print("clients: python-can", can.__version__, "cantools", cantools.__version__)'
"$venv/bin/pip" show eclipse-zenoh | sed -n 's/^Version: /clients: eclipse-zenoh /p'

cargo test --release -p omnisurf-can --test slcan_python --test dbc_agrees --test parsers
cargo test --release -p omnisurf-serial --test serial_python
cargo test --release -p omnisurf-tuio --test tuio_python
cargo test --release -p omnisurf --features zenoh --test zenoh_python
