"""A Zenoh router of eclipse-zenoh (Python): router mode, listening on
tcp/127.0.0.1:PORT only, multicast scouting off; it routes between the
clients that connect to it until it is killed. Given KEY, it also prints
every sample published below KEY as a JSON line ({"key", "payload"}).
Usage: zenoh_router.py PORT [KEY]"""
import json
import sys
import threading

import zenoh

from common import ready

port = int(sys.argv[1])
key = sys.argv[2] if len(sys.argv) > 2 else None

conf = zenoh.Config()
conf.insert_json5("mode", '"router"')
conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
conf.insert_json5("connect/endpoints", "[]")
conf.insert_json5("scouting/multicast/enabled", "false")


def on_sample(sample):
    line = {"key": str(sample.key_expr), "payload": json.loads(sample.payload.to_string())}
    print(json.dumps(line), flush=True)


with zenoh.open(conf) as session:
    if key is not None:
        sub = session.declare_subscriber(f"{key}/**", on_sample)
    ready(port)
    threading.Event().wait()
