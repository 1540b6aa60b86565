#!/usr/bin/env python3
"""Reads the scene channels of a recorded engram session with independent readers.

    check_scene.py SESSION.mcap

Checks, each failure printed, exit status 0 when all hold:
  1. the `mcap` reader with `mcap-ros2-support`'s decoder (schemas from the file) decodes every
     message of every channel, the scene's included;
  2. `rosbags` decodes every scene message with its *own* ROS 2 Humble types (not the file's
     schema text), and the file's schema text equals the definition rosbags generates for the
     type: the scene is standard ROS 2, not merely self-consistent;
  3. the counts match the frames: /tf and /scene/robot one per /sensors frame, /scene/status at
     most one per /motor command (it is written when its text changes) and at least one per
     episode, /scene/maze one per episode start;
  4. rosbags' MCAP storage reader (rosbag2's `mcap` plugin, types registered from the file's
     schemas, as check_session.py does) reads the whole file, every channel;
  5. what they show is what happened: each frame's transform map -> base_link is that frame's
     /true_pose (within half the scene's grid step, 2^-15 m); the maze holds 8 walls, 2 goals,
     the lamp, a label and the robot's body and heading, and its lamp is lit exactly in the
     episodes whose cue was on; /scene/robot is one line list of the four beams, each starting
     on the robot.

Prints one JSON line of counts on success.
Setup (once):  python3 -m venv .venv && .venv/bin/pip install mcap mcap-ros2-support rosbags
"""

import collections
import json
import math
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

SCENE = {
    "/scene/maze": "visualization_msgs/msg/MarkerArray",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/scene/robot": "visualization_msgs/msg/MarkerArray",
    "/scene/status": "visualization_msgs/msg/MarkerArray",
}


def main(path):
    failures = []
    store = get_typestore(Stores.ROS2_HUMBLE)
    counts = collections.Counter()
    true_pose = {}  # log_time -> (x, y)
    tf = {}
    cues = {}  # episode -> cue
    mazes = []
    beams_off_robot = 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            if ch.topic in SCENE:
                schema = summary.schemas[ch.schema_id]
                if schema.name != SCENE[ch.topic]:
                    failures.append(f"{ch.topic}: schema {schema.name}, expected {SCENE[ch.topic]}")
                    continue
                expected, _ = store.generate_msgdef(schema.name, ros_version=2)
                if schema.data.decode().rstrip("\n") != expected.rstrip("\n"):
                    failures.append(f"{ch.topic}: schema text differs from ROS 2 Humble's {schema.name}")
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            topic = channel.topic
            counts[topic] += 1
            if topic == "/true_pose":
                true_pose[message.log_time] = (decoded.x, decoded.y)
            elif topic == "/episode" and decoded.kind == 0:
                cues[decoded.episode] = decoded.cue
            if topic not in SCENE:
                continue
            # rosbags, with its own Humble types.
            try:
                own = store.deserialize_cdr(message.data, SCENE[topic])
            except Exception as e:  # noqa: BLE001 - any failure to decode is the finding
                failures.append(f"{topic} @ {message.log_time}: rosbags cannot decode: {e}")
                continue
            if topic == "/tf":
                (t,) = own.transforms
                if (t.header.frame_id, t.child_frame_id) != ("map", "base_link"):
                    failures.append(f"/tf: {t.header.frame_id} -> {t.child_frame_id}")
                tf[message.log_time] = (t.transform.translation.x, t.transform.translation.y)
                q = t.transform.rotation
                # Components on a grid of 2^-16: the norm is within 2^-15 of 1.
                if abs(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0) > 2.0**-15:
                    failures.append(f"/tf @ {message.log_time}: rotation is not a unit quaternion")
            elif topic == "/scene/maze":
                mazes.append((message.log_time, own.markers))
            elif topic == "/scene/robot":
                beams = [m for m in own.markers if m.ns == "ir"]
                if len(beams) != 1 or len(beams[0].points) != 8 or len(beams[0].colors) != 8:
                    failures.append(f"/scene/robot @ {message.log_time}: not one line list of four beams")
                for m in beams:
                    # Each segment starts at its sensor, on the robot.
                    for p in m.points[0::2]:
                        if math.hypot(p.x, p.y) > 0.2 or m.header.frame_id != "base_link":
                            beams_off_robot += 1
            # mcap-ros2-support's decoding (from the file's schema) agrees with rosbags'.
            if topic == "/scene/robot":
                a = [(p.x, p.y) for m in decoded.markers for p in m.points]
                b = [(p.x, p.y) for m in own.markers for p in m.points]
                if a != b:
                    failures.append(f"{topic} @ {message.log_time}: the two readers disagree")

    # The file as rosbag2 tooling reads it: every message of every channel, the scene's too.
    sys.path.insert(0, str(Path(__file__).parent))
    import check_session

    storage = collections.Counter(t for t, _, _ in check_session.read_with_rosbags_storage(path))
    if storage != counts:
        failures.append(f"rosbags' MCAP storage reader read {dict(storage)}, expected {dict(counts)}")

    frames, motors = counts["/sensors"], counts["/motor"]
    starts = len(cues)
    want = {
        "/tf": frames,
        "/scene/robot": frames,
        "/scene/maze": starts,
    }
    if not starts <= counts["/scene/status"] <= motors:
        failures.append(f"/scene/status: {counts['/scene/status']} messages, expected {starts}..={motors}")
    if frames == 0:
        failures.append("no /sensors frames")
    for topic, n in want.items():
        if counts[topic] != n:
            failures.append(f"{topic}: {counts[topic]} messages, expected {n}")
    for stamp, xy in true_pose.items():
        got = tf.get(stamp)
        if got is None or max(abs(got[0] - xy[0]), abs(got[1] - xy[1])) > 2.0**-15:
            failures.append(f"/tf @ {stamp}: {tf.get(stamp)}, the true pose is {xy}")
            break
    for i, (stamp, markers) in enumerate(mazes):
        by_ns = collections.Counter(m.ns for m in markers)
        if by_ns != {"walls": 8, "goals": 2, "lamp": 1, "label": 1, "body": 2}:
            failures.append(f"/scene/maze @ {stamp}: markers {dict(by_ns)}")
        lamp = next(m for m in markers if m.ns == "lamp")
        lit = lamp.color.r > 0.5
        episode = sorted(cues)[i] if i < len(cues) else None
        if episode is not None and lit != (cues[episode] == 1):
            failures.append(f"episode {episode}: lamp lit {lit}, cue {cues[episode]}")
    if beams_off_robot:
        failures.append(f"{beams_off_robot} IR beams do not start on the robot")

    if failures:
        for f in failures[:20]:
            print(f, file=sys.stderr)
        return 1
    print(json.dumps({"frames": frames, "episodes": starts, "counts": dict(counts)}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
