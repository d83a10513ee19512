#!/usr/bin/env bash
# What `omnisurf console` costs beyond `omnisurf run`: both on the same
# 30 s, 640x480, 30 fps simulated recording, paced as a camera; the console
# watched by one headless Chromium (Debian's chromium and chromium-driver).
# Prints each one's CPU time as a share of one core. Usage:
#   bash tests/console-cost.sh
# The README's figure and docs/console.md come from this.
set -euo pipefail
cd "$(dirname "$0")/.."
for tool in chromedriver curl python3; do
    command -v "$tool" >/dev/null || { echo "needs $tool (apt-get install chromium chromium-driver curl python3)" >&2; exit 1; }
done
cargo build --release -q -p omnisurf
bin=$PWD/target/release/omnisurf
work=$(mktemp -d)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT

"$bin" demo --out "$work/demo" >/dev/null
calib=$work/demo/calib.toml
"$bin" sim lateral --scenario episodes --duration 30 --out "$work/rec" >/dev/null

cpu() { awk '{print $14 + $15}' "/proc/$1/stat"; }
share() { python3 -c "print(f'{100 * ($2 - $1) / $(getconf CLK_TCK) / ($4 - $3):.1f}')"; }

t0=$(date +%s.%N)
"$bin" run --source "replay:$work/rec" --calib "$calib" --realtime --sink jsonl:/dev/null 2>/dev/null &
rpid=$!
pids+=("$rpid")
# CPU time of a child that has ended is in its parent's: read it just before.
r1=0
while kill -0 "$rpid" 2>/dev/null; do r1=$(cpu "$rpid" 2>/dev/null || echo "$r1"); sleep 0.2; done
t1=$(date +%s.%N)
echo "run:     $(share 0 "$r1" "$t0" "$t1") % of one core over $(printf %.1f "$(python3 -c "print($t1 - $t0)")") s"

port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
"$bin" console --source "replay:$work/rec" --calib "$calib" --listen "127.0.0.1:$port" >/dev/null &
cpid=$!
pids+=("$cpid")
api=http://127.0.0.1:$port/api
json=(-H 'Content-Type: application/json')
until curl -s -o /dev/null "$api/state"; do sleep 0.1; done
curl -s "${json[@]}" -d '{"cmd":"pause"}' "$api/control" >/dev/null
dport=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')
chromedriver --port="$dport" >/dev/null 2>&1 &
pids+=($!)
wd=http://127.0.0.1:$dport
until curl -s -o /dev/null "$wd/status"; do sleep 0.1; done
caps='{"capabilities":{"alwaysMatch":{"browserName":"chrome","goog:chromeOptions":{"args":["--headless=new","--no-sandbox","--disable-gpu","--disable-dev-shm-usage","--window-size=1400,1000"]}}}}'
sid=$(curl -s "${json[@]}" -d "$caps" "$wd/session" | python3 -c 'import json, sys; print(json.load(sys.stdin)["value"]["sessionId"])')
curl -s "${json[@]}" -d "{\"url\":\"http://127.0.0.1:$port/\"}" "$wd/session/$sid/url" >/dev/null
sleep 2
c0=$(cpu "$cpid")
t0=$(date +%s.%N)
curl -s "${json[@]}" -d '{"cmd":"play"}' "$api/control" >/dev/null
until curl -s "$api/state" | grep -q '"ended":true'; do sleep 0.5; done
c1=$(cpu "$cpid")
t1=$(date +%s.%N)
shown=$(curl -s "${json[@]}" -d '{"script":"return window.omnisurf.picturesShown","args":[]}' "$wd/session/$sid/execute/sync" \
    | python3 -c 'import json, sys; print(json.load(sys.stdin)["value"])')
frames=$(curl -s "$api/state" | python3 -c 'import json, sys; s = json.load(sys.stdin); print(s["frames"], "frames read,", s["unreadable"], "unreadable")')
curl -s -X DELETE "$wd/session/$sid" >/dev/null
echo "console: $(share "$c0" "$c1" "$t0" "$t1") % of one core over $(printf %.1f "$(python3 -c "print($t1 - $t0)")") s, one browser watching: $frames, $shown pictures shown"
