"""Prints the baseline table (markdown) from run.sh's ``OUT/seed-N/<row>/eval.json`` files.

    python table.py OUT [--seeds 1-10]

One row per learner, one column per seed (correct of 1,000 live episodes), the mean over the
seeds that have a figure; a row with fewer seeds than asked is marked partial.
"""

import argparse
import json
from pathlib import Path

ROWS = [
    ("memoryless", "memoryless control (`engram train S --learner memoryless`)"),
    ("gru", "PyTorch GRU Q-learner (`python:torch_gru:GruQ`, BPTT on one-step Q targets)"),
    ("cql-k1", "d3rlpy DiscreteCQL, k = 1"),
    ("cql-k4", "d3rlpy DiscreteCQL, k = 4"),
    ("bcq-k1", "d3rlpy DiscreteBCQ, k = 1"),
    ("bcq-k4", "d3rlpy DiscreteBCQ, k = 4"),
    ("dqn-k1", "d3rlpy DQN, k = 1"),
    ("dqn-k4", "d3rlpy DQN, k = 4"),
]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("out", type=Path)
    p.add_argument("--seeds", default="1-10")
    args = p.parse_args()
    lo, _, hi = args.seeds.partition("-")
    seeds = list(range(int(lo), int(hi or lo) + 1))
    print("| learner | " + " | ".join(str(s) for s in seeds) + " | mean |")
    print("|---" * (len(seeds) + 2) + "|")
    for key, label in ROWS:
        cells, correct, episodes = [], 0, 0
        for s in seeds:
            f = args.out / f"seed-{s}" / key / "eval.json"
            if not f.exists():
                cells.append("–")
                continue
            r = json.loads(f.read_text())
            cells.append(str(r["correct"]))
            correct += r["correct"]
            episodes += r["episodes"]
        have = sum(c != "–" for c in cells)
        if have == 0:
            continue
        mean = f"{100.0 * correct / episodes:.1f} %"
        if have < len(seeds):
            mean += f" (**partial: {have} of {len(seeds)} seeds**)"
        print(f"| {label} | " + " | ".join(cells) + f" | {mean} |")


if __name__ == "__main__":
    main()
