#!/usr/bin/env python3
"""Play a quadfdi flight log (docs/LOG.md) as an autopilot's MAVLink stream, with pymavlink
(PyPI `pymavlink`): what a companion-computer FDI (`fdi-proc --mavlink`) listens to.

    fdi-proc --mavlink udpin:127.0.0.1:14540 --domain demo &
    python3 examples/python/autopilot_player.py runs/fl/flight.csv --to udpout:127.0.0.1:14540

Per log row, in this order (the FDI steps on HIGHRES_IMU with the newest of the others):

- ATTITUDE: roll, pitch, yaw and the body rates;
- LOCAL_POSITION_NED: position and velocity;
- ACTUATOR_OUTPUT_STATUS: each motor's command as an output, `output_min + command /
  command_max · (output_max − output_min)` (PWM 1000–2000 µs for throttle 0–100 by default,
  the vehicle file's `[mavlink]` defaults); a stopped motor (the log's motor_stop bit), and
  every motor while the log says `disarmed`, at `output_min − 100`, an autopilot's disarmed
  value. Rows before the first command send no outputs;
- HIGHRES_IMU: gyro and accelerometer, `time_usec` the row's time.

MAVLink carries these as float32, so the FDI sees the log rounded to float32. Rows are paced at
the log's own times (--speed 2 plays twice as fast). Prints one JSON line at the end: rows and
messages sent, and the wall time taken.
"""

import argparse
import csv
import json
import os
import sys
import time

os.environ.setdefault("MAVLINK20", "1")  # ACTUATOR_OUTPUT_STATUS (id 375) needs MAVLink 2
from pymavlink import mavutil  # noqa: E402

HIGHRES_GYRO_ACC = 0x3F  # fields_updated: x/y/z acceleration and x/y/z gyro


def num(row, key, default=0.0):
    v = row.get(key, "")
    return float(v) if v not in ("", None) else default


def outputs(row, a):
    """The row's motor outputs (32, the unused ones 0), or None before the first command."""
    cmds = [row.get(f"cmd_{m}", "") for m in range(1, 5)]
    if any(c in ("", None) for c in cmds):
        return None
    stopped = int(num(row, "motor_stop", 0))
    disarmed = row.get("mode", "") == "disarmed"
    out = [0.0] * 32
    for m, c in enumerate(cmds):
        if disarmed or stopped & (1 << m):
            out[m] = a.output_min - 100.0
        else:
            out[m] = a.output_min + float(c) / a.command_max * (a.output_max - a.output_min)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log", help="flight.csv (docs/LOG.md)")
    ap.add_argument("--to", default="udpout:127.0.0.1:14540", help="where the FDI listens")
    ap.add_argument("--speed", type=float, default=1.0, help="times real time")
    ap.add_argument("--output-min", type=float, default=1000.0)
    ap.add_argument("--output-max", type=float, default=2000.0)
    ap.add_argument("--command-max", type=float, default=100.0,
                    help="the vehicle's largest command (100: thesis throttle)")
    a = ap.parse_args()

    link = mavutil.mavlink_connection(a.to, source_system=1, source_component=1)
    with open(a.log, newline="") as f:
        rows = csv.DictReader(line for line in f if not line.startswith("#"))
        t_wall0 = time.monotonic()
        t_log0 = None
        n = sent = 0
        for row in rows:
            t = num(row, "t_s")
            t_log0 = t if t_log0 is None else t_log0
            due = t_wall0 + (t - t_log0) / a.speed
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            t_us = int(round(t * 1e6))
            t_ms = int(round(t * 1e3))
            p, q, r = (num(row, k) for k in ("gyro_p_radps", "gyro_q_radps", "gyro_r_radps"))
            link.mav.attitude_send(t_ms, num(row, "roll_rad"), num(row, "pitch_rad"),
                                   num(row, "yaw_rad"), p, q, r)
            link.mav.local_position_ned_send(
                t_ms, num(row, "pos_n_m"), num(row, "pos_e_m"), num(row, "pos_d_m"),
                num(row, "vel_n_mps"), num(row, "vel_e_mps"), num(row, "vel_d_mps"))
            sent += 2
            out = outputs(row, a)
            if out is not None:
                link.mav.actuator_output_status_send(t_us, 0b1111, out)
                sent += 1
            link.mav.highres_imu_send(
                t_us, num(row, "acc_x_mps2"), num(row, "acc_y_mps2"), num(row, "acc_z_mps2"),
                p, q, r, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, HIGHRES_GYRO_ACC)
            sent += 1
            n += 1
    print(json.dumps({"rows": n, "messages": sent, "wall_s": time.monotonic() - t_wall0}))
    return 0 if n else 1


if __name__ == "__main__":
    sys.exit(main())
