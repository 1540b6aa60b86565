#!/usr/bin/env python3
"""Reads an engram session with independent readers and compares it with what was published.

    check_session.py SESSION.mcap EXPECTED.json

EXPECTED.json (written by the Rust test that recorded the session):
    {"messages": [{"topic": "/sensors", "log_time": 12345, "msg": {...}}, ...],
     "metadata": {"engram": {"pipeline": ..., ...}}}
where "msg" holds the fields by their ROS 2 names (stamp as {"sec", "nanosec"}).

Three readers, each must decode every message and agree with EXPECTED exactly (float32 fields
compared after rounding the expected value to float32):
  1. the `mcap` package's reader with `mcap-ros2-support`'s decoder (schemas from the file);
  2. `rosbags`' own MCAP storage reader with its typesys, our msg definitions registered from
     the file's schemas;
  3. `rosbags`' AnyReader on a rosbag2 directory (metadata.yaml + the file), as ROS 2 tools see it.

Setup (once):  python3 -m venv .venv && .venv/bin/pip install mcap mcap-ros2-support rosbags
Exit status 0 when every reader agrees; otherwise the first differences are printed.
"""

import json
import math
import os
import shutil
import struct
import sys
import tempfile
from pathlib import Path


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def to_plain(obj):
    """A decoded ROS message (any reader's classes) as plain dicts, lists and numbers."""
    if isinstance(obj, (bool, int, float, str)) or obj is None:
        return obj
    if isinstance(obj, (list, tuple)):
        return [to_plain(x) for x in obj]
    if hasattr(obj, "tolist"):  # numpy arrays (rosbags)
        return to_plain(obj.tolist())
    if hasattr(obj, "__dataclass_fields__"):
        # Upper-case names are the definition's constants, not fields.
        return {k: to_plain(getattr(obj, k)) for k in obj.__dataclass_fields__ if k != "__msgtype__" and not k.isupper()}
    slots = getattr(obj, "__slots__", None)
    if slots:
        return {k: to_plain(getattr(obj, k)) for k in slots}
    raise TypeError(f"cannot convert {type(obj)!r}")


def same(expected, got, path, diffs):
    if isinstance(expected, dict):
        if not isinstance(got, dict):
            diffs.append(f"{path}: expected an object, got {got!r}")
            return
        for k, v in expected.items():
            if k not in got:
                diffs.append(f"{path}.{k}: missing")
            else:
                same(v, got[k], f"{path}.{k}", diffs)
        for k in got:
            if k not in expected:
                diffs.append(f"{path}.{k}: not expected (value {got[k]!r})")
    elif isinstance(expected, list):
        if not isinstance(got, list) or len(got) != len(expected):
            diffs.append(f"{path}: expected {len(expected)} items, got {got!r}")
            return
        for i, (a, b) in enumerate(zip(expected, got)):
            same(a, b, f"{path}[{i}]", diffs)
    elif isinstance(expected, bool) or isinstance(got, bool):
        if bool(expected) != bool(got) or type(got) not in (bool, int):
            diffs.append(f"{path}: expected {expected!r}, got {got!r}")
    elif isinstance(expected, float) or isinstance(got, float):
        if not (expected == got or f32(expected) == got or (math.isnan(expected) and math.isnan(got))):
            diffs.append(f"{path}: expected {expected!r}, got {got!r}")
    elif expected != got:
        diffs.append(f"{path}: expected {expected!r}, got {got!r}")


def compare(reader_name, expected, got):
    """got: list of (topic, log_time, plain msg) in file order."""
    diffs = []
    if len(got) != len(expected):
        diffs.append(f"expected {len(expected)} messages, read {len(got)}")
    counts_e, counts_g = {}, {}
    for e in expected:
        counts_e[e["topic"]] = counts_e.get(e["topic"], 0) + 1
    for t, _, _ in got:
        counts_g[t] = counts_g.get(t, 0) + 1
    if counts_e != counts_g:
        diffs.append(f"counts per topic: expected {counts_e}, got {counts_g}")
    # Readers may order messages of equal log time differently; compare per topic, in order.
    by_topic_e, by_topic_g = {}, {}
    for e in expected:
        by_topic_e.setdefault(e["topic"], []).append((e["log_time"], e["msg"]))
    for t, lt, m in got:
        by_topic_g.setdefault(t, []).append((lt, m))
    for topic, items in by_topic_e.items():
        for i, ((lt_e, m_e), (lt_g, m_g)) in enumerate(zip(items, by_topic_g.get(topic, []))):
            if lt_e != lt_g:
                diffs.append(f"{topic}[{i}].log_time: expected {lt_e}, got {lt_g}")
            same(m_e, m_g, f"{topic}[{i}]", diffs)
            if len(diffs) > 20:
                break
    if diffs:
        print(f"{reader_name}: {len(diffs)} differences:")
        for d in diffs[:20]:
            print("   ", d)
        return False
    print(f"{reader_name}: {len(got)} messages on {len(counts_g)} topics, all equal to what was published")
    return True


