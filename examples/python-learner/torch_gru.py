"""A recurrent Q-learner in PyTorch: ``--learner python:torch_gru:GruQ``.

A GRU reads the event sequence (the category one-hot and the model vector, per ARAVQ event)
and a linear head gives one Q value per action. ``learn`` steps the GRU forward without
gradients (the values it returns) and keeps the episode; at the episode's terminal step it
replays the whole episode through the GRU with gradients (backpropagation through time) and
takes one Adam step on the squared one-step Q-learning error over the feasible actions (the
targets from a copy of the network, updated every ``target_every`` episodes). Offline,
``engram train`` replays the 12 recorded episodes over and over, so every iteration budget is
episodes × their events.

Config (``--set learner.hidden=16``; ``key = value`` lines): ``hidden`` (GRU units, default 16),
``lr`` (Adam, default 0.01), ``gamma`` (default 0.95), ``target_every`` (episodes, default 10).

Needs ``torch`` (the CPU wheel is enough) in the venv engram's plugin uses (``VIRTUAL_ENV``)::

    pip install torch --index-url https://download.pytorch.org/whl/cpu
    bash examples/python-learner/run.sh torch_gru:GruQ
"""

import io

import numpy as np
import torch
from torch import nn

try:
    from engram import Learner
except ImportError:  # pragma: no cover
    Learner = object

DEFAULTS = {"hidden": 16, "lr": 0.01, "gamma": 0.95, "target_every": 10}


def parse_config(text):
    config = dict(DEFAULTS)
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        key, sep, value = (part.strip() for part in line.partition("="))
        if not sep or key not in DEFAULTS:
            raise ValueError(
                f"torch_gru config line {number}: {line!r}: expected `key = value`, key one of "
                f"{sorted(DEFAULTS)}"
            )
        config[key] = type(DEFAULTS[key])(float(value))
    return config


class Net(nn.Module):
    def __init__(self, n_inputs, hidden, n_actions):
        super().__init__()
        self.gru = nn.GRU(n_inputs, hidden, batch_first=True)
        self.head = nn.Linear(hidden, n_actions)

    def forward(self, x, h=None):
        out, h = self.gru(x, h)
        return self.head(out), h


class GruQ(Learner):
    """A GRU Q-network trained per episode by BPTT on one-step Q-learning targets."""

    def __init__(self, spec, config):
        self.spec = spec
        self.config = parse_config(config)
        torch.manual_seed(spec.seed)
        self.n_inputs = spec.n_categories + spec.vector_len
        self.net = Net(self.n_inputs, self.config["hidden"], spec.n_actions)
        self.target = Net(self.n_inputs, self.config["hidden"], spec.n_actions)
        self.target.load_state_dict(self.net.state_dict())
        self.optimizer = torch.optim.Adam(self.net.parameters(), lr=self.config["lr"])
        self.episodes = 0
        self.begin_episode()

    def _input(self, observation):
        x = np.zeros(self.n_inputs, dtype=np.float32)
        x[observation.category] = 1.0
        x[self.spec.n_categories :] = observation.vector
        return x

    def _step(self, x):
        with torch.no_grad():
            q, self.h = self.net(torch.from_numpy(x).view(1, 1, -1), self.h)
        return q.view(-1).numpy().astype(np.float32)

    def begin_episode(self):
        self.h = None
        self.inputs, self.masks, self.actions, self.rewards = [], [], [], []

    def action_values(self, observation, feasible):
        return self._step(self._input(observation))

    def learn(self, transition):
        x = self._input(transition.observation)
        values = self._step(x)
        n = self.spec.n_actions
        self.inputs.append(x)
        self.masks.append([bool((transition.feasible >> a) & 1) for a in range(n)])
        self.actions.append(transition.action)
        self.rewards.append(transition.reward)
        td = 0.0
        if transition.terminal:
            td = self._train_episode()
        return values, td

    def _train_episode(self):
        x = torch.from_numpy(np.stack(self.inputs)).unsqueeze(0)
        q, _ = self.net(x)
        q = q.squeeze(0)
        with torch.no_grad():
            qt, _ = self.target(x)
            qt = qt.squeeze(0).masked_fill(~torch.tensor(self.masks), -1e9)
            best_next = torch.zeros(len(self.inputs))
            best_next[:-1] = qt[1:].max(dim=1).values
        rewards = torch.tensor(self.rewards)
        targets = rewards + self.config["gamma"] * best_next
        taken = q.gather(1, torch.tensor(self.actions).view(-1, 1)).view(-1)
        loss = ((targets - taken) ** 2).mean()
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.episodes += 1
        if self.episodes % self.config["target_every"] == 0:
            self.target.load_state_dict(self.net.state_dict())
        return float((targets - taken).detach()[-1])

    def save(self):
        buffer = io.BytesIO()
        torch.save({"config": self.config, "net": self.net.state_dict()}, buffer)
        return buffer.getvalue()

    def load(self, checkpoint):
        state = torch.load(io.BytesIO(checkpoint), weights_only=True)
        if state["config"]["hidden"] != self.config["hidden"]:
            raise ValueError(
                f"checkpoint for hidden = {state['config']['hidden']}, this learner has "
                f"hidden = {self.config['hidden']}"
            )
        self.net.load_state_dict(state["net"])
        self.target.load_state_dict(state["net"])
        self.begin_episode()
