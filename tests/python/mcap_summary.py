"""Read an MCAP file with the Python `mcap` package (an independent reader) and print a JSON
summary: message count, per-topic counts, schema names and encodings, metadata names.

Usage: mcap_summary.py FILE
"""
import json
import sys

from mcap.reader import make_reader

topics, schemas, encodings = {}, set(), set()
messages = 0
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    for schema, channel, message in reader.iter_messages():
        messages += 1
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
        encodings.add(channel.message_encoding)
        if schema is not None:
            schemas.add((schema.name, schema.encoding))
            json.loads(message.data)  # every payload is JSON
    f.seek(0)
    metadata = sorted(m.name for m in make_reader(f).iter_metadata())
print(json.dumps({
    "messages": messages,
    "topics": topics,
    "schemas": sorted([list(s) for s in schemas]),
    "encodings": sorted(encodings),
    "metadata": metadata,
}))
