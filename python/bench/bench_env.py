#!/usr/bin/env python3
"""Steps per second of engram.make_env (Gymnasium), random feasible actions.

    python python/bench/bench_env.py [--level event] [--steps 200000] [--repeat 5] [--task tmaze]

Counts env.step calls (and resets) over --steps steps, through the Python EngramEnv (dict
observation, info with the action mask), and separately through the bare native Pipeline.
Prints the median of --repeat runs.
"""

import argparse
import statistics
import time

import numpy as np

import engram


def run_env(level, task, steps, seed):
    env = engram.make_env(task=task, level=level, seed=seed)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, 1 << 30, size=steps)
    obs, info = env.reset()
    episodes = 0
    t = time.perf_counter()
    for i in range(steps):
        feasible = np.flatnonzero(info["action_mask"])
        a = feasible[draws[i] % len(feasible)] if len(feasible) else 0
        obs, r, term, trunc, info = env.step(a)
        if term or trunc:
            episodes += 1
            obs, info = env.reset()
    return time.perf_counter() - t, episodes


def run_native(level, task, steps, seed):
    p = engram.Pipeline(task, level)
    n = len(p.behaviors)
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, 1 << 30, size=steps)
    r = p.reset(seed)
    episodes = 0
    t = time.perf_counter()
    for i in range(steps):
        mask = r[5]
        feasible = [b for b in range(n) if mask >> b & 1]
        a = feasible[draws[i] % len(feasible)] if feasible else 0
        r = p.step(a)
        if r[3] or r[4]:
            episodes += 1
            r = p.reset(None)
    return time.perf_counter() - t, episodes


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", default="event")
    ap.add_argument("--task", default="tmaze")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    for name, f in (("EngramEnv (gymnasium)", run_env), ("native Pipeline", run_native)):
        rates, eps = [], 0
        for k in range(a.repeat):
            s, eps = f(a.level, a.task, a.steps, k + 1)
            rates.append(a.steps / s)
        print(
            f"{name:22} {a.task} {a.level}: median {statistics.median(rates):,.0f} steps/s "
            f"(runs {', '.join(f'{x:,.0f}' for x in rates)}; {eps} episodes per run)"
        )


if __name__ == "__main__":
    main()
