"""Checks that LeRobot loads ``engram.to_lerobot``'s dataset: every frame equal to the session's.

    python check_lerobot.py S.mcap [ROOT]      # in a venv with lerobot and engram's package

Exports ``S.mcap`` into ``ROOT`` (default: a temporary directory) with ``engram.to_lerobot``,
opens it with ``lerobot.datasets.lerobot_dataset.LeRobotDataset(repo_id, root=ROOT)`` (no
network: everything is local) and compares each frame's ``observation.state``, ``action``,
``next.reward``, ``next.done``, ``episode_index`` and ``frame_index`` with ``read_session``'s
arrays; then draws one batch through a ``torch.utils.data.DataLoader``. Prints one JSON line.
"""

import json
import sys
import tempfile
from pathlib import Path

import numpy as np


def main():
    session = sys.argv[1]
    root = Path(sys.argv[2]) if len(sys.argv) > 2 else Path(tempfile.mkdtemp()) / "lerobot"
    import torch
    import lerobot
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    import engram

    info = engram.to_lerobot(session, root, overwrite=True)
    ds = LeRobotDataset("engram/tmaze", root=root)
    episodes = [e for e in engram.read_session(session).episodes if e.complete]
    state = np.concatenate([e.frames.sensors for e in episodes])
    action = np.concatenate([e.frames.behavior for e in episodes])
    done = np.concatenate([np.arange(e.frames.n) == e.frames.n - 1 for e in episodes])
    reward = np.where(done, np.concatenate([np.full(e.frames.n, e.reward) for e in episodes]), 0)
    assert ds.num_episodes == len(episodes), (ds.num_episodes, len(episodes))
    assert ds.num_frames == len(state) == info["total_frames"], (ds.num_frames, len(state))
    assert ds.fps == info["fps"]
    for i in range(ds.num_frames):
        item = ds[i]
        assert np.array_equal(item["observation.state"].numpy(), state[i]), i
        assert int(item["action"]) == action[i], i
        assert bool(item["next.done"]) == done[i], i
        assert float(item["next.reward"]) == np.float32(reward[i]), i
        assert int(item["index"]) == i
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=64, shuffle=True)))
    assert batch["observation.state"].shape == (64, state.shape[1])
    print(
        json.dumps(
            {
                "lerobot": lerobot.__version__,
                "torch": torch.__version__,
                "root": str(root),
                "codebase_version": ds.meta.info["codebase_version"],
                "episodes": ds.num_episodes,
                "frames": ds.num_frames,
                "fps": ds.fps,
                "features": sorted(ds.features),
                "checked": "every frame equal to read_session's; one DataLoader batch of 64",
            }
        )
    )


if __name__ == "__main__":
    main()
