"""Sessions as the offline-RL ecosystem's datasets: Minari (event level) and LeRobot v3 (frames).

``to_minari(paths, dataset_id)`` writes the steps ``engram train`` learns from — one step per
ARAVQ event, the events re-extracted with the frozen model vectors (``read_dataset``) — as a
Minari dataset: ``minari.load_dataset(dataset_id)`` reads it, and d3rlpy (or any Minari
consumer) trains on it. ``to_lerobot(paths, root)`` writes every recorded sensor frame as a
LeRobot v3.0 dataset (``meta/info.json``, ``meta/tasks.parquet``, ``meta/episodes/…``,
``data/chunk-000/file-000.parquet``), which ``lerobot.datasets.lerobot_dataset.LeRobotDataset``
loads from ``root``.

Neither needs anything a robot cannot know: observations, actions and rewards are what the
session recorded (no lamp state, no simulator truth).
"""

import json
import os
import shutil
import warnings
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from ._engram import Dataset, Session, read_dataset, read_session

_Path = Union[str, "os.PathLike[str]"]
_Paths = Union[_Path, Sequence[_Path]]


def _paths(paths: _Paths) -> List[str]:
    if isinstance(paths, (str, os.PathLike)):
        return [os.fspath(paths)]
    return [os.fspath(p) for p in paths]


def minari_episodes(dataset: Dataset) -> List[Dict[str, Any]]:
    """The dataset's episodes as Minari's episode arrays (plain numpy, no Minari needed).

    Per episode of ``k`` event steps: ``observations`` (a dict, as ``make_env(level="event")``
    observes: ``vector`` ``float32[k + 1, d]`` and ``category`` ``int64[k + 1]``; the last row
    is the observation after the last step, which the session does not have — the last step's
    own, repeated, as Minari asks for ``k + 1`` rows), ``actions`` ``int64[k]``, ``rewards``
    ``float64[k]``, ``terminations`` and ``truncations`` ``bool[k]`` (the last step ends the
    episode: terminated at a goal, truncated on a timeout), and ``infos`` with
    ``action_mask`` ``bool[k + 1, a]`` (the feasibility at each event, as ``make_env``'s
    ``info["action_mask"]``).
    """
    out = []
    for e in dataset.episodes:
        s = e.steps
        if s.n == 0:
            continue
        last = np.arange(s.n + 1).clip(max=s.n - 1)
        timeout = e.outcome == "timeout"
        end = np.asarray(s.terminal, dtype=bool)
        out.append(
            {
                "id": len(out),
                "observations": {
                    "vector": np.ascontiguousarray(s.observation[last], dtype=np.float32),
                    "category": np.ascontiguousarray(s.category[last], dtype=np.int64),
                },
                "actions": np.asarray(s.action, dtype=np.int64),
                "rewards": np.asarray(s.reward, dtype=np.float64),
                "terminations": end & (not timeout),
                "truncations": end & timeout,
                "infos": {"action_mask": np.ascontiguousarray(s.mask[last], dtype=bool)},
            }
        )
    return out


def to_minari(
    paths: _Paths,
    dataset_id: str,
    *,
    author: Optional[str] = None,
    description: Optional[str] = None,
    data_format: str = "arrow",
) -> Any:
    """Writes the sessions' event steps as the Minari dataset ``dataset_id`` and returns it.

    ``paths``: one session file or several (``read_dataset``'s; each a recorded
    ``engram run --record`` or ``engram demo`` session). ``dataset_id``: Minari's
    ``[namespace/]name-v<N>``, written under ``MINARI_DATASETS_PATH`` (default
    ``~/.minari/datasets``); an existing dataset of that id is an error (Minari's). The
    episodes are ``minari_episodes(read_dataset(paths))``; the observation space is
    ``Dict(vector=Box(d), category=Discrete(m))`` with ``m`` the frozen model vectors, the
    action space ``Discrete(len(behaviors))``. ``data_format``: Minari's storage, ``"arrow"``
    (pyarrow, the default: what ``pip install './python[minari]'`` brings) or ``"hdf5"``
    (needs h5py). Needs ``minari`` and gymnasium.
    """
    import gymnasium as gym
    import minari
    from minari.data_collector import EpisodeBuffer

    files = _paths(paths)
    dataset = read_dataset(files)
    m, d = dataset.models.shape
    observation_space = gym.spaces.Dict(
        {
            "vector": gym.spaces.Box(-np.inf, np.inf, (d,), np.float32),
            "category": gym.spaces.Discrete(max(m, 1)),
        }
    )
    action_space = gym.spaces.Discrete(len(dataset.behaviors))
    buffers = [
        EpisodeBuffer(
            id=e["id"],
            observations=e["observations"],
            actions=e["actions"],
            rewards=e["rewards"],
            terminations=e["terminations"],
            truncations=e["truncations"],
            infos=e["infos"],
        )
        for e in minari_episodes(dataset)
    ]
    names = ", ".join(dataset.sessions)
    with warnings.catch_warnings():
        # Minari's advice for datasets collected from a registered environment (an author and
        # email, a code permalink, an eval env, an env spec): a recorded session has none.
        warnings.filterwarnings(
            "ignore", r"(`author`|`author_email`|`code_permalink`|`eval_env`|env_spec) ", UserWarning
        )
        return minari.create_dataset_from_buffers(
            dataset_id=dataset_id,
            buffer=buffers,
            observation_space=observation_space,
            action_space=action_space,
            algorithm_name="engram exploration (recorded session)",
            author=author,
            description=description
            or (
                f"engram task {dataset.task!r}: one step per ARAVQ event of {names} (engram "
                f"read_dataset: events re-extracted with the {m} frozen model vectors); "
                f"actions {dataset.behaviors}; infos['action_mask'] the feasibility."
            ),
            data_format=data_format,
        )


