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

#: Outcome names by code: ``infos["outcome"][i]`` is an index into this tuple, or -1
#: while env i's episode goes on.
OUTCOMES: tuple[str, ...] = tuple(_core.OUTCOMES)

#: A scenario: a path to a ``.ron`` file or a dict as :func:`load_scenario` returns.
ScenarioLike = Union[str, "os.PathLike[str]", dict]

_EPISODE_FIELDS = [
    ("point", np.int32),
    ("start_x", np.float32),
    ("start_y", np.float32),
    ("start_theta", np.float32),
    ("outcome", "U10"),
    ("return", np.float32),
    ("steps", np.int32),
    ("final_x", np.float32),
    ("final_y", np.float32),
    ("final_theta", np.float32),
    ("touchers", "U32"),
    # A goal's grasp quality and hold test (NaN / -1 where there is none: not a goal, or
    # not tested): episodes.csv leaves those cells empty.
    ("epsilon", np.float32),
    ("holds", np.int8),
    ("hold_displacement", np.float32),
    ("hold_rotation", np.float32),
    # The hold test's failing run (0: held) and the lift verdict (-1 / NaN where none).
    ("hold_failed_run", np.int8),
    ("lifts", np.int8),
    ("lift", np.float32),
    ("squeeze_shift", np.float32),
]


def _episodes(cols: dict[str, Any], extra: tuple[str, ...] = ()) -> np.ndarray:
    """Episode columns from the extension as a structured array (``episodes.csv``'s
    columns, ``outcome`` and ``touchers`` as text)."""
    fields = [(n, np.int32) for n in extra] + _EPISODE_FIELDS
    n = len(cols["point"])
    out = np.zeros(n, dtype=fields)
    for name, _ in fields:
        if name == "outcome":
            out[name] = [OUTCOMES[c] for c in cols["outcome"]]
        else:
            out[name] = cols[name]
    return out


def _as_actions(actions: Any, n: int, name: str = "actions") -> np.ndarray:
    a = np.asarray(actions)
    if a.dtype != np.int64:
        if a.dtype.kind not in "iu":
            raise TypeError(f"{name}: expected integer actions, got dtype {a.dtype}")
        a = a.astype(np.int64)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    return a


