"""Gymnasium 1.x's three autoreset modes and ``reset_mask``: each mode's rules, and one
env's trajectory the same in all three (one env per world)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import wholearm

from conftest import SMALL_BOX

N = 6
STEPS = 160


def _actions(seed: int, n: int, length: int) -> np.ndarray:
    """Per-env action sequences, indexed by the env's own decision count."""
    return np.random.default_rng(seed).integers(0, 27, size=(n, length))


def _run(mode: AutoresetMode, steps: int = STEPS) -> tuple[list[list[tuple]], int]:
    """Drives `N` envs in `mode`, env i taking its own next action whenever it acts, and
    returns every env's stream of events: ("step", obs, reward, terminated, truncated)
    and ("start", obs) for each episode's first observation; and the episodes ended."""
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=N, autoreset_mode=mode)
    obs, _ = env.reset(seed=3)
    seqs = _actions(7, N, 2 * steps)
    used = np.zeros(N, dtype=np.int64)
    events: list[list[tuple]] = [[("start", obs[i].copy())] for i in range(N)]
    pending = np.zeros(N, dtype=bool)  # next-step mode: resets at this step
    ended_total = 0
    for _ in range(steps):
        acts = seqs[np.arange(N), used]
        obs, rew, term, trunc, info = env.step(acts)
        ended = term | trunc
        ended_total += int(ended.sum())
        for i in range(N):
            if mode == AutoresetMode.NEXT_STEP and pending[i]:
                # The resetting step: the action is ignored, reward 0, flags clear.
                assert rew[i] == 0.0 and not term[i] and not trunc[i]
                assert not info["_outcome"][i]
                events[i].append(("start", obs[i].copy()))
                continue
            used[i] += 1
            final = info["final_obs"][i] if mode == AutoresetMode.SAME_STEP and ended[i] else obs[i]
            events[i].append(("step", np.array(final), rew[i], term[i], trunc[i]))
            if ended[i] and mode == AutoresetMode.SAME_STEP:
                events[i].append(("start", obs[i].copy()))
        if mode == AutoresetMode.NEXT_STEP:
            pending = ended
        if mode == AutoresetMode.DISABLED and ended.any():
            obs, info = env.reset(options={"reset_mask": ended})
            assert info == {}
            for i in np.flatnonzero(ended):
                events[i].append(("start", obs[i].copy()))
    env.close()
    return events, ended_total


def _same(a: tuple, b: tuple) -> bool:
    if a[0] != b[0] or len(a) != len(b):
        return False
    return np.array_equal(a[1], b[1]) and all(x == y for x, y in zip(a[2:], b[2:]))


def test_every_mode_declares_itself_and_bad_modes_are_refused():
    for mode in AutoresetMode:
        env = wholearm.VectorEnv(SMALL_BOX, num_envs=2, autoreset_mode=mode)
        assert env.metadata["autoreset_mode"] is mode
        assert env.autoreset_mode is mode
        by_value = wholearm.VectorEnv(SMALL_BOX, num_envs=2, autoreset_mode=mode.value)
        assert by_value.metadata["autoreset_mode"] is mode
    # The class keeps its default; instances do not share their metadata.
    assert wholearm.VectorEnv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
    with pytest.raises(ValueError, match="autoreset_mode 'sometimes'"):
        wholearm.VectorEnv(SMALL_BOX, num_envs=2, autoreset_mode="sometimes")


def test_one_env_runs_the_same_trajectory_in_every_mode():
    nxt, ended_n = _run(AutoresetMode.NEXT_STEP)
    same, ended_s = _run(AutoresetMode.SAME_STEP)
    off, ended_d = _run(AutoresetMode.DISABLED)
    assert ended_s >= N and ended_d == ended_s  # several episodes end per env
    for i in range(N):
        # Next-step mode spends a step on each reset: compare the common prefix.
        k = min(len(nxt[i]), len(same[i]))
        assert k > 20
        assert all(_same(a, b) for a, b in zip(nxt[i][:k], same[i][:k])), f"env {i}"
        assert len(off[i]) == len(same[i])
        assert all(_same(a, b) for a, b in zip(off[i], same[i])), f"env {i}"


