#!/usr/bin/env python3
"""A Foxglove WebSocket client (`foxglove.websocket.v1`) that knows nothing of engram.

    foxglove_client.py ws://127.0.0.1:PORT [--messages N] [--timeout S]

Connects offering the subprotocol, reads `serverInfo` and `advertise`, subscribes to every
advertised channel, and decodes the live binary `messageData` frames with `mcap-ros2-support`'s
CDR decoder, built from the schema text of each advertisement. Checks: every channel is `cdr`
with a `ros2msg` schema; N `/sensors` and N `/odometry` messages arrive, decode, carry the
frame's stamp, have strictly increasing `seq` and sane values (5 sensor values in [0, 1],
finite odometry); after unsubscribing `/sensors`, no more of it comes while `/odometry` goes
on. Prints one JSON object with what it saw; exits 1 with a message on the first failure.
Used by `tests/view.rs` (when ENGRAM_PYTHON names a venv with `websockets`, `mcap`,
`mcap-ros2-support`).
"""

import argparse
import asyncio
import json
import math
import struct
import sys
import time

import websockets
from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

SUBPROTOCOL = "foxglove.websocket.v1"


def fail(msg):
    print(f"foxglove_client: {msg}", file=sys.stderr)
    sys.exit(1)


async def recv_json(ws, op, timeout):
    while True:
        msg = await asyncio.wait_for(ws.recv(), timeout)
        if isinstance(msg, bytes):
            fail(f"binary message before `{op}`")
        v = json.loads(msg)
        if v.get("op") == op:
            return v
        if v.get("op") != "status":
            fail(f"expected `{op}`, got {v.get('op')!r}")


def parse_frame(frame):
    if len(frame) < 13 or frame[0] != 0x01:
        fail(f"not a messageData frame: {frame[:16]!r}")
    sub, stamp = struct.unpack_from("<IQ", frame, 1)
    return sub, stamp, frame[13:]


async def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("url")
    ap.add_argument("--messages", type=int, default=20)
    ap.add_argument("--timeout", type=float, default=30.0)
    args = ap.parse_args()

    async with websockets.connect(args.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        if ws.subprotocol != SUBPROTOCOL:
            fail(f"server selected subprotocol {ws.subprotocol!r}")
        info = await recv_json(ws, "serverInfo", args.timeout)
        adv = await recv_json(ws, "advertise", args.timeout)
        channels = {c["id"]: c for c in adv["channels"]}
        factory = DecoderFactory()
        decoders = {}
        for cid, c in channels.items():
            if c["encoding"] != "cdr" or c.get("schemaEncoding") != "ros2msg":
                fail(f"channel {c['topic']}: encoding {c['encoding']}, {c.get('schemaEncoding')}")
            schema = Schema(id=cid, name=c["schemaName"], encoding="ros2msg",
                            data=c["schema"].encode())
            decoders[cid] = factory.decoder_for("cdr", schema)
            if decoders[cid] is None:
                fail(f"no decoder for {c['schemaName']}")
        by_topic = {c["topic"]: cid for cid, c in channels.items()}
        for topic in ["/sensors", "/odometry", "/events", "/motor", "/episode", "/actions",
                      "/scene/maze", "/tf", "/scene/robot", "/scene/status"]:
            if topic not in by_topic:
                fail(f"{topic} not advertised: {sorted(by_topic)}")
        # Subscription ids chosen by us (100 + channel id), to check the server uses ours.
        await ws.send(json.dumps({
            "op": "subscribe",
            "subscriptions": [{"id": 100 + cid, "channelId": cid} for cid in channels],
        }))
        counts = {t: 0 for t in by_topic}
        last_seq = {}
        first = {}
        deadline = time.monotonic() + args.timeout
        want = ["/sensors", "/odometry", "/tf", "/scene/robot"]
        while any(counts[t] < args.messages for t in want):
            if time.monotonic() > deadline:
                fail(f"within {args.timeout} s only {counts}")
            msg = await asyncio.wait_for(ws.recv(), args.timeout)
            if isinstance(msg, str):
                v = json.loads(msg)
                if v.get("op") == "status" and v.get("level", 0) > 0:
                    fail(f"server status: {v}")
                continue
            sub, stamp, payload = parse_frame(msg)
            cid = sub - 100
            if cid not in channels:
                fail(f"frame for subscription {sub}, which we never made")
            topic = channels[cid]["topic"]
            m = decoders[cid](payload)
            # engram's topics carry `stamp`; the scene's standard messages a std_msgs/Header.
            if hasattr(m, "markers"):
                t = m.markers[0].header.stamp
            elif hasattr(m, "transforms"):
                t = m.transforms[0].header.stamp
            elif hasattr(m, "header"):
                t = m.header.stamp
            else:
                t = m.stamp
            got = t.sec * 1_000_000_000 + t.nanosec
            # The robot's markers are frame-locked to base_link and stamped 0 (the latest
            # transform): the frame's time is the message's and /tf's.
            locked = hasattr(m, "markers") and all(x.frame_locked for x in m.markers)
            if got != stamp and not (locked and got == 0):
                fail(f"{topic}: frame stamp {stamp}, message stamp {got}")
            if not hasattr(m, "seq"):
                counts[topic] += 1
                continue
            if topic in last_seq and m.seq <= last_seq[topic] and topic != "/episode":
                fail(f"{topic}: seq {m.seq} after {last_seq[topic]}")
            last_seq[topic] = m.seq
            first.setdefault(topic, m.seq)
            if topic == "/sensors":
                vals = list(m.values)
                if len(vals) != 5 or not all(0.0 <= x <= 1.0 for x in vals):
                    fail(f"/sensors values {vals}")
            if topic == "/odometry":
                if not all(math.isfinite(x) for x in (m.x, m.y, m.theta, m.v, m.omega)):
                    fail(f"/odometry {m}")
            counts[topic] += 1

        # Unsubscribe /sensors: after a moment to let frames in flight arrive, none may come.
        await ws.send(json.dumps({"op": "unsubscribe",
                                  "subscriptionIds": [100 + by_topic["/sensors"]]}))
        settle = time.monotonic() + 0.5
        after = {"/sensors": 0, "/odometry": 0}
        quiet_until = settle + 1.0
        while time.monotonic() < quiet_until:
            try:
                msg = await asyncio.wait_for(ws.recv(), max(0.01, quiet_until - time.monotonic()))
            except asyncio.TimeoutError:
                break
            if isinstance(msg, str):
                continue
            sub, _, _ = parse_frame(msg)
            topic = channels[sub - 100]["topic"]
            if time.monotonic() > settle and topic in after:
                after[topic] += 1
        if after["/sensors"] != 0:
            fail(f"{after['/sensors']} /sensors messages after unsubscribing")
        if after["/odometry"] == 0:
            fail("no /odometry after unsubscribing /sensors")

    print(json.dumps({
        "server": info["name"],
        "pipeline": info.get("metadata", {}).get("pipeline"),
        "channels": sorted(by_topic),
        "counts": counts,
        "first_seq": first,
        "after_unsubscribe": after,
    }))


asyncio.run(main())
