"""python-osc receives omnisurf's TUIO 1.1 bundles on 127.0.0.1 (a free port
it picks and announces) and groups /tuio/2Dcur messages by frame.
Usage: tuio_recv.py LAST_FSEQ"""
import sys
import time

from pythonosc.dispatcher import Dispatcher
from pythonosc.osc_server import BlockingOSCUDPServer

from common import done, ready

last = int(sys.argv[1])
frames = []
cur = {"alive": None, "set": [], "source": None}


def on_cur(address, *args):
    global cur
    cmd = args[0]
    if cmd == "source":
        cur["source"] = args[1]
    elif cmd == "alive":
        cur["alive"] = list(args[1:])
    elif cmd == "set":
        cur["set"].append(list(args[1:]))
    elif cmd == "fseq":
        cur["fseq"] = args[1]
        frames.append(cur)
        cur = {"alive": None, "set": [], "source": None}


d = Dispatcher()
d.map("/tuio/2Dcur", on_cur)
server = BlockingOSCUDPServer(("127.0.0.1", 0), d)
server.timeout = 0.2
ready(server.server_address[1])
deadline = time.monotonic() + 30
while time.monotonic() < deadline and not (frames and frames[-1]["fseq"] >= last):
    server.handle_request()
done(frames)
