#!/usr/bin/env python3
"""Follow a quadfdi run live, as Foxglove does: the Foxglove WebSocket protocol
(`foxglove.websocket.v1`) spoken with PyPI `websockets` (15 or newer) and nothing from quadfdi.

    monitor-proc run --mode realtime --foxglove            # serves ws://127.0.0.1:8765
    python3 examples/python/foxglove_viewer.py --url ws://127.0.0.1:8765 --json

It connects (retrying for --wait seconds, so it may start before the run), reads the server's
`serverInfo` and `advertise`, subscribes to the --topic channels (default /health and
/fdi/declarations) and decodes every binary Message Data frame (opcode 0x01, subscription id
u32 LE, timestamp ns u64 LE, JSON payload). It prints one line per declaration:

    t = 3.016 s  Motor 2 declared: loss, 19 % thrust lost

and, with --json, one JSON object per line instead: every `foxglove.Log` declaration with its
receive time on this host's CLOCK_MONOTONIC (`rx_mono_ns`), the first health sample whose
fault_mask is set (`first_declared_health`), and at the end a `summary` (server name,
channels advertised, messages per topic, first and last health tick, time messages).

Exits 0 when the server closed the connection after data arrived, 2 when it never connected
within --wait seconds, 3 when the server spoke another protocol.
"""

import argparse
import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

SUBPROTOCOL = "foxglove.websocket.v1"
MESSAGE_DATA = 0x01
TIME = 0x02


def open_connection(url, wait_s):
    """Connect, retrying until `wait_s` passed (the run may not be serving yet)."""
    until = time.monotonic() + wait_s
    while True:
        try:
            return connect(url, subprotocols=[SUBPROTOCOL], open_timeout=2, max_size=None)
        except (OSError, TimeoutError):
            if time.monotonic() > until:
                return None
            time.sleep(0.05)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--url", default="ws://127.0.0.1:8765")
    ap.add_argument("--topic", action="append", help="a topic to subscribe to (repeatable)")
    ap.add_argument("--wait", type=float, default=10.0, help="seconds to keep trying to connect")
    ap.add_argument("--seconds", type=float, default=120.0, help="give up after this long")
    ap.add_argument("--json", action="store_true", help="JSON lines instead of text")
    a = ap.parse_args()
    topics = a.topic or ["/health", "/fdi/declarations"]

    ws = open_connection(a.url, a.wait)
    if ws is None:
        print(f"no server at {a.url} within {a.wait} s", file=sys.stderr)
        return 2
    if ws.subprotocol != SUBPROTOCOL:
        print(f"the server chose subprotocol {ws.subprotocol!r}", file=sys.stderr)
        return 3
    print(f"connected to {a.url}", file=sys.stderr, flush=True)

    info, channels, subs = None, {}, {}
    counts = {t: 0 for t in topics}
    first_tick = last_tick = first_declared = None
    times = 0
    deadline = time.monotonic() + a.seconds
    try:
        while time.monotonic() < deadline:
            try:
                raw = ws.recv(timeout=1.0)
            except TimeoutError:
                continue
            rx = time.monotonic_ns()
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg["op"] == "serverInfo":
                    info = msg
                elif msg["op"] == "advertise":
                    for c in msg["channels"]:
                        channels[c["id"]] = c
                    wanted = [c for c in msg["channels"] if c["topic"] in topics]
                    for c in wanted:
                        subs[len(subs)] = c["topic"]
                    ws.send(json.dumps({
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": i, "channelId": c["id"]}
                            for i, c in zip(range(len(subs) - len(wanted), len(subs)), wanted)
                        ],
                    }))
                elif msg["op"] == "status":
                    print(f"server status {msg['level']}: {msg['message']}", file=sys.stderr)
                continue
            op = raw[0]
            if op == TIME:
                times += 1
                continue
            if op != MESSAGE_DATA:
                continue
            sub, log_ns = struct.unpack_from("<IQ", raw, 1)
            topic = subs.get(sub)
            if topic is None:
                continue
            counts[topic] += 1
            body = json.loads(raw[13:])
            if topic == "/health":
                first_tick = body["tick"] if first_tick is None else first_tick
                last_tick = body["tick"]
                if first_declared is None and body["fault_mask"]:
                    first_declared = body
                    if a.json:
                        print(json.dumps({"first_declared_health": body, "rx_mono_ns": rx}))
            elif topic == "/fdi/declarations":
                if a.json:
                    print(json.dumps({"declaration": body, "log_ns": log_ns, "rx_mono_ns": rx}))
                else:
                    print(f"t = {body['t_s']:.3f} s  {body['message']}")
            sys.stdout.flush()
    except ConnectionClosed:
        pass
    summary = {
        "server": info["name"] if info else None,
        "metadata": info.get("metadata") if info else None,
        "capabilities": info.get("capabilities") if info else None,
        "channels": sorted(c["topic"] for c in channels.values()),
        "messages": counts,
        "first_health_tick": first_tick,
        "last_health_tick": last_tick,
        "time_messages": times,
    }
    if a.json:
        print(json.dumps({"summary": summary}))
    else:
        print(f"{sum(counts.values())} messages {counts}, health ticks {first_tick}..{last_tick}")
    return 0 if sum(counts.values()) > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