def test_same_step_rules():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=N, autoreset_mode="SameStep")
    env.reset(seed=1)
    ref = wholearm.VectorEnv(SMALL_BOX, num_envs=N)  # next-step, same seed and actions
    ref.reset(seed=1)
    rng = np.random.default_rng(0)
    seen = 0
    for _ in range(120):
        acts = rng.integers(0, 27, size=N)
        obs, rew, term, trunc, info = env.step(acts)
        r_obs, r_rew, r_term, r_trunc, r_info = ref.step(acts)
        ended = term | trunc
        # Up to the first reset the two modes are one and the same run.
        np.testing.assert_array_equal(rew, r_rew)
        np.testing.assert_array_equal(term, r_term)
        np.testing.assert_array_equal(trunc, r_trunc)
        if not ended.any():
            np.testing.assert_array_equal(obs, r_obs)
            assert "final_obs" not in info
            continue
        seen += 1
        np.testing.assert_array_equal(info["_final_obs"], ended)
        np.testing.assert_array_equal(info["_final_info"], ended)
        fi = info["final_info"]
        for i in range(N):
            if ended[i]:
                np.testing.assert_array_equal(info["final_obs"][i], r_obs[i])
                assert fi["outcome"][i] == r_info["outcome"][i] >= 0
                assert fi["_outcome"][i] and fi["_contacts"][i] and fi["_closure"][i]
                # The new episode's first observation: the arm back at zero.
                np.testing.assert_array_equal(obs[i, :3], 0.0)
                assert not info["_contacts"][i] and not info["_closure"][i]
            else:
                assert info["final_obs"][i] is None
                np.testing.assert_array_equal(obs[i], r_obs[i])
                assert info["_contacts"][i]
        assert not info["_outcome"].any()
        # Next-step mode shows the same first observations one step later.
        r_obs2 = ref.step(acts)[0]
        np.testing.assert_array_equal(obs[ended], r_obs2[ended])
        break
    assert seen == 1, "an episode ended within 120 steps"


def test_disabled_mode_refuses_to_step_an_ended_env_until_it_is_reset():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=N, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=2)
    rng = np.random.default_rng(5)
    for _ in range(200):
        obs, rew, term, trunc, info = env.step(rng.integers(0, 27, size=N))
        ended = term | trunc
        if ended.any():
            break
    else:
        pytest.fail("no episode ended in 200 steps")
    final = obs.copy()
    with pytest.raises(RuntimeError, match="reset_mask"):
        env.step(np.zeros(N, dtype=np.int64))
    # The refused step moved nothing: the reset gives the ended envs their next start
    # and leaves every other row as it was.
    obs2, info2 = env.reset(options={"reset_mask": ended})
    assert info2 == {}
    np.testing.assert_array_equal(obs2[~ended], final[~ended])
    np.testing.assert_array_equal(obs2[ended, :3], 0.0)
    env.step(np.zeros(N, dtype=np.int64))


def test_reset_mask_resets_only_the_marked_envs_mid_episode():
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=4)
    first, _ = env.reset(seed=0)
    hold = np.full(4, 13, dtype=np.int64)  # every joint holds: no episode ends
    for _ in range(3):
        obs, *_ = env.step(hold if _ else np.zeros(4, dtype=np.int64))
    obs = obs.copy()
    mask = np.array([False, True, False, True])
    new, info = env.reset(options={"reset_mask": mask})
    assert info == {}
    np.testing.assert_array_equal(new[~mask], obs[~mask])
    np.testing.assert_array_equal(new[mask, :3], 0.0)
    # Each marked env moved on to its next start: not its first one again.
    assert not np.array_equal(new[mask, 3:5], first[mask, 3:5])
    # The next step takes every env's action, the reset envs' first one included.
    after, rew, *_ = env.step(np.zeros(4, dtype=np.int64))
    assert not np.array_equal(after[mask, :3], new[mask, :3])


@pytest.mark.parametrize(
    "mask, error, message",
    [
        ([True, False], TypeError, "numpy array"),
        (np.array([True, False, True]), ValueError, "shape"),
        (np.array([1, 0]), TypeError, "dtype"),
        (np.array([False, False]), ValueError, "at least one True"),
    ],
)
def test_bad_reset_masks_are_refused(mask, error, message):
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=2)
    env.reset(seed=0)
    with pytest.raises(error, match=message):
        env.reset(options={"reset_mask": mask})
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=1, options={"reset_mask": np.array([True, False])})


def test_make_vec_passes_the_mode_through():
    for mode in ("NextStep", "SameStep", "Disabled"):
        venv = gym.make_vec(
            "wholearm/Grasp-v0",
            num_envs=3,
            vectorization_mode="vector_entry_point",
            scenario=str(SMALL_BOX),
            autoreset_mode=mode,
        )
        assert isinstance(venv, wholearm.VectorEnv)
        assert venv.metadata["autoreset_mode"] is AutoresetMode(mode)
        venv.reset(seed=0)
        venv.step(venv.action_space.sample())
        venv.close()
    # Gymnasium's own vectoriser over the single env honours the mode too.
    sync = gym.make_vec(
        "wholearm/Grasp-v0",
        num_envs=2,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        scenario=str(SMALL_BOX),
    )
    assert sync.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    sync.reset(seed=0)
    sync.step(sync.action_space.sample())
    sync.close()
