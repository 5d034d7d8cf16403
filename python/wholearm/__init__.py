"""wholearm: whole-arm grasping in a batched planar simulator, from Python.

The simulation (bevy_ecs + rapier2d), the force-closure test and the SARSA(λ) learner
are Rust; this package puts them behind Gymnasium's interfaces and numpy:

* :class:`VectorEnv` — a ``gymnasium.vector.VectorEnv`` of ``num_envs`` environments
  stepped together by one Rust call per step (the GIL is released while the engine
  runs; results are copied into numpy arrays allocated once).
* :func:`make` / :class:`GraspEnv` — a single ``gymnasium.Env``, for people and checkers.
  Both are registered as ``"wholearm/Grasp-v0"`` (``gymnasium.make`` and
  ``gymnasium.make_vec``).
* :func:`load_scenario`, :func:`check` — scenario files (RON) as dicts; errors name the
  file, field and line:column exactly as ``wholearm check`` prints them.
* :func:`train`, :func:`evaluate`, :class:`Policy` — the trainer and the evaluation of
  the ``wholearm`` command, with results as dicts and numpy structured arrays;
  :class:`Trainer` trains pass by pass.
* :mod:`wholearm.sweep` — grids of scenarios × settings × seeds as Ray tasks
  (``python -m wholearm.sweep CONFIG``); :mod:`wholearm.tune` — a Ray Tune trainable.

Quick start::

    import wholearm, numpy as np
    env = wholearm.VectorEnv("scenarios/single_arm_small_box.ron", num_envs=256)
    obs, info = env.reset(seed=0)
    obs, rew, term, trunc, info = env.step(env.action_space.sample())
    run = wholearm.train("scenarios/single_arm_small_box.ron", episodes=10)
    print(run.summary["success_rate"], run.base["success_rate"])
    action = run.policy.act(obs[0])

**Observation** (per env, float32, ``obs_dim`` values): the active joint angles (right
arm first, rad), the object's x and y (m), its orientation θ wrapped into the scenario's
period (unless the scenario drops it) and, with ``features.time_left``, the share of
the action budget left. The observation space is a ``Box`` with the scenario's feature
bounds (``features.x``, ``features.y``, the joint limits, ``[0, period)``): the bounds
the learner's features cover. Observations can leave the box a little: a joint
pressed against its limit overshoots it by about a milliradian, and a pushed object can
leave the x/y bounds before it is out of reach (with random actions, about 2 in 10 000
observations are outside on some scenarios) — clip if your agent needs hard bounds.

**Action**: an integer in ``0..27`` (``3**joints``): per joint +Δ, 0 or −Δ, shoulder
most significant, 0 = every joint +Δ (the base policy). An action runs until the joints
settle; one step is one decision.

**Reward, termination, truncation**: the scenario's reward table. ``terminated`` for a
grasp in force closure, the object out of reach and the arms touching; for a time-out
(``control.action_cap`` actions) when the scenario's ``control.timeout`` is
``Failure`` (the default; reward ``rewards.timeout``), ``truncated`` when it is
``Truncate`` (a time limit; the contact reward). ``timeout="failure"|"truncate"``
overrides the file.

**Autoreset** (``metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP``): an env whose
episode ended returns its final observation with ``terminated``/``truncated`` set; at
the next ``step`` its action is ignored, it is reset to its next start and returns the
new episode's first observation with reward 0 and both flags clear.

**Starts**: env i starts at test point i mod 100 (row by row over the scenario's test
grid), then cycles through the test points; ``reset(seed=s)`` rebuilds the batch with
seed ``s``, every env back at its first start. The simulation is deterministic: the
same scenario, ``num_envs``, ``envs_per_world``, seed and actions give bit-identical
results, and equal those of the Rust ``wholearm::batch::BatchEnv``.
"""

from __future__ import annotations

# The modules and typing names the package namespace has held since its first version
# (``wholearm.np``, ``wholearm.gym``, …).
import json
import os
from pathlib import Path
from typing import Any, NamedTuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _core
from ._env import GraspEnv, make
from ._scenario import OUTCOMES, ScenarioLike, check, load_scenario
from ._train import Evaluation, Policy, Trainer, TrainResult, evaluate, train
from ._vector import RENDER_FPS, RENDER_SIZE, VectorEnv

__all__ = [
    "OUTCOMES",
    "Evaluation",
    "GraspEnv",
    "Policy",
    "TrainResult",
    "Trainer",
    "VectorEnv",
    "check",
    "evaluate",
    "load_scenario",
    "make",
    "train",
]

__version__: str = _core.__version__

# The package's classes and functions are documented, shown and pickled as
# ``wholearm.<name>``, the name they are used by.
for _name in __all__:
    if _name != "OUTCOMES":
        globals()[_name].__module__ = __name__
del _name


def _register() -> None:
    env_id = "wholearm/Grasp-v0"
    if env_id not in gym.registry:
        gym.register(
            id=env_id,
            entry_point="wholearm:GraspEnv",
            vector_entry_point="wholearm:VectorEnv",
            disable_env_checker=False,
        )


_register()
