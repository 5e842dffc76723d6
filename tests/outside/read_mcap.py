"""Outside check of a recording with the PyPI `mcap` readers: decodes every protobuf
message with `mcap-protobuf-support` and every JSON message with `json`, and prints counts
per topic as JSON. Exits non-zero on any failure."""
import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

path = sys.argv[1]
counts = {}
robots_in_markers = set()
with open(path, "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    summary = reader.get_summary()
    for schema, channel, message in reader.iter_messages():
        if channel.message_encoding == "protobuf":
            decoded = DecoderFactory().decoder_for(channel.message_encoding, schema)(message.data)
            if channel.topic == "/robots/markers":
                robots_in_markers.add(len(decoded.entities))
        elif channel.message_encoding == "json":
            json.loads(message.data)
        else:
            raise SystemExit(f"unexpected encoding {channel.message_encoding}")
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
    attachments = [a.name for a in reader.iter_attachments()]
    metadata = [m.name for m in reader.iter_metadata()]
print(json.dumps({
    "counts": counts,
    "chunks": len(summary.chunk_indexes),
    "marker_entities": sorted(robots_in_markers),
    "attachments": attachments,
    "metadata": metadata,
}))
