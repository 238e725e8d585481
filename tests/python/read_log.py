"""Reads a pgslam MCAP log with the `mcap` package (not pgslam's code) and checks every message.

Each message is decoded as JSON and validated against its channel's JSON schema; base64 byte
fields are decoded and checked against what they claim (PNG size, raw image step x height,
point stride). Prints a JSON object: message count per topic, and the schema of each topic.
Exits non-zero on the first message that does not decode or validate.

With `--prefix F` it reads only the first fraction F of the file, linearly (as a log of a run
still going is read), and prints the message count per topic it got before the cut.

usage: python3 read_log.py LOG.mcap [--prefix F]
"""
import base64
import io
import json
import struct
import sys

import jsonschema
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.exceptions import EndOfFile
from mcap.stream_reader import StreamReader


def png_size(data):
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    return struct.unpack(">II", data[16:24])


def check(schema_name, msg):
    if schema_name == "foxglove.CompressedImage":
        assert msg["format"] == "png", msg["format"]
        w, h = png_size(base64.b64decode(msg["data"]))
        assert w > 0 and h > 0
    elif schema_name == "foxglove.RawImage":
        data = base64.b64decode(msg["data"])
        assert len(data) == msg["step"] * msg["height"], (len(data), msg["step"], msg["height"])
        per_pixel = {"16UC1": 2, "mono8": 1}[msg["encoding"]]
        assert msg["step"] == per_pixel * msg["width"]
    elif schema_name == "foxglove.PointCloud":
        data = base64.b64decode(msg["data"])
        assert len(data) % msg["point_stride"] == 0
        names = {f["name"] for f in msg["fields"]}
        assert {"x", "y", "z"} <= names
    elif schema_name == "foxglove.FrameTransform":
        q = msg["rotation"]
        norm = (q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2) ** 0.5
        assert abs(norm - 1.0) < 1e-6, norm


def main(path):
    counts, schemas, validators = {}, {}, {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            assert channel.message_encoding == "json", channel.message_encoding
            assert schema.encoding == "jsonschema", schema.encoding
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            msg = json.loads(message.data)
            validators[schema.id].validate(msg)
            check(schema.name, msg)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            schemas[channel.topic] = schema.name
    print(json.dumps({"messages": counts, "schemas": schemas}, sort_keys=True))


def prefix(path, fraction):
    data = open(path, "rb").read()
    cut = io.BytesIO(data[: int(len(data) * fraction)])
    topics, counts = {}, {}
    try:
        for record in StreamReader(cut, emit_chunks=False).records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                json.loads(record.data)
                topic = topics[record.channel_id]
                counts[topic] = counts.get(topic, 0) + 1
    except EndOfFile:
        pass
    print(json.dumps({"messages": counts}, sort_keys=True))


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[2] == "--prefix":
        prefix(sys.argv[1], float(sys.argv[3]))
    else:
        main(sys.argv[1])
