"""The Gymnasium vector environment: :class:`VectorEnv`, ``num_envs`` environments
stepped together by one Rust call per step.
"""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from . import _core
from ._scenario import ScenarioLike


def _as_actions(actions: Any, n: int, name: str = "actions") -> np.ndarray:
    a = np.asarray(actions)
    if a.dtype != np.int64:
        if a.dtype.kind not in "iu":
            raise TypeError(f"{name}: expected integer actions, got dtype {a.dtype}")
        a = a.astype(np.int64)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return a


#: Side of the images ``render()`` returns, px.
RENDER_SIZE = 400
#: Frames per second a video recorder plays ``render()`` images at (one per decision).
RENDER_FPS = 4


def _render_mode(mode: str | None) -> str | None:
    if mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode {mode!r}: wholearm renders \"rgb_array\" (or None)")
    return mode


class VectorEnv(gym.vector.VectorEnv):
    """``num_envs`` grasping environments stepped together in Rust.

    Args:
        scenario: path to a scenario file, or a dict from :func:`load_scenario`.
        num_envs: number of environments.
        seed: seed of the environments' random streams (``reset(seed=…)`` rebuilds).
        envs_per_world: environments packed into one physics world (1: each env exactly
            its own transitions; K > 1 is faster to build and step, and an env that
            reached its decision while a world-mate acts is held until ``step`` returns).
        timeout: ``"failure"`` or ``"truncate"`` overrides ``control.timeout``.
        copy: return fresh arrays from ``reset``/``step`` (default). ``False`` returns the
            extension's buffers themselves, overwritten by the next call (no copy).
        render_mode: ``"rgb_array"`` makes :meth:`render` return one
            ``(400, 400, 3)`` uint8 image per env (``None``: no rendering).
        noise: the world's uncertainty: ``"off"``, a noise file (e.g.
            ``scenarios/noise/moderate.ron``) or a dict of the scenario's ``noise``
            section (``{"start": [0.01, 0.01, 0.05], "actuator": 0.01}``); ``None``
            keeps the scenario's own section. Draws come from each env's seeded stream.

    Spaces: ``single_observation_space`` is ``Box(low, high, (obs_dim,), float32)`` with
    the feature bounds, ``observation_space`` its batch ``(num_envs, obs_dim)``;
    ``single_action_space`` is ``Discrete(27)``, ``action_space``
    ``MultiDiscrete([27] * num_envs)``. ``step`` takes any integer array of shape
    ``(num_envs,)``.

    ``step`` returns ``(obs, rewards, terminations, truncations, infos)``; ``infos`` is
    a dict of arrays (each with its ``_key`` mask, as Gymnasium's vector envs do):
    ``outcome`` (int8, -1 or an index into :data:`OUTCOMES`; mask: the envs whose
    episode ended), ``contacts`` (uint16, robot–object contact points at the decision)
    and ``closure`` (bool, whether they are in force closure). ``reset`` returns
    ``(obs, {})``. Autoreset is next-step (see the module documentation).
    """

    metadata: dict[str, Any] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": RENDER_FPS,
    }

    def __init__(
        self,
        scenario: ScenarioLike,
        num_envs: int = 1,
        seed: int = 0,
        envs_per_world: int = 1,
        timeout: str | None = None,
        copy: bool = True,
        render_mode: str | None = None,
        noise: str | os.PathLike[str] | dict[str, Any] | None = None,
    ) -> None:
        self.render_mode = _render_mode(render_mode)
        self._core = _core.BatchEnv(scenario, num_envs, seed, envs_per_world, timeout, noise)
        self.num_envs = self._core.num_envs
        self.copy = copy
        low, high = self._core.bounds()
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Discrete(self._core.num_actions)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = spaces.MultiDiscrete(
            np.full(self.num_envs, self._core.num_actions, dtype=np.int64)
        )
        self._all = np.ones(self.num_envs, dtype=bool)
        self._all.flags.writeable = False

    @property
    def scenario_name(self) -> str:
        """The scenario's ``name``."""
        return self._core.name

    @property
    def timeout(self) -> str:
        """The time-out semantics in force: ``"failure"`` or ``"truncate"``."""
        return self._core.timeout

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Resets every env: with ``seed``, rebuilds the batch with that seed (every env
        at its first start); without, each env moves on to its next start (the first
        starts right after construction). ``options`` takes no keys."""
        if options:
            raise ValueError(f"reset options: none are supported, got {sorted(options)}")
        super().reset(seed=seed)
        obs = self._core.reset(seed)
        return (obs.copy() if self.copy else obs), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One decision for every env: see the class documentation."""
        self._core.step(_as_actions(actions, self.num_envs))
        c = self._core
        obs, rew, term, trunc = c.obs, c.rewards, c.terminated, c.truncated
        outcome, contacts, closure = c.outcome, c.contacts, c.closure
        if self.copy:
            obs, rew, term, trunc = obs.copy(), rew.copy(), term.copy(), trunc.copy()
            outcome, contacts, closure = outcome.copy(), contacts.copy(), closure.copy()
        infos = {
            "outcome": outcome,
            "_outcome": term | trunc,
            "contacts": contacts,
            "_contacts": self._all,
            "closure": closure,
            "_closure": self._all,
        }
        return obs, rew, term, trunc, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        """With ``render_mode="rgb_array"``, every env's current state as a
        ``(400, 400, 3)`` uint8 image (a tuple, env order); ``None`` otherwise."""
        if self.render_mode is None:
            return None
        return tuple(self._core.render(i, RENDER_SIZE, RENDER_SIZE) for i in range(self.num_envs))

    def render_env(self, env: int = 0, width: int = 400, height: int = 400) -> np.ndarray:
        """Env ``env``'s current state as a ``(height, width, 3)`` uint8 image, whatever
        the render mode: torso, links (blue right arm, orange left), the object (green
        while its contacts are in force closure), contacts with their friction cones,
        table and test region."""
        return self._core.render(env, width, height)

    def stats(self) -> dict[str, int]:
        """The engine's counters since the last build: ``ticks``, ``env_steps``
        (physics steps of acting envs), ``decisions``, ``episodes`` and outcome
        counts."""
        return self._core.stats()

    def close_extras(self, **kwargs: Any) -> None:
        """Releases the engine (its worlds and threads)."""
        self._core = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        if self._core is None:
            return "VectorEnv(closed)"
        return f"VectorEnv({self._core.name}, num_envs={self.num_envs})"
