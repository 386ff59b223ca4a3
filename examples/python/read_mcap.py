#!/usr/bin/env python3
"""Read a run's run.mcap with the MCAP project's own Python reader (PyPI `mcap`).

    python3 examples/python/read_mcap.py runs/default/run.mcap

Prints one JSON object: messages per topic (counted while reading, and as the file's own
statistics say), each topic's schema name, schema encoding, message encoding and schema
properties, every declaration message (time, motor, event, kind, gamma, text), every flight-mode
change, the number of messages whose keys are not all properties of their schema, and the number
of messages read out of log-time order. docs/MCAP.md describes the topics.
"""

import argparse
import json
import sys

from mcap.reader import make_reader


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("file", help="run.mcap")
    a = p.parse_args()
    counts: dict[str, int] = {}
    schemas: dict[str, dict] = {}
    properties: dict[str, set] = {}
    declarations = []
    modes = []
    unknown_keys = 0
    out_of_order = 0
    last_time = -1
    with open(a.file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if topic not in schemas:
                props = json.loads(schema.data)["properties"]
                properties[topic] = set(props)
                schemas[topic] = {
                    "schema": schema.name,
                    "schema_encoding": schema.encoding,
                    "message_encoding": channel.message_encoding,
                    "properties": sorted(props),
                }
            if message.log_time < last_time:
                out_of_order += 1
            last_time = message.log_time
            m = json.loads(message.data)
            if not set(m) <= properties[topic]:
                unknown_keys += 1
            if topic == "/fdi/declarations":
                declarations.append(
                    {
                        "log_time_ns": message.log_time,
                        "t_s": m["t_s"],
                        "motor": m["motor"],
                        "event": m["event"],
                        "kind": m["kind"],
                        "gamma": m["gamma"],
                        "message": m["message"],
                        "level": m["level"],
                    }
                )
            elif topic == "/flight/mode":
                modes.append({"t_s": m["t_s"], "mode": m["kind"]})
    stats = {}
    if summary is not None and summary.statistics is not None:
        for cid, n in summary.statistics.channel_message_counts.items():
            stats[summary.channels[cid].topic] = n
    json.dump(
        {
            "counts": counts,
            "statistics": stats,
            "schemas": schemas,
            "declarations": declarations,
            "modes": modes,
            "unknown_keys": unknown_keys,
            "out_of_order": out_of_order,
        },
        sys.stdout,
    )
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
