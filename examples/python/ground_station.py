#!/usr/bin/env python3
"""A minimal ground station for quadfdi's MAVLink stream, with pymavlink (PyPI `pymavlink`).

    target/release/monitor-proc run --mavlink --out runs/gcs      # sends to 127.0.0.1:14550
    python3 examples/python/ground_station.py                     # in another terminal

Listens where ground stations listen (udpin:0.0.0.0:14550 unless --listen says otherwise) and
prints what QGroundControl or MAVProxy would show of it:

    heartbeat from 1/1: quadrotor, state ACTIVE
    CRITICAL: Motor 1 failure: loss, 20 % thrust lost
    W  1.000 0.800 1.000 0.999   gamma 0.000 0.199 0.000 0.000   motor outputs unhealthy

--json prints one JSON object per message instead, each with the receive time on this host's
CLOCK_MONOTONIC (`rx_mono_ns`), the clock quadfdi's samples are stamped with, so a test can
time the link against the FDI's own stamps. Exits after --seconds, or --idle seconds after the
last message once one came (0), or 2 when nothing came at all.
"""

import argparse
import json
import os
import sys
import time

# quadfdi sends MAVLink 2; pymavlink parses it only with its v2 modules, chosen at import.
os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

MOTOR_OUTPUTS = mavutil.mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
WANTED = ["HEARTBEAT", "STATUSTEXT", "NAMED_VALUE_FLOAT", "SYS_STATUS"]


def as_record(msg, rx_ns):
    """The message's fields as JSON-ready values, with its type and receive time."""
    d = msg.to_dict()
    d["rx_mono_ns"] = rx_ns
    d["sysid"] = msg.get_srcSystem()
    d["compid"] = msg.get_srcComponent()
    return d


class Screen:
    """The human-readable view: values are gathered and printed with each SYS_STATUS."""

    def __init__(self):
        self.values = {}

    def show(self, msg):
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            state = mavutil.mavlink.enums["MAV_STATE"][msg.system_status].name
            print(f"heartbeat from {msg.get_srcSystem()}/{msg.get_srcComponent()}: "
                  f"{'quadrotor' if msg.type == mavutil.mavlink.MAV_TYPE_QUADROTOR else msg.type}, "
                  f"state {state.removeprefix('MAV_STATE_')}")
        elif kind == "STATUSTEXT":
            level = mavutil.mavlink.enums["MAV_SEVERITY"][msg.severity].name
            print(f"{level.removeprefix('MAV_SEVERITY_')}: {msg.text}")
        elif kind == "NAMED_VALUE_FLOAT":
            self.values[msg.name] = msg.value
        elif kind == "SYS_STATUS":
            w = " ".join(f"{self.values.get(f'W{m}', float('nan')):.3f}" for m in range(1, 5))
            g = " ".join(f"{self.values.get(f'gamma{m}', float('nan')):.3f}" for m in range(1, 5))
            ok = msg.onboard_control_sensors_health & MOTOR_OUTPUTS
            print(f"W  {w}   gamma {g}   motor outputs {'healthy' if ok else 'unhealthy'}")
        sys.stdout.flush()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--listen", default="udpin:0.0.0.0:14550", help="pymavlink address")
    ap.add_argument("--seconds", type=float, default=3600.0, help="stop after this long")
    ap.add_argument("--idle", type=float, default=3.0,
                    help="stop this long after the last message, once one came")
    ap.add_argument("--json", action="store_true", help="one JSON object per message")
    args = ap.parse_args()

    link = mavutil.mavlink_connection(args.listen, dialect="common")
    print(f"listening on {args.listen}", file=sys.stderr, flush=True)
    screen = Screen()
    start = time.monotonic()
    last = None
    while time.monotonic() - start < args.seconds:
        msg = link.recv_match(type=WANTED, blocking=True, timeout=0.05)
        now = time.monotonic()
        if msg is None:
            if last is not None and now - last > args.idle:
                break
            continue
        last = now
        if args.json:
            print(json.dumps(as_record(msg, time.monotonic_ns())), flush=True)
        else:
            screen.show(msg)
    return 0 if last is not None else 2


if __name__ == "__main__":
    sys.exit(main())
