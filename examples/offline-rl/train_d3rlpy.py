"""Trains d3rlpy's DiscreteCQL, DiscreteBCQ and DQN offline on one engram session.

    python train_d3rlpy.py S.mcap --out DIR --seed 1 [--algos cql,bcq,dqn] [--ks 1,4] [--steps N]

The way a Python researcher would take it: the session's event steps are exported as a Minari
dataset (``engram.to_minari``, into ``DIR/minari``), ``minari.load_dataset`` reads them back,
and each d3rlpy algorithm trains on them with the last ``k`` events stacked as the observation
(``stack``: per event the category one-hot and the model vector, the current event last,
zeros before the first). Nothing else goes in: the recorded observations, actions, rewards and
episode ends (no lamp state). For each (algorithm, k) it writes ``DIR/<algo>-k<k>/model.d3``
(``d3rlpy.load_learnable``), ``model.json`` (k, m, the algorithm) and ``learner.conf`` — the
config of ``d3rlpy_policy:D3rlpyPolicy``, the learner that runs it live through ``engram``.
"""

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np


def stack(vectors, categories, k, m):
    """The stacked observations of one episode's events: ``float32[n, k * (m + d)]``."""
    n, d = vectors.shape
    per = np.zeros((n, m + d), dtype=np.float32)
    valid = (categories >= 0) & (categories < m)
    per[np.arange(n)[valid], categories[valid]] = 1.0
    per[:, m:] = vectors
    out = np.zeros((n, k, m + d), dtype=np.float32)
    for j in range(k):  # slot k-1 is the current event, slot k-1-j the event j back
        out[j:, k - 1 - j] = per[: n - j] if j < n else per[:0]
    return out.reshape(n, k * (m + d))


ALGOS = {
    "cql": ("DiscreteCQLConfig", dict(alpha=1.0)),
    "bcq": ("DiscreteBCQConfig", dict(action_flexibility=0.3)),
    "dqn": ("DQNConfig", dict()),
}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("session")
    p.add_argument("--out", required=True, type=Path)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--algos", default="cql,bcq,dqn")
    p.add_argument("--ks", default="1,4")
    p.add_argument("--steps", type=int, default=3000, help="gradient steps per model")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam's learning rate")
    p.add_argument("--gamma", type=float, default=0.95)
    args = p.parse_args()

    import torch

    torch.set_num_threads(1)
    import d3rlpy
    import minari

    import engram

    args.out.mkdir(parents=True, exist_ok=True)
    os.environ["MINARI_DATASETS_PATH"] = str((args.out / "minari").resolve())
    dataset_id = f"engram/tmaze-seed{args.seed}-v0"
    try:
        data = minari.load_dataset(dataset_id)
    except Exception:
        engram.to_minari(args.session, dataset_id)
        data = minari.load_dataset(dataset_id)
    m = int(data.observation_space["category"].n)
    n_actions = int(data.action_space.n)
    episodes = list(data.iterate_episodes())

    for k in (int(x) for x in args.ks.split(",")):
        obs, actions, rewards, terminals, timeouts = [], [], [], [], []
        for e in episodes:
            n = len(e.actions)
            x = stack(e.observations["vector"], e.observations["category"], k, m)
            obs.append(x[:n])
            actions.append(e.actions)
            rewards.append(e.rewards)
            terminals.append(e.terminations)
            timeouts.append(e.truncations)
        dataset = d3rlpy.dataset.MDPDataset(
            observations=np.concatenate(obs),
            actions=np.concatenate(actions).astype(np.int64),
            rewards=np.concatenate(rewards).astype(np.float32),
            terminals=np.concatenate(terminals).astype(np.float32),
            timeouts=np.concatenate(timeouts).astype(np.float32),
            action_space=d3rlpy.constants.ActionSpace.DISCRETE,
            action_size=n_actions,
        )
        for name in args.algos.split(","):
            config_name, extra = ALGOS[name]
            d3rlpy.seed(args.seed)
            config = getattr(d3rlpy.algos, config_name)(
                gamma=args.gamma,
                learning_rate=args.lr,
                batch_size=32,
                target_update_interval=100,
                **extra,
            )
            algo = config.create(device="cpu:0")
            start = time.perf_counter()
            algo.fit(
                dataset,
                n_steps=args.steps,
                n_steps_per_epoch=args.steps,
                show_progress=False,
                save_interval=10**9,
                logger_adapter=d3rlpy.logging.NoopAdapterFactory(),
            )
            seconds = time.perf_counter() - start
            out = args.out / f"{name}-k{k}"
            out.mkdir(parents=True, exist_ok=True)
            algo.save(str(out / "model.d3"))
            meta = {"k": k, "m": m, "algo": config_name, "steps": args.steps, "seed": args.seed,
                    "gamma": args.gamma, "lr": args.lr, "transitions": int(dataset.transition_count),
                    "episodes": len(episodes), "seconds": round(seconds, 1)}
            (out / "model.json").write_text(json.dumps(meta, indent=2))
            (out / "learner.conf").write_text(f'model = "{(out / "model.d3").resolve()}"\n')
            print(json.dumps({"trained": str(out), **meta}), flush=True)


if __name__ == "__main__":
    main()
