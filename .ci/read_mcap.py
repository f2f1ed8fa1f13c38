"""Decodes every message of a graspsim recording with Foxglove's own Python readers (mcap and
mcap-protobuf-support), independently of graspsim's Rust code. Exits non-zero on any failure."""

import json
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

EXPECTED = ["/camera/rgb", "/camera/depth", "/grasp/annotations", "/world", "/tf", "/pso", "/trial", "/log"]


def main(path: str) -> int:
    protobuf = DecoderFactory()
    counts: Counter = Counter()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topics = sorted(c.topic for c in summary.channels.values())
        missing = sorted(set(EXPECTED) - set(topics))
        if missing:
            print(f"{path}: channels missing: {missing}")
            return 1
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        for key in ("graspsim_version", "suite_sha256", "command_line"):
            if key not in meta.get("graspsim", {}):
                print(f"{path}: metadata lacks {key}")
                return 1
        for schema, channel, message in reader.iter_messages():
            if channel.message_encoding == "json":
                json.loads(message.data)
            else:
                decode = protobuf.decoder_for(channel.message_encoding, schema)
                if decode is None:
                    print(f"{path}: no decoder for {channel.topic} ({schema.name})")
                    return 1
                decode(message.data)
            counts[channel.topic] += 1
    empty = [t for t in EXPECTED if counts[t] == 0]
    if empty:
        print(f"{path}: no messages on {empty}")
        return 1
    total = sum(counts.values())
    print(f"{path}: {total} messages decoded by Python mcap " + ", ".join(f"{t} {counts[t]}" for t in EXPECTED))
    return 0


if __name__ == "__main__":
    sys.exit(max(main(p) for p in sys.argv[1:]))
