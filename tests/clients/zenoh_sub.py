"""eclipse-zenoh (Python) subscribes to what an omnisurf `zenoh:` sink
publishes: a peer listening on tcp/127.0.0.1:PORT (multicast scouting off),
every sample below KEY in arrival order, and the node's liveliness token.
It stops when the token goes (the node closed its session) or after
TIMEOUT seconds. Usage: zenoh_sub.py KEY PORT [TIMEOUT]"""
import json
import sys
import threading
import time

import zenoh

from common import done, ready

key, port = sys.argv[1], int(sys.argv[2])
timeout = float(sys.argv[3]) if len(sys.argv) > 3 else 60.0

conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
conf.insert_json5("connect/endpoints", "[]")
conf.insert_json5("scouting/multicast/enabled", "false")

lock = threading.Lock()
samples = []
alive = []
gone = threading.Event()


def on_sample(sample):
    with lock:
        samples.append({
            "key": str(sample.key_expr),
            "encoding": str(sample.encoding),
            "payload": json.loads(sample.payload.to_string()),
        })


def on_token(sample):
    with lock:
        alive.append({"key": str(sample.key_expr), "kind": str(sample.kind)})
    if sample.kind == zenoh.SampleKind.DELETE:
        gone.set()


with zenoh.open(conf) as session:
    sub = session.declare_subscriber(f"{key}/**", on_sample)
    tokens = session.liveliness().declare_subscriber(f"{key}/alive", on_token)
    ready(port)
    t0 = time.monotonic()
    gone.wait(timeout)
    with lock:
        done({"samples": samples, "alive": alive, "seconds": time.monotonic() - t0,
              "timed_out": not gone.is_set()})