#: LeRobot's dataset format version this writer follows (``lerobot.datasets``' CODEBASE_VERSION).
LEROBOT_CODEBASE_VERSION = "v3.0"
_CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"


def _stats(x: np.ndarray) -> Dict[str, Any]:
    """LeRobot's per-feature statistics (``meta/stats.json``): over the frames, per dimension."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    return {
        "min": x.min(axis=0).tolist(),
        "max": x.max(axis=0).tolist(),
        "mean": x.mean(axis=0).tolist(),
        "std": x.std(axis=0).tolist(),
        "count": [int(x.shape[0])],
    }


def _frame_episodes(session: Session) -> List[Any]:
    return [e for e in session.episodes if e.complete and e.frames.n > 0]


def to_lerobot(
    paths: _Paths,
    root: _Path,
    *,
    fps: Optional[int] = None,
    task: Optional[str] = None,
    overwrite: bool = False,
) -> Dict[str, Any]:
    """Writes the sessions' sensor frames as a LeRobot v3.0 dataset in ``root``; returns its
    ``meta/info.json`` object.

    One LeRobot frame per recorded sensor frame of every complete episode, in order:
    ``observation.state`` (``float32[d]``, the sensor values), ``observation.odometry`` (``float32[5]``: x, y, theta, v,
    omega), ``action`` (``int64``, the behavior running at that frame: an index into the
    session's behaviors), ``next.reward`` (``float32``: the episode's reward on its last frame,
    0 before), ``next.done`` (``bool``, the last frame), and LeRobot's ``timestamp``
    (``frame_index / fps``), ``frame_index``, ``episode_index``, ``index``, ``task_index``.
    ``fps``: the frame rate (default: from the recorded stamps, rounded); ``task``: the one task
    string (default: ``"engram <task>"``). Files: ``meta/info.json``, ``meta/stats.json``,
    ``meta/tasks.parquet``, ``meta/episodes/chunk-000/file-000.parquet``,
    ``data/chunk-000/file-000.parquet``. ``root`` must not exist unless ``overwrite``. Needs
    ``pyarrow``.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    root = Path(root)
    if root.exists():
        if not overwrite:
            raise FileExistsError(f"{root}: exists (to_lerobot(..., overwrite=True) replaces it)")
        shutil.rmtree(root)
    sessions = [read_session(p) for p in _paths(paths)]
    episodes = [e for s in sessions for e in _frame_episodes(s)]
    if not episodes:
        raise ValueError(f"{_paths(paths)}: no complete episode with frames")
    first = sessions[0]
    behaviors = list(first.behaviors)
    task_name = task or f"engram {first.task}"
    d = episodes[0].frames.sensors.shape[1]
    if fps is None:
        steps = np.concatenate([np.diff(e.frames.stamp.astype(np.int64)) for e in episodes])
        steps = steps[steps > 0]
        fps = int(round(1e9 / float(np.median(steps)))) if len(steps) else 5

    columns: Dict[str, List[np.ndarray]] = {
        k: []
        for k in (
            "observation.state",
            "observation.odometry",
            "action",
            "next.reward",
            "next.done",
            "timestamp",
            "frame_index",
            "episode_index",
            "index",
            "task_index",
        )
    }
    rows = []
    start = 0
    for i, e in enumerate(episodes):
        n = e.frames.n
        reward = np.zeros(n, dtype=np.float32)
        reward[-1] = e.reward
        done = np.zeros(n, dtype=bool)
        done[-1] = True
        columns["observation.state"].append(np.asarray(e.frames.sensors, dtype=np.float32))
        columns["observation.odometry"].append(np.asarray(e.frames.odometry, dtype=np.float32))
        columns["action"].append(np.asarray(e.frames.behavior, dtype=np.int64))
        columns["next.reward"].append(reward)
        columns["next.done"].append(done)
        columns["timestamp"].append(np.arange(n, dtype=np.float32) / np.float32(fps))
        columns["frame_index"].append(np.arange(n, dtype=np.int64))
        columns["episode_index"].append(np.full(n, i, dtype=np.int64))
        columns["index"].append(np.arange(start, start + n, dtype=np.int64))
        columns["task_index"].append(np.zeros(n, dtype=np.int64))
        rows.append((i, n, start))
        start += n
    data = {k: np.concatenate(v) for k, v in columns.items()}
    total = start

    def vectors(x: np.ndarray) -> Any:
        return pa.FixedSizeListArray.from_arrays(pa.array(x.reshape(-1)), x.shape[1])

    table = pa.table(
        {
            "observation.state": vectors(data["observation.state"]),
            "observation.odometry": vectors(data["observation.odometry"]),
            **{k: pa.array(data[k]) for k in list(columns)[2:]},
        }
    )
    data_file = root / "data" / (_CHUNK_FILE.format(chunk_index=0, file_index=0) + ".parquet")
    data_file.parent.mkdir(parents=True)
    pq.write_table(table, data_file)

    tasks_file = root / "meta" / "tasks.parquet"
    tasks_file.parent.mkdir(parents=True)
    # LeRobot's tasks table: the task string is the (pandas) index, `task_index` the column.
    tasks = pa.table({"task_index": pa.array([0], pa.int64()), "__index_level_0__": [task_name]})
    tasks = tasks.replace_schema_metadata(
        {
            b"pandas": json.dumps(
                {
                    "index_columns": ["__index_level_0__"],
                    "column_indexes": [],
                    "columns": [
                        {"name": "task_index", "field_name": "task_index",
                         "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
                        {"name": None, "field_name": "__index_level_0__",
                         "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
                    ],
                    "creator": {"library": "engram"},
                    "pandas_version": "2.0.0",
                }
            ).encode()
        }
    )
    pq.write_table(tasks, tasks_file)

    episodes_file = root / "meta" / "episodes" / (
        _CHUNK_FILE.format(chunk_index=0, file_index=0) + ".parquet"
    )
    episodes_file.parent.mkdir(parents=True)
    n_rows = len(rows)
    pq.write_table(
        pa.table(
            {
                "episode_index": pa.array([r[0] for r in rows], pa.int64()),
                "tasks": pa.array([[task_name]] * n_rows, pa.list_(pa.string())),
                "length": pa.array([r[1] for r in rows], pa.int64()),
                "data/chunk_index": pa.array([0] * n_rows, pa.int64()),
                "data/file_index": pa.array([0] * n_rows, pa.int64()),
                "dataset_from_index": pa.array([r[2] for r in rows], pa.int64()),
                "dataset_to_index": pa.array([r[2] + r[1] for r in rows], pa.int64()),
                "meta/episodes/chunk_index": pa.array([0] * n_rows, pa.int64()),
                "meta/episodes/file_index": pa.array([0] * n_rows, pa.int64()),
                "outcome": pa.array([e.outcome for e in episodes], pa.string()),
                "cue": pa.array([e.cue for e in episodes], pa.int64()),
            }
        ),
        episodes_file,
    )

    features: Dict[str, Any] = {
        "observation.state": {"dtype": "float32", "shape": [d], "names": None},
        "observation.odometry": {
            "dtype": "float32",
            "shape": [5],
            "names": ["x", "y", "theta", "v", "omega"],
        },
        "action": {"dtype": "int64", "shape": [1], "names": {"behavior": behaviors}},
        "next.reward": {"dtype": "float32", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }
    info = {
        "codebase_version": LEROBOT_CODEBASE_VERSION,
        "robot_type": f"engram-{first.task}",
        "total_episodes": n_rows,
        "total_frames": total,
        "total_tasks": 1,
        "chunks_size": 1000,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 200,
        "fps": fps,
        "splits": {"train": f"0:{n_rows}"},
        "data_path": "data/" + _CHUNK_FILE + ".parquet",
        "video_path": None,
        "features": features,
    }
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    stats = {k: _stats(data[k]) for k in features}
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=4))
    return info

