"""Offline-RL interop: a session exported as a Minari dataset and as a LeRobot v3.0 dataset."""

import json

import numpy as np
import pytest

import engram
from conftest import _require


def _import(name):
    try:
        return __import__(name)
    except ImportError:
        _require(f"no {name} (pip install './python[minari]')")


def test_a_minari_export_loads_back_with_the_trainers_steps(session_file, tmp_path, monkeypatch):
    minari = _import("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    engram.to_minari(session_file, "engram/tmaze-test-v0")
    loaded = minari.load_dataset("engram/tmaze-test-v0")
    data = engram.read_dataset([session_file])
    m, d = data.models.shape
    assert loaded.total_episodes == len(data.episodes) == 12
    assert loaded.total_steps == sum(e.steps.n for e in data.episodes)
    assert loaded.action_space.n == len(data.behaviors) == 3
    assert loaded.observation_space["category"].n == m
    assert loaded.observation_space["vector"].shape == (d,)
    for got, e in zip(loaded.iterate_episodes(), data.episodes):
        s = e.steps
        assert np.array_equal(got.observations["vector"][:-1], s.observation)
        assert np.array_equal(got.observations["category"][:-1], s.category)
        assert np.array_equal(got.actions, s.action)
        assert np.array_equal(got.rewards, s.reward.astype(np.float64))
        ended = e.outcome in ("correct", "wrong")
        assert np.array_equal(got.terminations, s.terminal & ended)
        assert np.array_equal(got.truncations, s.terminal & (not ended))
        assert np.array_equal(got.infos["action_mask"][:-1], s.mask)
        assert got.rewards.sum() == pytest.approx(e.reward)
    # The same id twice is Minari's error, not a silent overwrite.
    with pytest.raises(Exception):
        engram.to_minari(session_file, "engram/tmaze-test-v0")


def test_a_lerobot_export_has_the_v3_layout_and_every_frame(session_file, tmp_path):
    _import("pyarrow")
    import pyarrow.parquet as pq

    root = tmp_path / "lerobot"
    info = engram.to_lerobot(session_file, root)
    s = engram.read_session(session_file)
    episodes = [e for e in s.episodes if e.complete]
    n = sum(e.frames.n for e in episodes)
    assert json.loads((root / "meta" / "info.json").read_text()) == info
    assert info["codebase_version"] == "v3.0"
    assert info["total_episodes"] == len(episodes) == 12
    assert info["total_frames"] == n
    assert info["fps"] == 5
    assert info["features"]["observation.state"]["shape"] == [5]
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    data = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet").to_pydict()
    assert set(data) == set(info["features"])
    state = np.array(data["observation.state"], dtype=np.float32)
    assert np.array_equal(state, np.concatenate([e.frames.sensors for e in episodes]))
    assert data["action"] == np.concatenate([e.frames.behavior for e in episodes]).tolist()
    assert data["index"] == list(range(n))
    done = np.array(data["next.done"])
    reward = np.array(data["next.reward"])
    assert done.sum() == 12 and reward[done].tolist() == pytest.approx([e.reward for e in episodes])
    assert (reward[~done] == 0).all()
    meta = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pydict()
    assert meta["length"] == [e.frames.n for e in episodes]
    assert meta["dataset_to_index"][-1] == n
    assert meta["dataset_from_index"][1:] == meta["dataset_to_index"][:-1]
    tasks = pq.read_table(root / "meta" / "tasks.parquet").to_pydict()
    assert tasks["task_index"] == [0]
    with pytest.raises(FileExistsError):
        engram.to_lerobot(session_file, root)
