"""The Python package against the Rust it wraps: the same seed and actions give the same
trajectories as the Rust `BatchEnv`, the example binary and the `wholearm` command."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

import wholearm
from wholearm import _core

from conftest import LARGE_BOX, ROOT, SMALL_BOX

FIELDS = ("rewards", "terminated", "truncated", "outcome", "contacts", "closure")


def python_rollout(scenario, n, actions, seed=0, envs_per_world=1, timeout=None, reset_before=()):
    env = wholearm.VectorEnv(scenario, num_envs=n, seed=seed, envs_per_world=envs_per_world, timeout=timeout)
    resets = [env.reset()[0]]
    out = {k: [] for k in ("obs",) + FIELDS}
    for t, a in enumerate(actions):
        if t in reset_before:
            resets.append(env.reset()[0])
        obs, rew, term, trunc, info = env.step(a)
        for k, v in zip(("obs", "rewards", "terminated", "truncated"), (obs, rew, term, trunc)):
            out[k].append(v)
        for k in ("outcome", "contacts", "closure"):
            out[k].append(info[k])
    got = {k: np.stack(v) for k, v in out.items()}
    got["reset_obs"] = np.stack(resets)
    return got


@pytest.mark.parametrize(
    "scenario, n, k, timeout",
    [(SMALL_BOX, 16, 1, None), (LARGE_BOX, 12, 4, "failure")],
)
def test_same_seed_same_trajectories_as_rust_batch_env(scenario, n, k, timeout):
    steps = 300
    rng = np.random.default_rng(11)
    # Mostly the base action, so that episodes run long enough to grasp and end in
    # every way, with random actions mixed in.
    actions = np.where(rng.random((steps, n)) < 0.6, 0, rng.integers(0, 27, (steps, n))).astype(np.int64)
    reset_before = [120]
    ref = _core.reference_rollout(
        scenario, n, actions, seed=5, envs_per_world=k, timeout=timeout, reset_before=reset_before
    )
    got = python_rollout(scenario, n, actions, seed=5, envs_per_world=k, timeout=timeout, reset_before=reset_before)
    for key in ("reset_obs", "obs") + FIELDS:
        assert got[key].dtype == ref[key].dtype, key
        np.testing.assert_array_equal(got[key], ref[key], err_msg=key)
    # The comparison saw episodes end, and more than one way.
    ended = ref["outcome"][ref["outcome"] >= 0]
    assert ended.size > n
    assert len(set(ended.tolist())) >= 2


def test_reset_with_seed_equals_a_fresh_env():
    n, steps = 8, 40
    actions = np.random.default_rng(2).integers(0, 27, (steps, n))
    env = wholearm.VectorEnv(SMALL_BOX, num_envs=n, seed=1)
    env.reset()
    for a in actions[:17]:
        env.step(a)
    obs0, _ = env.reset(seed=9)
    a_traj = [obs0] + [env.step(a)[0] for a in actions]
    fresh = wholearm.VectorEnv(SMALL_BOX, num_envs=n, seed=9)
    b_traj = [fresh.reset()[0]] + [fresh.step(a)[0] for a in actions]
    np.testing.assert_array_equal(np.stack(a_traj), np.stack(b_traj))


def test_hand_policy_example_matches(hand_policy_bin):
    """`examples/hand_policy.rs` (the Rust batch API with a hand-written policy),
    re-implemented on VectorEnv: the same episodes, grasps and return."""
    rel = "scenarios/single_arm_small_box.ron"
    line = subprocess.run(
        [str(hand_policy_bin), rel], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()

    n = 100
    env = wholearm.VectorEnv(ROOT / rel, num_envs=n, seed=7)
    env.reset()
    actions = np.zeros(n, dtype=np.int64)
    episodes = goals = 0
    ret = np.zeros(n, dtype=np.float32)
    total = 0.0
    goal = wholearm.OUTCOMES.index("goal")
    while episodes < 300:
        _, rew, term, trunc, info = env.step(actions)
        for i in range(n):
            ret[i] += rew[i]  # float32, as the Rust accumulates
            if term[i] or trunc[i]:
                episodes += 1
                goals += int(info["outcome"][i] == goal)
                total += float(ret[i])
                ret[i] = 0.0
            actions[i] = 0 if info["contacts"][i] == 0 else 9  # shoulder holds, rest close
    mine = (
        f"{rel}: {episodes} episodes, {goals} grasps ({100.0 * goals / episodes:.1f}%), "
        f"mean undiscounted return {total / episodes:.2f}"
    )
    assert mine == line


def test_check_messages_match_the_cli(cli, tmp_path):
    good = SMALL_BOX.read_text()
    bad_syntax = tmp_path / "syntax.ron"
    bad_syntax.write_text(good.replace("robot:", "robot", 1))
    bad_field = tmp_path / "field.ron"
    bad_field.write_text(re.sub(r"mass: [0-9.]+", "mass: -1.0", good, count=1))
    missing = tmp_path / "missing.ron"
    for path, error in ((bad_syntax, ValueError), (bad_field, ValueError), (missing, FileNotFoundError)):
        r = subprocess.run([str(cli), "check", str(path)], capture_output=True, text=True)
        assert r.returncode != 0
        printed = r.stderr.strip().removeprefix("error: ")
        with pytest.raises(error) as e:
            wholearm.check(path)
        assert str(e.value) == printed
    ok = subprocess.run([str(cli), "check", str(SMALL_BOX)], capture_output=True, text=True, check=True)
    info = wholearm.check(SMALL_BOX)
    assert f"{info['actions']} actions, state dimension {info['state_dim']}" in ok.stdout


def test_evaluate_matches_the_cli(cli, tmp_path):
    for policy in ("base", "random"):
        out = tmp_path / policy
        subprocess.run(
            [str(cli), "eval", str(SMALL_BOX), "--policy", policy, "--seed", "3", "--out", str(out)],
            capture_output=True,
            check=True,
        )
        summary = json.loads((out / "summary.json").read_text())
        ev = wholearm.evaluate(SMALL_BOX, policy, seed=3)
        assert ev.summary == summary
        rows = (out / "episodes.csv").read_text().splitlines()
        assert rows[0].split(",") == list(ev.episodes.dtype.names)
        assert len(rows) - 1 == len(ev.episodes)
        for row, rec in zip(rows[1:], ev.episodes):
            cells = row.split(",")
            assert int(cells[0]) == rec["point"] and cells[4] == rec["outcome"]
            assert np.float32(cells[5]) == rec["return"] and int(cells[6]) == rec["steps"]
            assert cells[10] == rec["touchers"]


def test_step_rows_is_the_same_batch_api():
    """`BatchEnv.step_rows` (the benchmark's Rust loop) does the work of as many `step`
    calls: the same counters and the same last step."""
    n, steps = 12, 60
    actions = np.random.default_rng(5).integers(0, 27, (steps, n))
    a = wholearm.VectorEnv(LARGE_BOX, num_envs=n, seed=3, envs_per_world=4)
    b = wholearm.VectorEnv(LARGE_BOX, num_envs=n, seed=3, envs_per_world=4)
    a.reset()
    b.reset()
    for row in actions:
        last = a.step(row)
    b._core.step_rows(actions)
    assert a.stats() == b.stats() and a.stats()["episodes"] > 0
    np.testing.assert_array_equal(last[0], b._core.obs)
    np.testing.assert_array_equal(last[1], b._core.rewards)
    np.testing.assert_array_equal(last[4]["outcome"], b._core.outcome)
    with pytest.raises(ValueError, match=r"shape \(steps, 12\)"):
        b._core.step_rows(actions[:, :5])
    with pytest.raises(ValueError, match="27 is not an action"):
        b._core.step_rows(np.full((2, n), 27))
    assert a.stats() == b.stats()  # nothing was stepped


def test_bench_script_runs(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [sys.executable, str(ROOT / "python" / "bench.py"), "--envs", "16", "--steps", "4",
         "--repeats", "1", "--json", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "python VectorEnv.step" in r.stdout
    figures = json.loads(out.read_text())["best"]
    assert figures["rust"]["env_steps"] == figures["python"]["env_steps"] > 0
