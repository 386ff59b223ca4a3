#!/usr/bin/env python3
"""Read quadfdi's live HealthSamples with iceoryx2's own Python binding (PyPI `iceoryx2` 0.10).

    python3 examples/python/health_monitor.py --domain run1234

The layout below is docs/LAYOUT.md's `quadfdi::HealthSample` (layout version 3, 216 bytes,
little-endian, 8-byte aligned); iceoryx2 refuses to connect when the type name, size or
alignment differ from the Rust publisher's, so a stale copy of this file fails loudly instead
of reading garbage.

Prints one line per fault declaration (the rising edge of a `fault_mask` bit):

    detected motor 1 at t = 20.016 s (tick 20016), gamma 0.198
    motor 3 classified stuck at t = 20.313 s


and at the end one summary line (samples, sequence gaps, rejected layout versions, the first
and last tick read). The stream keeps no history: a reader that subscribes after the run's first
tick starts from live data, so its first tick may be above 0. Exits 0
once samples stopped arriving for --idle-exit seconds after the first one, 2 when the service
never appeared within --wait seconds.
"""

import argparse
import ctypes
import sys
import time

import iceoryx2 as iox2

LAYOUT_VERSION = 3
TICK_S = 1e-3
NO_TICK = 2**64 - 1
KINDS = ("loss", "total", "stuck", "intermittent")  # HealthSample.kind, 2 bits per motor


class HealthSample(ctypes.Structure):
    """quadfdi::HealthSample, field for field (docs/LAYOUT.md)."""

    _fields_ = [
        ("tick", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("sensor_stamp_ns", ctypes.c_uint64),
        ("cmd_tick", ctypes.c_uint64),
        ("layout_version", ctypes.c_uint32),
        ("fault_mask", ctypes.c_uint8),
        ("isolated_motor", ctypes.c_uint8),
        ("phase", ctypes.c_uint8),
        ("kind", ctypes.c_uint8),
        ("residual_rad", ctypes.c_double * 3),
        ("residual_radps", ctypes.c_double * 3),
        ("threshold_rad", ctypes.c_double * 3),
        ("threshold_radps", ctypes.c_double * 3),
        ("health_w", ctypes.c_double * 4),
        ("health_delta", ctypes.c_double),
        ("gamma", ctypes.c_double * 4),
        ("rejected", ctypes.c_uint32),
        ("stuck_rpm", ctypes.c_float),
    ]

    @staticmethod
    def type_name() -> str:
        """The name the Rust side gives the type (#[type_name])."""
        return "quadfdi::HealthSample"


assert ctypes.sizeof(HealthSample) == 216, ctypes.sizeof(HealthSample)


def open_health(node, domain: str, wait_s: float):
    """Open quadfdi/<domain>/health, retrying until the run has created it."""
    name = iox2.ServiceName.new(f"quadfdi/{domain}/health")
    deadline = time.monotonic() + wait_s
    while True:
        try:
            return node.service_builder(name).publish_subscribe(HealthSample).open()
        except iox2.PublishSubscribeOpenError:
            if time.monotonic() > deadline:
                return None
            time.sleep(0.02)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--domain", required=True, help="the run's --domain")
    ap.add_argument("--wait", type=float, default=30.0, help="seconds to wait for the service")
    ap.add_argument("--idle-exit", type=float, default=1.5,
                    help="exit after this many seconds without a sample")
    args = ap.parse_args()

    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    service = open_health(node, args.domain, args.wait)
    if service is None:
        print(f"quadfdi/{args.domain}/health did not appear within {args.wait} s", file=sys.stderr)
        return 2
    subscriber = service.subscriber_builder().buffer_size(256).create()
    print(f"subscribed to quadfdi/{args.domain}/health", flush=True)

    received = gaps = wrong_layout = 0
    first_tick = last_tick = None
    mask = 0
    kinds = 0
    last_rx = None
    while True:
        got = False
        while True:
            sample = subscriber.receive()
            if sample is None:
                break
            got = True
            h = sample.payload().contents
            if h.layout_version != LAYOUT_VERSION:
                wrong_layout += 1
                continue
            received += 1
            if last_tick is not None and h.tick > last_tick + 1:
                gaps += h.tick - last_tick - 1
            if first_tick is None:
                first_tick = h.tick
            last_tick = h.tick
            rising = h.fault_mask & ~mask
            mask = h.fault_mask
            for m in range(4):
                if rising & (1 << m):
                    print(
                        f"detected motor {m + 1} at t = {h.tick * TICK_S:.3f} s "
                        f"(tick {h.tick}), gamma {h.gamma[m]:.3f}",
                        flush=True,
                    )
                kind = (h.kind >> (2 * m)) & 3
                if mask & (1 << m) and kind != (kinds >> (2 * m)) & 3:
                    print(
                        f"motor {m + 1} classified {KINDS[kind]} at t = {h.tick * TICK_S:.3f} s",
                        flush=True,
                    )
            kinds = h.kind
        now = time.monotonic()
        if got:
            last_rx = now
        elif last_rx is not None and now - last_rx > args.idle_exit:
            break
        try:
            node.wait(iox2.Duration.from_millis(1))
        except iox2.NodeWaitFailure:  # Ctrl-C
            break
    print(
        f"samples {received}, missing ticks {gaps}, wrong layout {wrong_layout}, "
        f"ticks {first_tick}..{last_tick}",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
