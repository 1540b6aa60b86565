"""``Learner``: what a learner written in Python implements.

``engram train S.mcap --learner python:module:Class`` (and ``learner.name =
"python:module:Class"`` in a pipeline config) runs ``module.Class`` in CPython embedded by the
learner plugin ``libengram_python_learner.so`` (``plugins/python-learner``), through the same
learner ABI as any Rust or C learner: offline training, the policy bundle, ``engram eval`` and
the live policy node.

The methods are those of the Rust SDK's ``Learner`` trait (``plugins/sdk/src/learner.rs``), one
for one. Subclassing ``Learner`` is optional: the plugin needs the five methods (and
``__init__(spec, config)``), nothing else; the plugin does not import this package.

What the plugin passes:

- ``spec``: ``n_actions`` (values are this long, at most 32), ``n_categories`` (an
  observation's ``category`` is below it), ``vector_len`` (an observation's ``vector`` length),
  ``seed`` (seed every random choice from it).
- ``config``: the learner config text the user gave (``--learner-config F`` / ``--set
  learner.k=v`` for ``engram train``, ``learner.config`` in a pipeline config), verbatim, in
  your own format; empty means defaults.
- ``observation``: ``category`` (int, the winning ARAVQ model vector) and ``vector``
  (``float32[vector_len]``, that model vector).
- ``feasible``: an int, bit ``k`` set when action ``k`` is possible now.
- ``transition``: ``observation``, ``feasible``, ``action`` (the action executed), ``reward``
  (the reward that followed), ``terminal`` (the episode ended with this step).

How the host calls it: offline (``engram train``), per replayed episode ``begin_episode()``
then ``learn(transition)`` for each event step in order; every so often ``save()`` and, in a
second learner, ``load(bytes)`` then ``begin_episode`` + ``action_values`` over the episodes to
estimate the learning curve; the kept learner's ``save()`` bytes go into the bundle. Live
(``engram eval``, ``engram run --policy``): ``load(bundle bytes)``, then per episode
``begin_episode()`` and ``action_values`` at every ARAVQ event. Calls on one learner never
overlap; several learners may live in one process (``--seeds K``), so keep no global state.

Checks, before any episode: the module imports, the class exists and has the five methods,
``__init__`` succeeds, and a probe — ``begin_episode()``, one ``action_values`` (category 0, a
zero vector, every action feasible) and ``save()`` — returns the right types. Every later
return is checked the same way. Any exception is the call's error with its traceback:
``engram`` prints it, naming the method, and exits 1.

Where the module is found: ``sys.path`` is the current directory, ``PYTHONPATH``, the standard
library, and the site-packages of the venv in ``VIRTUAL_ENV`` (an activated venv: install numpy
or torch there). ``print`` goes to stderr.
"""

from typing import Any, Tuple

import numpy as np


class Learner:
    """Base class of a Python learner; override every method but ``__init__``'s storing.

    ``spec`` and ``config`` are kept as ``self.spec`` and ``self.config``.
    """

    def __init__(self, spec: Any, config: str) -> None:
        """Creates a learner for ``spec`` from the config text ``config`` (yours to parse;
        empty means defaults). Raise (``ValueError``) on a bad config: the user sees it before
        any episode."""
        self.spec = spec
        self.config = config

    def begin_episode(self) -> None:
        """Resets the per-episode state (recurrent activations, history, traces)."""
        raise NotImplementedError("begin_episode")

    def action_values(self, observation: Any, feasible: int) -> np.ndarray:
        """Advances the state by ``observation`` and returns one value per action: a 1-D numpy
        array of ``spec.n_actions`` float32 (or float64). Does not learn. The host takes the
        best feasible action (after lowering the values of actions the training data never
        took in that situation)."""
        raise NotImplementedError("action_values")

    def learn(self, transition: Any) -> Tuple[np.ndarray, float]:
        """Advances the state by ``transition.observation``, learns from the step, and returns
        ``(values, td_error)``: the action values computed at that observation (as
        ``action_values`` returns them) and the TD error of the update this call completed
        (0.0 when none did)."""
        raise NotImplementedError("learn")

    def save(self) -> bytes:
        """Everything needed to continue (weights, config, spec) as ``bytes``, in your own
        format; ``load`` of a fresh learner of the same spec and config must then act the
        same."""
        raise NotImplementedError("save")

    def load(self, checkpoint: bytes) -> None:
        """Restores what ``save`` wrote (raise on bytes that are not yours)."""
        raise NotImplementedError("load")
