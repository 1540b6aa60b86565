#!/usr/bin/env python3
"""Session → numpy: engram.read_session against the `mcap` + `mcap-ros2-support` readers.

    python python/bench/bench_read.py [--session S.mcap] [--episodes 1000] [--repeat 5]

Without --session it records one first (`engram run sim-tmaze --episodes N --record …`, the
binary from ENGRAM_BIN or target/release/engram). Both sides end with the same per-episode
numpy arrays of the frames (sensors, odometry, behavior, feasibility, stamp) and of every
frame's `events` entry (winner, is_event, model vector); engram's side also cuts the event
steps (observation, mask, action, reward, terminal), which the baseline does not (so the
baseline does less). Prints the median of --repeat runs of each, and the ratio.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict

import numpy as np


def baseline(path):
    """The generic readers: every message decoded by mcap-ros2-support, then grouped."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    by_episode = defaultdict(lambda: defaultdict(dict))
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, msg in reader.iter_decoded_messages(
            topics=["/sensors", "/odometry", "/events", "/motor", "/episode"]
        ):
            by_episode[msg.episode][channel.topic][msg.seq] = msg
    episodes = []
    for index in sorted(by_episode):
        g = by_episode[index]
        seqs = sorted(g["/sensors"])
        sensors = [g["/sensors"][s] for s in seqs]
        odo, ev, mo = g["/odometry"], g["/events"], g["/motor"]
        nan5 = [float("nan")] * 5
        episode = {
            "seq": np.array(seqs, dtype=np.uint64),
            "stamp": np.array(
                [m.stamp.sec * 1_000_000_000 + m.stamp.nanosec for m in sensors], dtype=np.uint64
            ),
            "sensors": np.array([m.values for m in sensors], dtype=np.float32),
            "odometry": np.array(
                [[o.x, o.y, o.theta, o.v, o.omega] if (o := odo.get(s)) else nan5 for s in seqs],
                dtype=np.float64,
            ),
            "behavior": np.array([mo[s].behavior if s in mo else -1 for s in seqs], dtype=np.int32),
            "feasible": np.array([mo[s].feasible_mask if s in mo else 0 for s in seqs], dtype=np.uint32),
            "winner": np.array([ev[s].winner if s in ev else -1 for s in seqs], dtype=np.int32),
            "is_event": np.array([bool(ev[s].is_event) if s in ev else False for s in seqs]),
            "model_vector": np.array(
                [list(ev[s].model_vector) or nan5 if s in ev else nan5 for s in seqs],
                dtype=np.float32,
            ),
            "episode_messages": [g["/episode"][s] for s in sorted(g["/episode"])],
        }
        episodes.append(episode)
    return episodes


def ours(path):
    import engram

    return engram.read_session(path).episodes


def timed(f, path, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f(path)
        times.append(time.perf_counter() - t)
    return statistics.median(times), times, out


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--session")
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    path = a.session
    if not path:
        engram_bin = os.environ.get("ENGRAM_BIN", "target/release/engram")
        path = os.path.join(tempfile.mkdtemp(), f"bench-{a.episodes}.mcap")
        t = time.perf_counter()
        subprocess.run(
            [engram_bin, "run", "sim-tmaze", "--episodes", str(a.episodes), "--record", path,
             "--set", f"pipeline.name=bench{os.getpid()}"],
            check=True, capture_output=True,
        )
        print(f"recorded {path} ({a.episodes} episodes) in {time.perf_counter() - t:.1f} s", file=sys.stderr)
    size = os.path.getsize(path) / 1e6
    e_med, e_all, e_out = timed(ours, path, a.repeat)
    b_med, b_all, b_out = timed(baseline, path, a.repeat)
    # Same data both ways.
    assert len(e_out) == len(b_out), (len(e_out), len(b_out))
    for e, b in zip(e_out, b_out):
        assert np.array_equal(e.frames.sensors, b["sensors"])
        assert np.array_equal(e.events.winner, b["winner"])
        assert np.array_equal(e.frames.behavior, b["behavior"])
    frames = sum(e.frames.n for e in e_out)
    print(f"session: {path} ({size:.1f} MB, {len(e_out)} episodes, {frames} frames)")
    print(f"engram.read_session   median {e_med:.3f} s  runs {', '.join(f'{t:.3f}' for t in e_all)}")
    print(f"mcap + mcap-ros2      median {b_med:.3f} s  runs {', '.join(f'{t:.3f}' for t in b_all)}")
    print(f"ratio (baseline / engram): {b_med / e_med:.1f}x")


if __name__ == "__main__":
    main()
