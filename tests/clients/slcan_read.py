"""python-can's slcan interface reads omnisurf frames from a pty; cantools
decodes each with docs/omnisurf.dbc. Usage: slcan_read.py PORT DBC COUNT"""
import sys
import time

import can
import cantools

from common import done, ready

port, dbc, count = sys.argv[1], sys.argv[2], int(sys.argv[3])
db = cantools.database.load_file(dbc)
bus = can.Bus(interface="slcan", channel=port, bitrate=500000, sleep_after_open=0.2)
ready()
frames = []
deadline = time.monotonic() + 30
while len(frames) < count and time.monotonic() < deadline:
    msg = bus.recv(timeout=0.5)
    if msg is None:
        continue
    data = bytes(msg.data)
    signals = db.decode_message(msg.arbitration_id, data, decode_choices=False, scaling=True)
    frames.append({
        "id": msg.arbitration_id,
        "extended": msg.is_extended_id,
        "dlc": msg.dlc,
        "data": data.hex(),
        "name": db.get_message_by_frame_id(msg.arbitration_id).name,
        "signals": {k: float(v) for k, v in signals.items()},
    })
bus.shutdown()
done(frames)
