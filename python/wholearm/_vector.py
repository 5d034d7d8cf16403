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


def _autoreset_mode(mode: str | AutoresetMode) -> AutoresetMode:
    try:
        return mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
    except ValueError:
        names = ", ".join(repr(m.value) for m in AutoresetMode)
        raise ValueError(f"autoreset_mode {mode!r}: one of {names}") from None


def _reset_mask(mask: Any, n: int) -> np.ndarray:
    """Checks ``options["reset_mask"]`` as Gymnasium's own vector envs do."""
    if not isinstance(mask, np.ndarray):
        raise TypeError(f"`options['reset_mask']` must be a numpy array, got {type(mask)}")
    if mask.shape != (n,):
        raise ValueError(f"`options['reset_mask']` must have shape `({n},)`, got {mask.shape}")
    if mask.dtype != np.bool_:
        raise TypeError(f"`options['reset_mask']` must have `dtype=np.bool_`, got {mask.dtype}")
    if not mask.any():
        raise ValueError(
            "`options['reset_mask']` must contain a boolean array with at least one True "
            f"value, got reset_mask={mask}"
        )
    return mask


def _infos(
    outcome: np.ndarray,
    contacts: np.ndarray,
    closure: np.ndarray,
    ended: np.ndarray,
    shown: np.ndarray,
) -> dict[str, np.ndarray]:
    """A step's infos in Gymnasium's vector form: ``outcome`` masked by ``ended``,
    ``contacts`` and ``closure`` by ``shown``."""
    return {
        "outcome": outcome,
        "_outcome": ended,
        "contacts": contacts,
        "_contacts": shown,
        "closure": closure,
        "_closure": shown,
    }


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
        autoreset_mode: Gymnasium's autoreset mode (an ``AutoresetMode`` or its value),
            declared in ``metadata["autoreset_mode"]``. ``"NextStep"`` (default): an env
            whose episode ended is reset at the next ``step``, its action ignored, and
            returns the new first observation with reward 0. ``"SameStep"``: it is reset
            within the step that ended it; ``step`` returns the new first observation,
            and ``infos["final_obs"]`` (an object array, ``None`` elsewhere) and
            ``infos["final_info"]`` (``outcome``, ``contacts``, ``closure``) the ended
            episode's last. ``"Disabled"``: nothing is reset by ``step``; reset ended envs
            with ``reset(options={"reset_mask": mask})`` before the next ``step`` (which
            refuses otherwise). In every mode a reset env's first action is the next
            ``step``'s, and ``reset_mask`` resets just the envs it marks.
        batch_size: the asynchronous mode's batch (:meth:`recv` returns at most this
            many envs; default ``num_envs``).
        noise: the world's uncertainty: ``"off"``, a noise file (e.g.
            ``scenarios/noise/moderate.ron``) or a dict of the scenario's ``noise``
            section (``{"start": [0.01, 0.01, 0.05], "actuator": 0.01}``); ``None``
            keeps the scenario's own section. Draws come from each env's seeded stream.

    Spaces: ``single_observation_space`` is ``Box(low, high, (obs_dim,), float32)`` with
    the feature bounds, ``observation_space`` its batch ``(num_envs, obs_dim)``;
    ``single_action_space`` is ``Discrete(27)``, ``action_space``
    ``MultiDiscrete([27] * num_envs)``. ``step`` takes any integer array of shape
    ``(num_envs,)``.

    With one env per world an env's trajectory under a given action sequence is the same
    in every autoreset mode (the reset is the same, and the resetting step of next-step
    mode moves nothing).

    ``step`` returns ``(obs, rewards, terminations, truncations, infos)``; ``infos`` is
    a dict of arrays (each with its ``_key`` mask, as Gymnasium's vector envs do):
    ``outcome`` (int8, -1 or an index into :data:`OUTCOMES`; mask: the envs whose
    episode ended), ``contacts`` (uint16, robot–object contact points at the decision)
    and ``closure`` (bool, whether they are in force closure). ``reset`` returns
    ``(obs, {})``. Autoreset is next-step unless ``autoreset_mode`` says otherwise.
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
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        batch_size: int | None = None,
    ) -> None:
        self.render_mode = _render_mode(render_mode)
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self._core = _core.BatchEnv(scenario, num_envs, seed, envs_per_world, timeout, noise)
        self.num_envs = self._core.num_envs
        self.batch_size = self.num_envs if batch_size is None else int(batch_size)
        if not 1 <= self.batch_size <= self.num_envs:
            raise ValueError(f"batch_size {batch_size}: 1 to num_envs ({self.num_envs})")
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
        self._none = np.zeros(self.num_envs, dtype=bool)
        self._none.flags.writeable = False
        # Disabled autoreset: the envs that ended and have not been reset since.
        self._ended = np.zeros(self.num_envs, dtype=bool)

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
        starts right after construction). ``options={"reset_mask": mask}`` (a bool array
        of shape ``(num_envs,)``, at least one set) resets only the marked envs, ended or
        not, each to its next start, and moves no other env: their rows of the returned
        observations are their current ones. ``reset_mask`` takes no ``seed`` (a seed
        rebuilds every env). No other option is known."""
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:
            raise ValueError(
                f"reset options: only 'reset_mask' is supported, got {sorted(options)}"
            )
        if mask is not None:
            mask = _reset_mask(mask, self.num_envs)
            if seed is not None:
                raise ValueError(
                    "reset(seed=…) rebuilds every env; it cannot be combined with "
                    "options['reset_mask']"
                )
            obs = self._core.reset_envs(mask)
            self._ended[mask] = False
            return (obs.copy() if self.copy else obs), {}
        super().reset(seed=seed)
        obs = self._core.reset(seed)
        self._ended[:] = False
        return (obs.copy() if self.copy else obs), {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One decision for every env: see the class documentation."""
        a = _as_actions(actions, self.num_envs)
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._ended.any():
            waiting = np.flatnonzero(self._ended).tolist()
            raise RuntimeError(
                f"envs {waiting} ended and were not reset: with autoreset_mode "
                "Disabled, call reset(options={'reset_mask': mask}) before the next step"
            )
        self._core.step(a)
        c = self._core
        obs, rew, term, trunc = c.obs, c.rewards, c.terminated, c.truncated
        outcome, contacts, closure = c.outcome, c.contacts, c.closure
        ended = term | trunc
        if mode == AutoresetMode.SAME_STEP and ended.any():
            rows = np.flatnonzero(ended)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in rows:
                final_obs[i] = obs[i].copy()
            final_info = _infos(outcome.copy(), contacts.copy(), closure.copy(), ended, ended)
            # The reset writes the observation buffer only.
            obs = self._core.reset_envs(ended)
            stepped = ~ended
            obs, rew, term, trunc, outcome, contacts, closure = self._fresh(
                obs, rew, term, trunc, outcome, contacts, closure
            )
            infos = {
                "final_obs": final_obs,
                "_final_obs": ended,
                "final_info": final_info,
                "_final_info": ended,
                **_infos(outcome, contacts, closure, self._none, stepped),
            }
            return obs, rew, term, trunc, infos
        if mode == AutoresetMode.DISABLED:
            self._ended |= ended
        obs, rew, term, trunc, outcome, contacts, closure = self._fresh(
            obs, rew, term, trunc, outcome, contacts, closure
        )
        return obs, rew, term, trunc, _infos(outcome, contacts, closure, ended, self._all)

    def _fresh(self, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        """The extension's buffers, copied unless ``copy=False``."""
        return tuple(a.copy() for a in arrays) if self.copy else arrays

    def async_reset(self) -> None:
        """Starts the asynchronous mode (as EnvPool's ``async_reset``): resets every env
        (each to its next start, the first ones right after construction) and makes all
        of them ready; :meth:`recv` then returns them, ``batch_size`` at a time."""
        self._core.async_reset()
        self._ended[:] = False

    def send(self, actions: Any, env_ids: Any) -> None:
        """Asynchronous mode: gives ``actions[j]`` to env ``env_ids[j]``; each must be an
        env :meth:`recv` handed back since it last acted. Nothing runs until
        :meth:`recv`. An env whose episode ended is reset by its action instead (the
        action ignored, next-step autoreset). ``ValueError`` for bad ids, actions or
        lengths, an env in flight or with a result not received, before anything is
        sent."""
        ids = np.asarray(env_ids)
        if ids.dtype.kind not in "iu":
            raise TypeError(f"env_ids: expected integer ids, got dtype {ids.dtype}")
        ids = ids.astype(np.int64, copy=False).reshape(-1)
        self._core.send(_as_actions(actions, ids.shape[0]), ids)

    def recv(
        self,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Asynchronous mode: runs the envs sent actions to their next decision points and
        returns up to ``batch_size`` ready envs, those whose simulated time is earliest
        (ties by id), as ``(obs, rewards, terminations, truncations, infos)`` rows of
        those envs, ``infos["env_id"]`` their ids (and ``outcome``, ``contacts``,
        ``closure`` as in :meth:`step`). Every env keeps its own clock (physics steps),
        so the order is the one a pool of envs running side by side would report, and it
        depends only on the calls made; with one env per world an env's results are
        those :meth:`step` gives it for the same actions."""
        ids = self._core.recv(self.batch_size)
        c = self._core
        term, trunc = c.terminated[ids], c.truncated[ids]
        infos = {
            "env_id": ids,
            "outcome": c.outcome[ids],
            "_outcome": term | trunc,
            "contacts": c.contacts[ids],
            "closure": c.closure[ids],
        }
        return c.obs[ids], c.rewards[ids], term, trunc, infos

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
