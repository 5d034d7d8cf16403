"""The single Gymnasium environment: :class:`GraspEnv` and :func:`make`."""

from __future__ import annotations

import os
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _core
from ._scenario import OUTCOMES, ScenarioLike
from ._vector import RENDER_FPS, RENDER_SIZE, _render_mode


class GraspEnv(gym.Env):
    """One grasping environment (``wholearm.make``; ``gymnasium.make("wholearm/Grasp-v0",
    scenario=…)``).

    The same environment as one env of :class:`VectorEnv`, under ``gymnasium.Env``'s
    contract: call ``reset`` after an episode ends. ``step`` returns
    ``(obs, reward, terminated, truncated, info)`` with ``info`` holding ``outcome``
    (the outcome's name, or ``None``), ``contacts`` and ``closure``. Each ``reset``
    without a seed moves to the next test point; ``reset(seed=s)`` starts over at test
    point 0.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": RENDER_FPS}

    def __init__(
        self,
        scenario: ScenarioLike,
        seed: int = 0,
        timeout: str | None = None,
        render_mode: str | None = None,
        noise: str | os.PathLike[str] | dict[str, Any] | None = None,
    ) -> None:
        self.render_mode = _render_mode(render_mode)
        self._core = _core.BatchEnv(scenario, 1, seed, 1, timeout, noise)
        low, high = self._core.bounds()
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Discrete(self._core.num_actions)
        self._action = np.zeros(1, dtype=np.int64)

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Starts an episode (see the class documentation)."""
        if options:
            raise ValueError(f"reset options: none are supported, got {sorted(options)}")
        super().reset(seed=seed)
        return self._core.reset(seed)[0].copy(), {}

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Takes one action (an integer in ``0..num_actions``)."""
        if isinstance(action, (bool, np.bool_)) or not isinstance(
            action, (int, np.integer)
        ):
            a = np.asarray(action)
            if a.shape != () or a.dtype.kind not in "iu":
                raise TypeError(f"action: expected an integer, got {action!r}")
            action = a.item()
        self._action[0] = action
        c = self._core
        c.step(self._action)
        code = int(c.outcome[0])
        info = {
            "outcome": OUTCOMES[code] if code >= 0 else None,
            "contacts": int(c.contacts[0]),
            "closure": bool(c.closure[0]),
        }
        return (
            c.obs[0].copy(),
            float(c.rewards[0]),
            bool(c.terminated[0]),
            bool(c.truncated[0]),
            info,
        )


    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``, the current state as a ``(400, 400, 3)``
        uint8 image (torso, links, object — green in force closure — contacts with
        their friction cones, table, test region); ``None`` otherwise."""
        if self.render_mode is None:
            return None
        return self._core.render(0, RENDER_SIZE, RENDER_SIZE)


def make(scenario: ScenarioLike, **kwargs: Any) -> GraspEnv:
    """One :class:`GraspEnv` of ``scenario`` (keywords: ``seed``, ``timeout``,
    ``render_mode``, ``noise``)."""
    return GraspEnv(scenario, **kwargs)
