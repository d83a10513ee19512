"""A ROS 2 subscriber that needs no ROS: zenoh-ros2-sdk (rmw_zenoh's key
expressions, liveliness tokens and RIHS01 type hashes, computed from the
.msg files) subscribes to what an omnisurf `ros2:` sink publishes, and
rosbags (the SDK's CDR library) decodes it.

The client is a peer listening on tcp/127.0.0.1:PORT (multicast scouting
off). The .msg files it reads: omnisurf_msgs from the repository's ament
package (MSGDIR), the standard ones written out from rosbags' ROS 2 Jazzy
type store. It records every decoded message, every sample's key and
rmw_zenoh attachment, the ROS graph's liveliness tokens (a
liveliness().get("@ros2_lv/**") once data flows) and the topics the SDK's
discovery says of each topic (`ros2 topic info -v`), then creates the file
MARK (so the test knows it may close the node); it stops when the node's
token goes or after TIMEOUT s.

Usage: ros2_sub.py NAMESPACE DOMAIN PORT MSGDIR MARK [TIMEOUT]"""
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

from common import done, ready

namespace, domain, port = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
msgdir = Path(sys.argv[4]).resolve()
mark = Path(sys.argv[5])
timeout = float(sys.argv[6]) if len(sys.argv) > 6 else 60.0

# Before the SDK opens its session: listen here, connect nowhere.
os.environ["ZENOH_CONFIG_OVERRIDE"] = ";".join([
    "connect/endpoints=[]",
    f'listen/endpoints=["tcp/127.0.0.1:{port}"]',
    "scouting/multicast/enabled=false",
])

import zenoh  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402
from rosbags.typesys.base import Nodetype  # noqa: E402
from zenoh_ros2_sdk import ROS2Subscriber  # noqa: E402
from zenoh_ros2_sdk.attachment import Attachment  # noqa: E402
from zenoh_ros2_sdk.discovery import get_topic_info  # noqa: E402
from zenoh_ros2_sdk.message_registry import get_registry  # noqa: E402
from zenoh_ros2_sdk.session import ZenohSession  # noqa: E402

JAZZY = get_typestore(Stores.ROS2_JAZZY)
STANDARD = [
    "builtin_interfaces/msg/Time",
    "std_msgs/msg/Header",
    "diagnostic_msgs/msg/KeyValue",
    "diagnostic_msgs/msg/DiagnosticStatus",
    "diagnostic_msgs/msg/DiagnosticArray",
]
TOPICS = {
    "touches": "omnisurf_msgs/msg/TouchArray",
    "gestures": "omnisurf_msgs/msg/Gesture",
    "diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
}


def msg_type_text(desc):
    kind, rest = desc
    if kind == Nodetype.BASE:
        name, bound = rest
        return f"{name}<={bound}" if bound else name
    if kind == Nodetype.NAME:
        return rest
    inner, count = rest
    if kind == Nodetype.ARRAY:
        return f"{msg_type_text(inner)}[{count}]"
    return msg_type_text(inner) + (f"[<={count}]" if count else "[]")


def msg_text(typename):
    """A .msg file for `typename` from rosbags' Jazzy definitions."""
    consts, fields = JAZZY.fielddefs[typename]
    lines = [f"{typ} {name}={value}" for name, typ, value in consts]
    lines += [f"{msg_type_text(desc)} {name}" for name, desc in fields]
    return "\n".join(lines) + "\n"


msgs = Path(tempfile.mkdtemp(prefix="omnisurf-ros2-msgs-"))
(msgs / "omnisurf_msgs").symlink_to(msgdir / "omnisurf_msgs")
for t in STANDARD:
    path = msgs.joinpath(*t.split("/")).with_suffix(".msg")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(msg_text(t))
get_registry(str(msgs))


def plain(v):
    """A rosbags message as JSON-able values."""
    if hasattr(v, "__dataclass_fields__"):
        return {k: plain(getattr(v, k)) for k in v.__dataclass_fields__}
    if hasattr(v, "tolist"):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v


def topic_name(leaf):
    return f"/{leaf}" if namespace == "/" else f"{namespace}/{leaf}"


lock = threading.Lock()
received = {leaf: [] for leaf in TOPICS}
samples = []
tokens = []
first_data = threading.Event()
gone = threading.Event()


def on_message(leaf):
    def cb(msg):
        with lock:
            received[leaf].append(plain(msg))
    return cb


def on_sample(sample):
    att = sample.attachment
    entry = {"key": str(sample.key_expr), "encoding": str(sample.encoding),
             "payload_len": len(sample.payload.to_bytes())}
    if att is not None:
        raw = att.to_bytes()
        a = Attachment.from_bytes(raw)
        entry["attachment"] = {"len": len(raw), "seq": a.sequence_id,
                               "source_ns": a.timestamp_ns, "gid": a.gid.hex()}
    with lock:
        samples.append(entry)
    first_data.set()


def node_token(key):
    parts = key.split("/")
    return len(parts) == 9 and parts[5] == "NN" and parts[8] == "omnisurf"


def on_token(sample):
    key = str(sample.key_expr)
    with lock:
        tokens.append({"key": key, "kind": str(sample.kind)})
    if sample.kind == zenoh.SampleKind.DELETE and node_token(key):
        gone.set()


subs = {}
for leaf, typ in TOPICS.items():
    subs[leaf] = ROS2Subscriber(topic=topic_name(leaf), msg_type=typ,
                                callback=on_message(leaf), domain_id=domain)
session = ZenohSession.get_instance()
raw = session.session.declare_subscriber(f"{domain}/**", on_sample)
watch = session.liveliness.declare_subscriber(f"@ros2_lv/{domain}/**", on_token)

ready(port)
t0 = time.monotonic()
graph, info = [], {}
if first_data.wait(timeout):
    graph = [str(r.ok.key_expr) for r in session.liveliness.get("@ros2_lv/**", timeout=5.0)
             if r.ok is not None]
    for leaf in TOPICS:
        i = get_topic_info(topic_name(leaf), domain_id=domain, timeout=2.0, verbose=True)
        info[leaf] = None if i is None else {
            "types": i.topic_types,
            "publishers": [{"node": p.node_name, "namespace": p.node_namespace,
                            "type": p.topic_type, "type_hash": p.type_hash, "qos": p.qos}
                           for p in i.publishers],
        }
mark.write_text("graph read\n")
gone.wait(max(0.0, timeout - (time.monotonic() - t0)))
time.sleep(0.2)  # anything still in flight behind the token's end


def decoded_all():
    """Whether the SDK's subscribers (their callbacks run on threads of
    their own) have handed over as many messages as samples arrived."""
    with lock:
        return all(len(received[leaf]) >= sum(1 for x in samples if x["key"] == s.keyexpr)
                   for leaf, s in subs.items())


end = time.monotonic() + 10.0
while not decoded_all() and time.monotonic() < end:
    time.sleep(0.02)

store = session.store
shutil.rmtree(msgs, ignore_errors=True)
with lock:
    done({
        "received": received,
        "samples": samples,
        "tokens": tokens,
        "graph": graph,
        "topic_info": info,
        "subscriptions": {leaf: {"key": s.keyexpr, "type_hash": s.type_hash}
                          for leaf, s in subs.items()},
        "rosbags_hash": {typ: store.hash_rihs01(typ) for typ in TOPICS.values()},
        "rosbags_jazzy_hash": {t: JAZZY.hash_rihs01(t) for t in STANDARD},
        "own_zid": str(session.session.info.zid()),
        "timed_out": not gone.is_set(),
        "seconds": time.monotonic() - t0,
    })
os._exit(0)
