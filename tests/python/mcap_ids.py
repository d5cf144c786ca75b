"""Read an MCAP file with the Python `mcap` package (an independent reader), checking every
chunk's CRC, and print the envelope message ids of the messages on each kind's channels:
{"by_kind": {"complaint": {"messages": N, "unique": U}, ...}, "ids": {"complaint": [...]}}.

Usage: mcap_ids.py FILE...
"""
import json
import sys

from mcap.reader import make_reader

ids = {}
for path in sys.argv[1:]:
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f, validate_crcs=True).iter_messages():
            kind = channel.topic.rsplit("/", 1)[-1]
            try:
                envelope = json.loads(message.data).get("envelope") or {}
            except ValueError:
                continue
            if "message_id" in envelope:
                ids.setdefault(kind, []).append(envelope["message_id"])
print(json.dumps({
    "by_kind": {k: {"messages": len(v), "unique": len(set(v))} for k, v in ids.items()},
    "ids": ids,
}))
