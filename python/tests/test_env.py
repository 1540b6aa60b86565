"""The Gymnasium environment over the in-process pipeline."""

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import engram  # noqa: E402


def test_check_env_passes_at_both_levels():
    for level in ("event", "frame"):
        env = engram.make_env(task="tmaze", level=level, seed=3)
        check_env(env, skip_render_check=True)


@pytest.mark.parametrize("task", engram.BUILTIN_TASKS)
def test_every_builtin_task_runs_episodes_with_its_rewards(task):
    env = engram.make_env(task=task, level="event", seed=1)
    check_env(env, skip_render_check=True)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=1)
    ends = 0
    for _ in range(20000):
        mask = info["action_mask"]
        assert mask.dtype == np.bool_ and mask.shape == (len(env.behaviors),)
        assert env.observation_space.contains(obs)
        feasible = np.flatnonzero(mask)
        action = rng.choice(feasible) if len(feasible) else 0
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            assert info["outcome"] in ("correct", "wrong", "timeout")
            assert truncated == (info["outcome"] == "timeout")
            if terminated:
                assert reward != 0.0
            ends += 1
            if ends == 3:
                break
            obs, info = env.reset()
        else:
            assert reward == 0.0
    assert ends == 3


def play(env, seed, steps=300):
    rng = np.random.default_rng(7)
    obs, info = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        a = int(rng.integers(env.action_space.n))
        obs, r, term, trunc, info = env.step(a)
        v = obs["vector"] if isinstance(obs, dict) else obs
        out.append((v.tobytes(), r, term, trunc, info["seq"]))
        if term or trunc:
            obs, info = env.reset()
    return out


def test_the_same_seed_gives_the_same_episodes():
    for level in ("event", "frame"):
        a = play(engram.make_env(level=level), seed=11)
        b = play(engram.make_env(level=level), seed=11)
        c = play(engram.make_env(level=level), seed=12)
        assert a == b
        assert a != c


def test_event_level_turns_at_the_junction_reach_a_goal_with_the_tasks_reward():
    env = engram.make_env(task="tmaze", level="event", seed=2)
    rewards = {}
    for episode in range(4):
        obs, info = env.reset()
        done, steps = False, 0
        # Forward while it is feasible, else the first feasible turn.
        while not done:
            mask = info["action_mask"]
            a = 0 if mask[0] else int(np.flatnonzero(mask)[0])
            obs, r, term, trunc, info = env.step(a)
            done, steps = term or trunc, steps + 1
        rewards[episode] = (info["outcome"], r, info["cue"])
        frames, events = env.counts()
        assert events >= steps and frames > events
    outcomes = {o for o, _, _ in rewards.values()}
    assert outcomes <= {"correct", "wrong"}, rewards
    for o, r, _ in rewards.values():
        assert r == {"correct": 1.0, "wrong": -0.5}[o]
    # Always the same turn against an alternating lamp: both goals' rewards.
    assert outcomes == {"correct", "wrong"}, rewards


def test_frozen_model_vectors_are_the_categories(session_file):
    models = engram.read_dataset([session_file]).models
    env = engram.make_env(level="event", seed=4, models=models)
    assert env.observation_space["category"].n == len(models)
    obs, info = env.reset()
    for _ in range(50):
        assert np.array_equal(obs["vector"], models[obs["category"]])
        obs, r, term, trunc, info = env.step(0)
        if term or trunc:
            obs, info = env.reset()
    assert np.array_equal(env.models(), models)


def test_bad_arguments_are_refused_clearly():
    with pytest.raises(engram.EngramError, match="unknown task|tmaze"):
        engram.make_env(task="no-such-task")
    with pytest.raises(engram.EngramError, match='level = "sideways"'):
        engram.make_env(level="sideways")
    with pytest.raises(engram.EngramError, match="corridor_width"):
        engram.make_env(overrides=["sim.maze.corridor_width=-1"])
    env = engram.make_env(seed=1)
    with pytest.raises(engram.EngramError, match="reset"):
        env.step(0)
    env.reset()
    with pytest.raises(engram.EngramError, match="action = 7: expected a behavior index in 0..3"):
        env.step(7)
    with pytest.raises(engram.EngramError, match="models"):
        engram.make_env(models=np.zeros((3, 4), dtype=np.float32))
