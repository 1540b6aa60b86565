"""Python learners that break the contract, one way each, for tests/python_learner.rs: every
one must be refused with one clear error naming the method and what was expected."""

import numpy as np


class Good:
    """A correct learner (constant values) the others derive from."""

    def __init__(self, spec, config):
        self.n = spec.n_actions

    def begin_episode(self):
        pass

    def action_values(self, observation, feasible):
        return np.zeros(self.n, dtype=np.float32)

    def learn(self, transition):
        return np.zeros(self.n, dtype=np.float32), 0.0

    def save(self):
        return b"good"

    def load(self, checkpoint):
        pass


class NoLearn:
    """Lacks `learn`."""

    def __init__(self, spec, config):
        pass

    def begin_episode(self):
        pass

    def action_values(self, observation, feasible):
        return np.zeros(3, dtype=np.float32)

    def save(self):
        return b""

    def load(self, checkpoint):
        pass


class WrongShape(Good):
    def action_values(self, observation, feasible):
        return np.zeros(self.n + 1, dtype=np.float32)


class WrongDtype(Good):
    def action_values(self, observation, feasible):
        return np.zeros(self.n, dtype=np.int64)


class NotAnArray(Good):
    def action_values(self, observation, feasible):
        return [0.0] * self.n


class SaveNotBytes(Good):
    def save(self):
        return "not bytes"


class RaisesInInit(Good):
    def __init__(self, spec, config):
        raise ValueError(f"bad config text {config!r}")


class RaisesInLearn(Good):
    def learn(self, transition):
        raise RuntimeError(f"boom in learn at category {transition.observation.category}")


class LearnReturnsValuesOnly(Good):
    def learn(self, transition):
        return np.zeros(self.n, dtype=np.float32)


class RaisesInBeginEpisode(Good):
    def begin_episode(self):
        raise KeyError("no episode state")


class Slow(Good):
    """Answers correctly, but takes 60 ms for each event: longer than a 50 Hz frame period."""

    def action_values(self, observation, feasible):
        import time

        time.sleep(0.06)
        return np.zeros(self.n, dtype=np.float32)
