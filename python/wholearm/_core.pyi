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
    ) -> None: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]:
        """Resets every env (with `seed`: rebuilds with it); returns the `obs` buffer."""
    def step(self, actions: npt.NDArray[np.int64]) -> None:
        """One decision per env; releases the GIL; fills the buffers. `ValueError` for a
        wrong length or an action out of range, before anything is stepped."""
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

def scenario_json(scenario: _Scenario) -> str: ...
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
    envs_per_world: int = 1,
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
def rust_bench(
    scenario: _Scenario,
    num_envs: int,
    actions: npt.NDArray[np.int64],
    seed: int = 0,
    envs_per_world: int = 1,
) -> dict[str, float | int]:
    """The Rust batch API stepped through `actions` by a Rust loop, timed."""
