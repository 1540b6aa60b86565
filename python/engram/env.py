"""``EngramEnv``: a Gymnasium environment over engram's in-process pipeline.

The Rust ``Pipeline`` runs the stages ``engram eval --in-process`` runs — the simulator, ARAVQ,
the policy host and the executor, in the order of one live lockstep frame — and stops where the
live policy node would be asked: at each ARAVQ event (``level="event"``) or at each sensor frame
(``level="frame"``). ``step(action)`` answers it.
"""

from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np

import gymnasium as gym
from gymnasium import spaces

from ._engram import Pipeline

_SEED_BOUND = 2**63


class EngramEnv(gym.Env):
    """One episode of an engram task per Gymnasium episode.

    ``level="event"``: one step per ARAVQ event. The observation is
    ``{"vector": float32[d] (the winning model vector), "category": int (its index)}``; the
    actions are the task's behaviors (``behaviors``); ``info["action_mask"]`` is the
    feasibility (bool per behavior) the policy host gives a learner at that frame; the reward is
    the task's (the episode's end reward on its last step, 0 before). An infeasible action runs
    the executor's fallback (the best feasible behavior), as live.

    ``level="frame"``: one step per sensor frame; the observation is the frame's sensor values
    (``float32[d]`` in [0, 1]) and the action is given to the executor at every frame (a
    committed behavior, such as a turn, still completes).

    ``terminated`` is true when the episode reached a goal (correct or wrong), ``truncated``
    when it timed out. ``info`` also holds ``behavior`` (the behavior running), ``is_event``,
    ``seq`` (frame number) and, at the end, ``outcome`` and ``cue``.

    ``reset(seed=s)`` starts a fresh pipeline of seed ``s`` (same seed, same episodes);
    ``reset()`` after an episode ended goes on to the pipeline's next episode (ARAVQ keeps the
    model vectors it learned, as a live run does); ``reset()`` in the middle of an episode
    starts a fresh pipeline of a seed drawn from ``np_random`` (a live episode cannot be
    abandoned).
    """

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        task: str = "tmaze",
        level: str = "event",
        seed: Optional[int] = None,
        overrides: Sequence[str] = (),
        models: Optional[np.ndarray] = None,
    ) -> None:
        super().__init__()
        if models is not None:
            models = np.ascontiguousarray(models, dtype=np.float32)
        self._pipeline = Pipeline(task, level, list(overrides), models)
        self.level = level
        self.task = self._pipeline.task
        self.behaviors = list(self._pipeline.behaviors)
        n = len(self.behaviors)
        d = self._pipeline.vector_len
        self.action_space = spaces.Discrete(n)
        if level == "event":
            self.observation_space = spaces.Dict(
                {
                    "vector": spaces.Box(-np.inf, np.inf, (d,), np.float32),
                    "category": spaces.Discrete(self._pipeline.max_categories),
                }
            )
        else:
            self.observation_space = spaces.Box(0.0, 1.0, (d,), np.float32)
        self._first_seed = seed
        self._ended = True
        self._started = False
        # Every mask as a bool array, made once (2^n of them).
        self._masks = [
            np.array([(m >> a) & 1 == 1 for a in range(n)], dtype=bool) for m in range(1 << n)
        ]
        self._all = (1 << n) - 1

    def _mask(self, bits: int) -> np.ndarray:
        return self._masks[bits & self._all].copy()

    def _observe(self, vector: np.ndarray, category: int) -> Any:
        if self.level == "event":
            return {"vector": vector, "category": category}
        return vector

    def _info(self, r: Tuple[Any, ...]) -> Dict[str, Any]:
        info: Dict[str, Any] = {
            "action_mask": self._mask(r[5]),
            "behavior": r[6],
            "is_event": r[9],
            "seq": r[10],
        }
        if r[7] is not None:
            info["outcome"] = r[7]
            info["cue"] = r[8]
        return info

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[Any, Dict[str, Any]]:
        if seed is None and not self._started and self._first_seed is not None:
            seed = self._first_seed
        super().reset(seed=seed)
        if seed is not None:
            run_seed: Optional[int] = int(seed)
        elif not self._started or not self._ended:
            run_seed = int(self.np_random.integers(_SEED_BOUND))
        else:
            run_seed = None
        r = self._pipeline.reset(run_seed)
        self._started, self._ended = True, False
        return self._observe(r[0], r[1]), self._info(r)

    def step(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
        r = self._pipeline.step(int(action))
        self._ended = r[3] or r[4]
        return self._observe(r[0], r[1]), float(r[2]), r[3], r[4], self._info(r)

    def models(self) -> np.ndarray:
        """The model vectors ARAVQ holds now, ``float32[m, d]`` (row i is category i)."""
        return self._pipeline.models()

    def counts(self) -> Tuple[int, int]:
        """Frames and ARAVQ events of the current episode so far."""
        return self._pipeline.counts()
