"""A k-last-events tabular Q-learner in numpy: ``--learner python:tmaze_q:KLastQ``.

Its state is the tuple of the last ``k`` ARAVQ event categories (the current one last), so it
remembers what happened up to ``k - 1`` events back — enough for the T-maze, where the cue's
event is a few events before the junction; a memoryless learner (``k = 1``) stays at chance.
One action value per (state, action), learned by one-step Q-learning over the feasible
actions. Offline (``engram train``) it learns from the recorded episodes replayed over and
over; it needs nothing but numpy.

Config (``--set learner.k=8``, or a file of ``key = value`` lines via ``--learner-config``):
``k`` (history length, default 8), ``alpha`` (learning rate, default 0.5), ``gamma`` (discount,
default 0.95).

    engram demo --out D        # D/exploration.mcap: the 12 recorded episodes
    engram train D/exploration.mcap --learner python:tmaze_q:KLastQ --iterations 20000 \\
        --plugin-path target/debug --out D/python
    engram eval --policy D/python/policy.bundle --plugin-path target/debug --episodes 100

(run from this directory, or put it on PYTHONPATH).
"""

import json
from collections import deque

import numpy as np

try:  # engram's package documents the interface; the plugin does not need it
    from engram import Learner
except ImportError:  # pragma: no cover
    Learner = object

DEFAULTS = {"k": 8, "alpha": 0.5, "gamma": 0.95}


def parse_config(text):
    """``key = value`` lines (TOML's simple case; ``#`` comments) over ``DEFAULTS``."""
    config = dict(DEFAULTS)
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = (part.strip() for part in line.partition("="))
        if not sep or key not in DEFAULTS:
            raise ValueError(
                f"tmaze_q config line {number}: {line!r}: expected `key = value` with key one "
                f"of {sorted(DEFAULTS)}"
            )
        config[key] = type(DEFAULTS[key])(float(value)) if key == "k" else float(value)
    if config["k"] < 1:
        raise ValueError(f"tmaze_q config: k must be >= 1, got {config['k']}")
    return config


def best_feasible(values, feasible):
    """The largest value among the feasible actions (all of them when none is flagged)."""
    mask = np.array([(feasible >> a) & 1 for a in range(len(values))], dtype=bool)
    return float(values[mask].max()) if mask.any() else float(values.max())


class KLastQ(Learner):
    """Tabular Q-learning on the last ``k`` event categories."""

    def __init__(self, spec, config):
        self.spec = spec
        self.config = parse_config(config)
        self.table = {}
        self.begin_episode()

    def _values(self, state):
        row = self.table.get(state)
        if row is None:
            row = np.zeros(self.spec.n_actions, dtype=np.float32)
            self.table[state] = row
        return row

    def _advance(self, category):
        self.history.append(int(category))
        return tuple(self.history)

    def begin_episode(self):
        self.history = deque(maxlen=self.config["k"])
        self.pending = None  # (state, action, reward) waiting for the next state

    def action_values(self, observation, feasible):
        state = self._advance(observation.category)
        return self._values(state).copy()

    def learn(self, transition):
        state = self._advance(transition.observation.category)
        values = self._values(state).copy()
        alpha, gamma = self.config["alpha"], self.config["gamma"]
        td = 0.0
        if self.pending is not None:
            s, a, r = self.pending
            target = r + gamma * best_feasible(values, transition.feasible)
            td = target - float(self.table[s][a])
            self.table[s][a] += alpha * td
        if transition.terminal:
            a = transition.action
            td = transition.reward - float(self.table[state][a])
            self.table[state][a] += alpha * td
            self.pending = None
        else:
            self.pending = (state, transition.action, transition.reward)
        return values, td

    def save(self):
        rows = sorted((list(s), row.tolist()) for s, row in self.table.items())
        return json.dumps({"config": self.config, "table": rows}).encode()

    def load(self, checkpoint):
        data = json.loads(checkpoint.decode())
        if data.get("config", {}).get("k") != self.config["k"]:
            raise ValueError(
                f"checkpoint for k = {data.get('config', {}).get('k')}, this learner has "
                f"k = {self.config['k']}"
            )
        self.table = {tuple(s): np.array(row, dtype=np.float32) for s, row in data["table"]}
        self.begin_episode()
