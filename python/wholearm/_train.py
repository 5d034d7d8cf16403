"""Training and evaluation: :func:`train`, :class:`Trainer`, :func:`evaluate` and the
learned :class:`Policy`, with results as dicts and numpy structured arrays.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from . import _core
from ._scenario import OUTCOMES, ScenarioLike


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
