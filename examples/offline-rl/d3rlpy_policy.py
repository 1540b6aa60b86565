"""A d3rlpy policy trained offline, as an engram learner: ``--learner python:d3rlpy_policy:D3rlpyPolicy``.

``train_d3rlpy.py`` trains a d3rlpy algorithm (DiscreteCQL, DiscreteBCQ, DQN) on a session's
Minari export with the last ``k`` events stacked as the observation and saves it
(``model.d3``). This class wraps that model behind engram's learner interface, so the bundle
``engram train`` writes carries it and ``engram eval --policy`` runs it live in the policy node,
through the Python learner plugin, like any learner. It learns nothing itself: ``learn`` only
answers (offline training is d3rlpy's job), and ``save`` puts the model's bytes in the bundle.

The observation is the same one ``train_d3rlpy.stack`` builds from the recorded steps: per
event, the category one-hot (``m`` categories, the frozen model vectors') and the model vector,
the last ``k`` events concatenated, the current one last, zeros before the episode's first.

``action_values`` returns d3rlpy's Q values, except that the algorithm's own greedy action
(``predict``: for DiscreteBCQ the Q-argmax among the actions its imitation network allows) is
raised above the rest, so the host takes the action the algorithm chooses whenever it is
feasible (else the next best by Q).

Config (``--learner-config F``; ``key = value`` lines): ``model`` (the ``model.d3`` path; its
``model.json`` beside it gives ``k`` and ``m``). Needs d3rlpy and torch in ``VIRTUAL_ENV``.
"""

import json
import os
import pickle
import tempfile
from collections import deque

import numpy as np

try:
    from engram import Learner
except ImportError:  # pragma: no cover
    Learner = object


def features(category, vector, m):
    """One event's input: the category one-hot (``m`` wide; none past ``m``) and the vector."""
    x = np.zeros(m + len(vector), dtype=np.float32)
    if 0 <= category < m:
        x[category] = 1.0
    x[m:] = vector
    return x


def parse_config(text):
    config = {}
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = (part.strip() for part in line.partition("="))
        if not sep or key != "model":
            raise ValueError(f"d3rlpy_policy config line {number}: {line!r}: expected `model = PATH`")
        config[key] = value.strip("\"'")
    return config


class D3rlpyPolicy(Learner):
    """A trained d3rlpy discrete-action algorithm over the last ``k`` events."""

    def __init__(self, spec, config):
        self.spec = spec
        self.config = parse_config(config)
        self.algo = None
        self.meta = {"k": 1, "m": spec.n_categories, "algo": None}
        self.blob = b""
        path = self.config.get("model")
        if path and os.path.exists(path):
            with open(path, "rb") as f:
                blob = f.read()
            with open(os.path.splitext(path)[0] + ".json") as f:
                meta = json.load(f)
            self._restore(meta, blob)
        self.begin_episode()

    def _restore(self, meta, blob):
        import d3rlpy
        import torch

        torch.set_num_threads(1)  # one call per event: threads only contend with the pipeline

        with tempfile.NamedTemporaryFile(suffix=".d3") as f:
            f.write(blob)
            f.flush()
            self.algo = d3rlpy.load_learnable(f.name, device="cpu:0")
        self.meta, self.blob = meta, blob

    def begin_episode(self):
        self.history = deque(maxlen=int(self.meta["k"]))

    def _observe(self, observation):
        m = int(self.meta["m"])
        self.history.append(features(observation.category, observation.vector, m))
        width = m + self.spec.vector_len
        k = int(self.meta["k"])
        x = np.zeros(k * width, dtype=np.float32)
        for i, h in enumerate(reversed(self.history)):  # the current event last
            x[(k - 1 - i) * width : (k - i) * width] = h
        return x

    def _values(self, x):
        n = self.spec.n_actions
        if self.algo is None:
            return np.zeros(n, dtype=np.float32)
        xs = np.repeat(x[None, :], n, axis=0)
        q = np.asarray(self.algo.predict_value(xs, np.arange(n)), dtype=np.float32)
        best = int(self.algo.predict(x[None, :])[0])
        q[best] = q.max() + 1.0 + abs(float(q.max()))  # the algorithm's own choice first
        return q

    def action_values(self, observation, feasible):
        return self._values(self._observe(observation))

    def learn(self, transition):
        return self._values(self._observe(transition.observation)), 0.0

    def save(self):
        return pickle.dumps({"meta": self.meta, "model": self.blob})

    def load(self, checkpoint):
        state = pickle.loads(checkpoint)
        if state["model"]:
            self._restore(state["meta"], state["model"])
        self.begin_episode()