def load_scenario(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads and validates a scenario file; returns it as a dict (every section, with
    the defaults filled in). Enum values appear as serde spells them (``"Region"``,
    ``{"Box": {"half_extents": [...]}}``). The dict can be changed and passed wherever a
    scenario is taken; it is validated again there.

    Raises ``FileNotFoundError`` for a missing file and ``ValueError`` for a malformed or
    invalid one, with the message ``wholearm check`` prints (file, line:column or field,
    reason).
    """
    return json.loads(_core.scenario_json(path))


def check(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Checks a scenario file as ``wholearm check`` does; returns what it describes
    (``name``, ``links_per_arm``, ``actions``, ``state_dim``, ``test_points``,
    ``reach``) or raises ``ValueError`` with the CLI's message."""
    return _core.check(path)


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


class Policy:
    """A learned policy: the greedy actions of a trained SARSA(λ) learner.

    ``Policy.load(path)`` reads a ``policy.bin`` written by ``wholearm train`` (or by
    :meth:`save`); the scenario is the ``config.ron`` beside it unless ``scenario`` is
    given. :func:`train` returns one as ``TrainResult.policy``.
    """

    def __init__(self, core: _core.Policy) -> None:
        self._core = core

    @classmethod
    def load(
        cls, path: str | os.PathLike[str], scenario: ScenarioLike | None = None
    ) -> Policy:
        """Reads a policy file and checks that it fits the scenario."""
        return cls(_core.Policy.load(path, scenario))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Writes the policy file (atomically)."""
        self._core.save(path)

    def _obs(self, obs: Any) -> tuple[np.ndarray, bool]:
        x = np.ascontiguousarray(obs, dtype=np.float32)
        if x.ndim == 1:
            return x[None, :], True
        if x.ndim != 2:
            raise ValueError(
                f"obs: expected one observation ({self.obs_dim},) or a batch "
                f"(n, {self.obs_dim}), got shape {x.shape}"
            )
        return x, False

    def act(self, obs: Any) -> Any:
        """Greedy action of one observation (an ``int``) or of a batch
        (``(n, obs_dim)`` → int64 array of n)."""
        x, single = self._obs(obs)
        a = self._core.act(x)
        return int(a[0]) if single else a

    def q_values(self, obs: Any) -> np.ndarray:
        """Action values: ``(num_actions,)`` for one observation, ``(n, num_actions)``
        for a batch."""
        x, single = self._obs(obs)
        q = self._core.q_values(x)
        return q[0] if single else q

    @property
    def obs_dim(self) -> int:
        """Length of an observation."""
        return self._core.obs_dim

    @property
    def num_actions(self) -> int:
        """Number of actions."""
        return self._core.num_actions

    @property
    def name(self) -> str:
        """The label evaluations give it."""
        return self._core.name

    @property
    def scenario(self) -> dict[str, Any]:
        """The scenario it is for."""
        return json.loads(self._core.scenario_json())

    def __repr__(self) -> str:
        return f"Policy({self.name!r}, scenario={self._core.scenario_name!r})"


class Evaluation(NamedTuple):
    """What :func:`evaluate` returns."""

    #: The content of ``summary.json``: success rate, failures by mode, mean
    #: (discounted) return, mean actions per episode, …
    summary: dict[str, Any]
    #: One row per test point, ``episodes.csv``'s columns.
    episodes: np.ndarray


class TrainResult(NamedTuple):
    """What :func:`train` returns."""

    #: ``summary.json`` of the greedy policy after the last pass.
    summary: dict[str, Any]
    #: The same summary for the base policy (action 0 always).
    base: dict[str, Any]
    #: One dict per pass: ``pass``, ``episodes``, ``train_success``, ``train_return``,
    #: ``train_secs`` and ``greedy`` (a summary where one was evaluated, else None).
    curve: list[dict[str, Any]]
    #: The last greedy evaluation, one row per test point.
    episodes: np.ndarray
    #: Every training episode (``pass``, ``episode`` and the episode columns).
    train_episodes: np.ndarray
    #: The trained policy.
    policy: Policy
    #: The resolved scenario (overrides applied), RON text: ``config.ron``.
    config: str


def train(
    scenario: ScenarioLike,
    *,
    seed: int = 0,
    eval_every: int = 5,
    threads: int = 0,
    init: Policy | None = None,
    first_pass: int = 0,
    out: str | os.PathLike[str] | None = None,
    **overrides: Any,
) -> TrainResult:
    """Trains a SARSA(λ) policy on ``scenario``, exactly as ``wholearm train`` does.

    Keyword overrides change the scenario first (and are validated as the file is):
    any field of the ``learner`` section by name (``episodes``, ``envs``, ``tiles``,
    ``tilings``, ``hash_size``, ``gamma``, ``alpha``, ``adaptive_step``, ``traces``,
    ``epsilon``, ``case``, ``default_prior``, ``features``; ``envs=N``: N envs train the
    one learner side by side), the ``train`` flags' names
    ``lambda_``, ``prior``, ``timeout``, ``time_left``, ``region_starts``, or any field
    by its dotted path as a string key (``**{"control.action_cap": 20}``). Enum values
    in snake case (``case="single"``, ``traces="replacing"``,
    ``epsilon="inverse_t"``, ``epsilon=0.05`` for a constant).

    ``seed``, ``eval_every`` (greedy evaluation every N passes, and after the last),
    ``threads`` (0: every core), ``init`` (warm start) and ``first_pass`` are the CLI's
    options. With ``out``, writes ``policy.bin``, ``config.ron`` and ``summary.json``
    there (``Policy.load(out / "policy.bin")`` reads it back).

    The GIL is released while training runs.
    """
    r = _core.train(
        scenario,
        overrides,
        seed,
        eval_every,
        threads,
        None if init is None else init._core,
        first_pass,
    )
    result = TrainResult(
        summary=json.loads(r["summary"]),
        base=json.loads(r["base"]),
        curve=json.loads(r["passes"]),
        episodes=_episodes(r["episodes"]),
        train_episodes=_episodes(r["train_episodes"], extra=("pass", "episode")),
        policy=Policy(r["policy"]),
        config=r["config"],
    )
    if out is not None:
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "config.ron").write_text(result.config)
        result.policy.save(d / "policy.bin")
        (d / "summary.json").write_text(json.dumps(result.summary, indent=2))
    return result


class Trainer:
    """Training one pass at a time: each :meth:`train_pass` continues the run where the
    previous one stopped, so N passes give exactly what ``train(…, episodes=N,
    eval_every=1)`` gives, pass for pass (``wholearm.tune`` is built on it).

    Args:
        scenario: path or dict.
        seed, threads: as for :func:`train`.
        init, first_pass: continue a run from the policy saved after ``first_pass``
            passes.
        **overrides: the overrides :func:`train` takes; ``episodes`` only tells
            :attr:`scenario` how many passes are meant (nothing here stops at it).
    """

    def __init__(
        self,
        scenario: ScenarioLike,
        *,
        seed: int = 0,
        threads: int = 0,
        init: Policy | None = None,
        first_pass: int = 0,
        **overrides: Any,
    ) -> None:
        self._core = _core.Trainer(
            scenario, overrides, seed, threads, None if init is None else init._core, first_pass
        )

    def train_pass(self) -> dict[str, Any]:
        """Trains one pass and evaluates the greedy policy over the test points; returns
        the pass's report (``pass``, ``episodes`` and ``train_success``,
        ``train_return``, ``train_secs`` of this pass's training episodes, and
        ``greedy``, the evaluation's summary). The GIL is released meanwhile."""
        return json.loads(self._core.train_pass())

    @property
    def passes(self) -> int:
        """Passes trained so far (counting ``first_pass``)."""
        return self._core.passes

    @property
    def policy(self) -> Policy | None:
        """The greedy policy now (a copy), None before the first pass of a fresh run."""
        p = self._core.policy()
        return None if p is None else Policy(p)

    @property
    def scenario(self) -> dict[str, Any]:
        """The scenario trained on, overrides applied."""
        return json.loads(self._core.scenario_json())

    @property
    def config(self) -> str:
        """The same as RON text (``config.ron``)."""
        return self._core.config()


def evaluate(
    scenario: ScenarioLike,
    policy: str | Policy = "base",
    *,
    seed: int = 0,
    rotation: float | None = None,
    envs_per_world: int = 16,
    threads: int = 0,
) -> Evaluation:
    """Runs ``policy`` (``"base"``, ``"random"`` or a :class:`Policy`) once from every
    test point, as ``wholearm eval`` does (16 envs per world by default, every env bit
    for bit as alone); returns the summary and the episodes. ``rotation`` (rad)
    overrides the test region's object rotation."""
    p = policy._core if isinstance(policy, Policy) else policy
    text, cols = _core.evaluate(scenario, p, seed, rotation, envs_per_world, threads)
    return Evaluation(summary=json.loads(text), episodes=_episodes(cols))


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
