"""pyserial reads omnisurf wire frames (COBS, 0x00-delimited) from a pty and
checks each against the JSONL of the events that produced them, using only
docs/protocol.md. Usage: serial_read.py PORT EXPECTED.jsonl"""
import binascii
import json
import struct
import sys
import time

import serial

from common import done, ready

PHASES = ["start", "move", "end", "cancel"]
HEALTH = ["ok", "lost", "ended"]


def cobs_decode(data):
    out = bytearray()
    i = 0
    while i < len(data):
        code = data[i]
        if code == 0:
            raise ValueError("zero in COBS frame")
        block = data[i + 1:i + code]
        if len(block) != code - 1:
            raise ValueError("truncated COBS block")
        out += block
        i += code
        if code != 0xFF and i < len(data):
            out.append(0)
    return bytes(out)


def parse(msg):
    if len(msg) < 18:
        raise ValueError("short message")
    version, kind, plen, seq, t_us = struct.unpack_from("<BBHIQ", msg, 0)
    if version != 1:
        raise ValueError(f"version {version}")
    if len(msg) != 16 + plen + 2:
        raise ValueError("length")
    (crc,) = struct.unpack_from("<H", msg, 16 + plen)
    if binascii.crc_hqx(msg[:16 + plen], 0xFFFF) != crc:
        raise ValueError("bad CRC")
    p = msg[16:16 + plen]
    m = {"seq": seq, "t_us": t_us}
    if kind == 1:
        frame, tid, sensor, phase, u, v, x, y, h, fingers, _r = struct.unpack("<IHBBiiiihBB", p)
        m.update(kind="touch", frame=frame, id=tid, sensor=sensor, phase=PHASES[phase],
                 u=u / 16, v=v / 16, x_mm=x / 100, y_mm=y / 100, height_mm=h / 100,
                 fingers=fingers)
    elif kind == 3:
        (frame, sensor, health, fps, calib, fd, pd, ed, sd, touches,
         interval) = struct.unpack("<IBBHIIIIIHH", p)
        m.update(kind="status", frame=frame, sensor=sensor, health=HEALTH[health],
                 fps=fps / 100, calibration_id=calib, frames_dropped=fd,
                 points_dropped=pd, events_dropped=ed, sink_dropped=sd,
                 touches=touches, interval_ms=interval)
    elif kind == 2:
        m.update(kind="gesture")
    else:
        raise ValueError(f"kind {kind}")
    return m


port, expected_path = sys.argv[1], sys.argv[2]
expected = [json.loads(line) for line in open(expected_path) if line.strip()]
ser = serial.Serial(port, 115200, timeout=0.2)
ser.reset_input_buffer()
ready()
buf = bytearray()
got = []
deadline = time.monotonic() + 30
while len(got) < len(expected) and time.monotonic() < deadline:
    buf += ser.read(4096)
    while b"\x00" in buf:
        frame, _, rest = buf.partition(b"\x00")
        buf = bytearray(rest)
        if frame:
            got.append(parse(cobs_decode(bytes(frame))))

errors = []
if len(got) != len(expected):
    errors.append(f"got {len(got)} messages, expected {len(expected)}")
for g, e in zip(got, expected):
    for k, want in e.items():
        have = g.get(k)
        if isinstance(want, float):
            tol = 1 / 16 if k in ("u", "v") else (0.01 if k != "fps" else 0.01)
            if have is None or abs(have - want) > tol:
                errors.append(f"seq {e['seq']}: {k}={have}, expected {want}")
        elif have != want:
            errors.append(f"seq {e['seq']}: {k}={have!r}, expected {want!r}")
done({"received": len(got), "errors": errors[:20]})
sys.exit(1 if errors else 0)