def read_with_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, metadata = [], {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out.append((channel.topic, message.log_time, to_plain(decoded)))
        for record in reader.iter_metadata():
            metadata[record.name] = dict(record.metadata)
    return out, metadata


def register_types(typestore, schemas):
    from rosbags.typesys import get_types_from_msg

    types = {}
    for name, text in schemas.items():
        types.update(get_types_from_msg(text, name))
    typestore.register(types)


def read_with_rosbags_storage(path):
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.typesys import Stores, get_typestore

    reader = McapReader(Path(path))
    reader.open()
    try:
        schemas = {c.msgtype: c.msgdef.data for c in reader.connections}
        typestore = get_typestore(Stores.EMPTY)
        register_types(typestore, schemas)
        out = []
        for conn, timestamp, data in reader.messages(reader.connections):
            msg = typestore.deserialize_cdr(data, conn.msgtype)
            out.append((conn.topic, timestamp, to_plain(msg)))
    finally:
        reader.close()
    # This reader merges chunks by time; put equal-time messages back in file order per topic.
    return out


def read_with_anyreader(path, expected_counts):
    """AnyReader on a rosbag2 directory: metadata.yaml beside a copy of the file."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2.storage_mcap import McapReader
    from rosbags.typesys import Stores, get_typestore

    with tempfile.TemporaryDirectory() as d:
        bag = Path(d) / "bag"
        bag.mkdir()
        shutil.copy(path, bag / "session.mcap")
        probe = McapReader(bag / "session.mcap")
        probe.open()
        conns = list(probe.connections)
        start, end = probe.metadata.start_time, probe.metadata.end_time
        probe.close()
        counts = {}
        for c in conns:
            counts[c.topic] = expected_counts.get(c.topic, 0)
        topics = "\n".join(
            f"    - topic_metadata:\n        name: {c.topic}\n        type: {c.msgtype}\n"
            f"        serialization_format: cdr\n        offered_qos_profiles: ''\n"
            f"      message_count: {counts[c.topic]}"
            for c in conns
        )
        total = sum(counts.values())
        (bag / "metadata.yaml").write_text(
            "rosbag2_bagfile_information:\n"
            "  version: 5\n"
            "  storage_identifier: mcap\n"
            "  relative_file_paths:\n    - session.mcap\n"
            f"  duration:\n    nanoseconds: {max(end - start - 1, 0)}\n"
            f"  starting_time:\n    nanoseconds_since_epoch: {start}\n"
            f"  message_count: {total}\n"
            f"  topics_with_message_count:\n{topics}\n"
            "  compression_format: ''\n  compression_mode: ''\n"
            "  files:\n    - path: session.mcap\n"
            f"      starting_time:\n        nanoseconds_since_epoch: {start}\n"
            f"      duration:\n        nanoseconds: {max(end - start - 1, 0)}\n"
            f"      message_count: {total}\n"
        )
        out = []
        with AnyReader([bag], default_typestore=get_typestore(Stores.EMPTY)) as reader:
            for conn, timestamp, data in reader.messages(connections=reader.connections):
                out.append((conn.topic, timestamp, to_plain(reader.deserialize(data, conn.msgtype))))
        return out


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    path, expected_path = sys.argv[1], sys.argv[2]
    expected = json.loads(Path(expected_path).read_text())
    msgs = expected["messages"]
    ok = True

    got, metadata = read_with_mcap(path)
    ok &= compare("mcap + mcap-ros2-support", msgs, got)
    for name, want in expected.get("metadata", {}).items():
        have = metadata.get(name)
        for k, v in want.items():
            if have is None or have.get(k) != v:
                print(f"metadata {name}.{k}: expected {v!r}, got {None if have is None else have.get(k)!r}")
                ok = False

    ok &= compare("rosbags (McapReader + typesys)", msgs, read_with_rosbags_storage(path))

    counts = {}
    for m in msgs:
        counts[m["topic"]] = counts.get(m["topic"], 0) + 1
    ok &= compare("rosbags (AnyReader, rosbag2 directory)", msgs, read_with_anyreader(path, counts))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
