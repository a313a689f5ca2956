"""Follow Flyalong's live stream from your own program, with nothing but zenoh and json.

    python examples/subscribe.py [MISSION_ID] [--count N]

It connects as a Zenoh peer to the port `flyalong up` listens on (7447 on this machine; set
FLYALONG_ZENOH_CONNECT=tcp/host:port for another), subscribes to every mission's events and
states, and prints them. Payloads are JSON; their schemas are in docs/schemas/. A state payload
holds one or more states (a block of the stream), one JSON document per line.
"""

import argparse
import json
import os
import queue
import time

import zenoh

ap = argparse.ArgumentParser()
ap.add_argument("mission", nargs="?", default="*")
ap.add_argument("--count", type=int, default=0, help="stop after this many states (0: never)")
ap.add_argument("--timeout", type=float, default=0.0, help="stop after this many seconds (0: never)")
args = ap.parse_args()

conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
endpoint = os.environ.get("FLYALONG_ZENOH_CONNECT", "tcp/127.0.0.1:7447")
conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
prefix = os.environ.get("FLYALONG_PREFIX", "flyalong")

# Zenoh calls the callback on its own thread and forbids calling Zenoh from it: hand over.
inbox: queue.Queue = queue.Queue()
states = 0
with zenoh.open(conf) as session:
    key = f"{prefix}/missions/{args.mission}/**"
    session.declare_subscriber(key, lambda s: inbox.put((str(s.key_expr), s.payload.to_bytes())))
    print(f"subscribed to {key} via {endpoint}", flush=True)
    deadline = time.monotonic() + args.timeout if args.timeout else None
    while deadline is None or time.monotonic() < deadline:
        try:
            key_expr, payload = inbox.get(timeout=0.2)
        except queue.Empty:
            continue
        topic = key_expr.rsplit("/", 1)[-1]
        if topic == "state":  # one or more states, one JSON document per line
            for line in payload.split(b"\n"):
                msg = json.loads(line)
                states += 1
                p = msg["ee"]["position"]
                print(f"state {msg['mission_id']} t={msg['t']:.2f} probe=({p[0]:.3f}, {p[1]:.3f}, "
                      f"{p[2]:.3f}) base_q={msg['base']['quaternion']}", flush=True)
                if args.count and states >= args.count:
                    break
            if args.count and states >= args.count:
                break
            continue
        msg = json.loads(payload)
        if topic == "events":
            print(f"event {msg['mission_id']} {msg['kind']} {msg.get('reason') or ''} "
                  f"{msg.get('detail', '')}", flush=True)
