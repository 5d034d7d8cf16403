"""Type stubs of the Rust extension `wholearm._core` (python/src). Use the `wholearm`
package; this module is its low-level half."""

import os
from typing import Any, Final

import numpy as np
import numpy.typing as npt

__version__: Final[str]
#: Outcome names by code (int8 codes in `BatchEnv.outcome`; -1 = none).
OUTCOMES: Final[list[str]]

_Scenario = str | os.PathLike[str] | dict[str, Any]

class BatchEnv:
    """`wholearm::batch::BatchEnv` with numpy buffers, allocated once, that every
    `reset` and `step` overwrites."""

    def __init__(
        self,
        scenario: _Scenario,
        num_envs: int,
        seed: int = 0,
        envs_per_world: int = 1,
        timeout: str | None = None,
        noise: str | os.PathLike[str] | dict[str, Any] | None = None,
    ) -> None: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]:
        """Resets every env (with `seed`: rebuilds with it); returns the `obs` buffer."""
    def async_reset(self) -> None:
        """Resets every env and makes all of them ready (asynchronous mode)."""
    def send(self, actions: npt.NDArray[np.int64], env_ids: npt.NDArray[np.int64]) -> None:
        """Gives each listed env its action; nothing runs until `recv`."""
    def recv(self, batch_size: int) -> npt.NDArray[np.int64]:
        """Runs the sent envs to their decisions; returns up to `batch_size` ready ids,
        earliest first; fills the buffers (read at those ids)."""
    def reset_envs(self, mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.float32]:
        """Sends the marked envs to their next episode (ended or not) without stepping
        any env; returns the `obs` buffer (other rows, and every other buffer, keep the
        last step's values). `ValueError` for a wrong length."""
    def step(self, actions: npt.NDArray[np.int64]) -> None:
        """One decision per env; releases the GIL; fills the buffers. `ValueError` for a
        wrong length or an action out of range, before anything is stepped."""
    def step_rows(self, actions: npt.NDArray[np.int64]) -> None:
        """One step per row of `actions` (`steps × num_envs`) in a Rust loop, GIL
        released (the benchmark's Rust side); the buffers get the last step's results."""
    @property
    def num_envs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def num_actions(self) -> int: ...
    @property
    def envs_per_world(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def timeout(self) -> str: ...
    @property
    def name(self) -> str: ...
    def scenario_json(self) -> str: ...
    def bounds(self) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    def stats(self) -> dict[str, int]: ...
    @property
    def obs(self) -> npt.NDArray[np.float32]: ...
    @property
    def rewards(self) -> npt.NDArray[np.float32]: ...
    @property
    def terminated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def truncated(self) -> npt.NDArray[np.bool_]: ...
    @property
    def outcome(self) -> npt.NDArray[np.int8]: ...
    @property
    def contacts(self) -> npt.NDArray[np.uint16]: ...
    @property
    def closure(self) -> npt.NDArray[np.bool_]: ...
    def render(self, env: int = 0, width: int = 400, height: int = 400) -> npt.NDArray[np.uint8]:
        """Env ``env``'s current state as a ``(height, width, 3)`` uint8 RGB image."""
        ...

class Policy:
    """A trained SARSA(λ) learner's greedy policy."""

    @staticmethod
    def load(path: str | os.PathLike[str], scenario: _Scenario | None = None) -> Policy: ...
    def save(self, path: str | os.PathLike[str]) -> None: ...
    def act(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.int64]: ...
    def q_values(self, obs: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def num_actions(self) -> int: ...
    @property
    def name(self) -> str: ...
    @property
    def scenario_name(self) -> str: ...
    def scenario_json(self) -> str: ...

class Trainer:
    """Training one pass per call, each continuing the run exactly."""

    def __init__(
        self,
        scenario: _Scenario,
        overrides: dict[str, Any] | None = None,
        seed: int = 0,
        threads: int = 0,
        init: Policy | None = None,
        first_pass: int = 0,
    ) -> None: ...
    def train_pass(self) -> str:
        """One pass and a greedy evaluation; the pass's report as JSON text."""
    @property
    def passes(self) -> int: ...
    def policy(self) -> Policy | None: ...
    def config(self) -> str: ...
    def scenario_json(self) -> str: ...

def scenario_json(scenario: _Scenario, overrides: dict[str, Any] | None = None) -> str:
    """The validated scenario (overrides applied) as JSON text."""
def check(path: str | os.PathLike[str]) -> dict[str, Any]: ...
def train(
    scenario: _Scenario,
    overrides: dict[str, Any] | None = None,
    seed: int = 0,
    eval_every: int = 5,
    threads: int = 0,
    init: Policy | None = None,
    first_pass: int = 0,
) -> dict[str, Any]: ...
def evaluate(
    scenario: _Scenario,
    policy: str | Policy,
    seed: int = 0,
    rotation: float | None = None,
    envs_per_world: int = 16,
    threads: int = 0,
) -> tuple[str, dict[str, Any]]: ...
def reference_rollout(
    scenario: _Scenario,
    num_envs: int,
    actions: npt.NDArray[np.int64],
    seed: int = 0,
    envs_per_world: int = 1,
    timeout: str | None = None,
    reset_before: list[int] = ...,
) -> dict[str, npt.NDArray[Any]]:
    """The Rust `BatchEnv` stepped through `actions` in plain Rust: the reference the
    tests compare `VectorEnv` with."""
def sweep_train(
    scenario: _Scenario, seed: int, eval_every: int, threads: int, key: str
) -> tuple[str, bytes]:
    """One seed's training as a sweep task: the run as JSON text (with `key`) and the
    policy file's bytes."""
def sweep_base(scenario: _Scenario, threads: int, key: str) -> str:
    """The base policy's evaluation as a sweep task result (JSON text with `key`)."""
def sweep_result_key(text: str) -> str:
    """The key inside a task result; `ValueError` for text that is not one."""
def sweep_write(
    out: str | os.PathLike[str], scenario: _Scenario, base: str, runs: list[str]
) -> tuple[str, str]:
    """Writes a `wholearm sweep` folder from task results; returns the table and
    `sweep.json`'s text."""
