"""engram for Python: recorded sessions as numpy arrays, and a Gymnasium environment.

engram is a robot-learning middleware (Bakker et al., IROS 2003: ARAVQ events + RL-LSTM). This
package reads what its pipelines record and runs its pipeline in your process, through the
same Rust code the ``engram`` command runs: nothing here decodes or simulates on its own.

Install (a Rust toolchain is needed; maturin and numpy come from PyPI)::

    pip install ./python            # from a checkout of engram
    pip install './python[gym]'     # with Gymnasium, for make_env

Sessions as arrays
------------------
``read_session(path)`` reads an MCAP session (``engram run --record S.mcap``) into episodes::

    import engram
    s = engram.read_session("S.mcap")
    s.task, s.behaviors, s.status        # 'tmaze', ['forward', 'turn-left', 'turn-right'], 'complete'
    e = s.episodes[0]
    e.outcome, e.reward, e.cue           # 'correct', 1.0, 1
    e.frames.sensors                     # float32[n, d]   sensor values per frame
    e.frames.odometry                    # float64[n, 5]   x, y, theta, v, omega
    e.frames.behavior, e.frames.stamp    # int32[n], uint64[n] (ns)
    e.events.winner, e.events.is_event   # int32[n], bool[n]: every frame's ARAVQ entry
    e.events.model_vector                # float32[n, d]
    e.steps.observation, e.steps.category  # float32[k, d], int64[k]: one row per ARAVQ event
    e.steps.mask, e.steps.action         # bool[k, a], int64[k]
    e.steps.reward, e.steps.terminal     # float32[k], bool[k]

``read_dataset(paths)`` gives the steps ``engram train`` learns from (the events re-extracted
with the frozen model vectors, ``dataset.models``). ``messages(path)`` iterates over every
message of every topic as plain Python values (engram's as dicts of their ROS 2 fields).
``inspect(path)`` is ``engram inspect --json``.

A damaged file (a recorder killed mid-write) behaves as ``engram inspect`` does: every whole
chunk is read, ``session.status`` is ``'damaged'``, ``session.damage`` says where and why, and a
``DamagedSessionWarning`` is issued. Files that cannot be read raise ``EngramError`` naming the
file.

A Gymnasium environment
-----------------------
``make_env(task="tmaze", level="event", seed=0)`` runs the stages ``engram eval --in-process``
runs (simulator, ARAVQ, policy host, executor), one step per ARAVQ event (``level="event"``:
observation ``{"vector": model vector, "category": winner}``, actions the task's behaviors,
``info["action_mask"]`` their feasibility, the task's rewards) or per sensor frame
(``level="frame"``: observation the sensor values). Any task of ``BUILTIN_TASKS``.

Learners in Python
------------------
``engram train S.mcap --learner python:module:Class`` runs a Python class (the methods of
``Learner``: ``begin_episode``, ``action_values``, ``learn``, ``save``, ``load``, and
``__init__(spec, config)``) through the same learner ABI as the Rust learners, in CPython
embedded by the learner plugin ``libengram_python_learner.so``; ``help(engram.Learner)``.

Offline-RL datasets
-------------------
``to_minari(paths, dataset_id)`` writes the steps ``engram train`` learns from (one per ARAVQ
event: observations, actions, rewards, terminations, truncations, ``infos["action_mask"]``) as
a Minari dataset that ``minari.load_dataset(dataset_id)`` reads (and d3rlpy trains on);
``to_lerobot(paths, root)`` writes every sensor frame as a LeRobot v3.0 dataset
(``observation.state``, ``action``, ``next.reward``, ``next.done``). Needs ``pip install
'./python[minari]'`` / ``'./python[lerobot]'``.

Errors and warnings: ``EngramError``, ``DamagedSessionWarning``.
"""

from ._engram import (  # noqa: F401
    BUILTIN_TASKS,
    DamagedSessionWarning,
    Dataset,
    EngramError,
    Episode,
    Events,
    Frames,
    Messages,
    Pipeline,
    RecordedMessage,
    Session,
    Steps,
    __version__,
    inspect,
    messages,
    read_dataset,
    read_session,
)


from .learner import Learner  # noqa: F401
from .export import LEROBOT_CODEBASE_VERSION, minari_episodes, to_lerobot, to_minari  # noqa: F401

from typing import TYPE_CHECKING, Any, Optional

if TYPE_CHECKING:  # gymnasium is optional: imported when an environment is made
    from .env import EngramEnv


def make_env(
    task: str = "tmaze", level: str = "event", seed: Optional[int] = None, **kwargs: Any
) -> "EngramEnv":
    """A Gymnasium environment over engram's in-process pipeline (see ``EngramEnv``).

    ``task``: any of ``BUILTIN_TASKS``; ``level``: ``"event"`` (one step per ARAVQ event) or
    ``"frame"`` (one step per sensor frame); ``seed``: the pipeline seed of the first
    ``reset()`` (a later ``reset(seed=...)`` takes another). Other keywords go to ``EngramEnv``:
    ``overrides`` (``["sim.maze.corridor_width=0.6", ...]``, as ``engram run --set``),
    ``models`` (frozen model vectors, ``float32[m, d]``, e.g. ``read_dataset(...).models``).
    Needs ``gymnasium`` (``pip install './python[gym]'``).
    """
    from .env import EngramEnv

    return EngramEnv(task=task, level=level, seed=seed, **kwargs)


__all__ = [
    "BUILTIN_TASKS",
    "DamagedSessionWarning",
    "Dataset",
    "EngramError",
    "Episode",
    "Events",
    "Frames",
    "LEROBOT_CODEBASE_VERSION",
    "Learner",
    "Messages",
    "Pipeline",
    "RecordedMessage",
    "Session",
    "Steps",
    "__version__",
    "inspect",
    "make_env",
    "messages",
    "minari_episodes",
    "read_dataset",
    "read_session",
    "to_lerobot",
    "to_minari",
]
