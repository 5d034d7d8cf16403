"""Scenarios, errors, training, evaluation and policies."""

from __future__ import annotations

import json

import numpy as np
import pytest

import wholearm

from conftest import LARGE_BOX, SMALL_BOX


def test_load_scenario_round_trips():
    sc = wholearm.load_scenario(SMALL_BOX)
    assert sc["name"] and sc["robot"]["active_arms"] == "Right"
    assert sc["learner"]["case"] in ("Single", "Multiple", "Region")
    # A dict is a scenario wherever one is taken, and a changed one is used.
    env = wholearm.VectorEnv(sc, num_envs=2)
    assert env.scenario_name == sc["name"]
    assert wholearm.load_scenario(SMALL_BOX) == json.loads(json.dumps(sc))
    info = wholearm.check(SMALL_BOX)
    assert info["actions"] == 27 and info["state_dim"] == 6 and info["test_points"] == 100


def test_malformed_scenarios_raise(tmp_path):
    good = SMALL_BOX.read_text()
    syntax = tmp_path / "syntax.ron"
    syntax.write_text(good.replace("robot:", "robot", 1))
    with pytest.raises(ValueError, match=r"syntax\.ron:\d+:\d+: "):
        wholearm.load_scenario(syntax)
    with pytest.raises(ValueError, match=r"syntax\.ron:\d+:\d+: "):
        wholearm.VectorEnv(syntax)
    invalid = tmp_path / "invalid.ron"
    invalid.write_text(good.replace("mass: 0.5", "mass: -0.5", 1))
    with pytest.raises(ValueError, match=r"invalid\.ron: field `object\.mass`: "):
        wholearm.check(invalid)
    with pytest.raises(FileNotFoundError, match="missing.ron: cannot read"):
        wholearm.load_scenario(tmp_path / "missing.ron")
    sc = wholearm.load_scenario(SMALL_BOX)
    sc["object"]["mass"] = -1.0
    with pytest.raises(ValueError, match=r"scenario dict: field `object\.mass`"):
        wholearm.VectorEnv(sc)
    sc = wholearm.load_scenario(SMALL_BOX)
    sc["robot"]["wings"] = 2
    with pytest.raises(ValueError, match="unknown field `wings`"):
        wholearm.VectorEnv(sc)
    sc = wholearm.load_scenario(SMALL_BOX)
    sc["physics"]["dt"] = float("nan")
    with pytest.raises(ValueError, match="JSON"):
        wholearm.VectorEnv(sc)


def test_bad_train_arguments_raise():
    with pytest.raises(TypeError, match="unknown argument `tiless`"):
        wholearm.train(SMALL_BOX, tiless=4)
    with pytest.raises(ValueError, match="argument `tiles`"):
        wholearm.train(SMALL_BOX, tiles="four")
    with pytest.raises(ValueError, match="learner.gamma"):
        wholearm.train(SMALL_BOX, gamma=1.5)
    with pytest.raises(ValueError, match="argument `case`"):
        wholearm.train(SMALL_BOX, case="everywhere")
    with pytest.raises(TypeError, match="unknown argument `control.nope`"):
        wholearm.train(SMALL_BOX, **{"control.nope": 1})
    with pytest.raises(ValueError, match="threads"):
        wholearm.train(SMALL_BOX, threads=10**6)
    with pytest.raises(ValueError, match="unknown policy"):
        wholearm.evaluate(SMALL_BOX, "greedy")
    with pytest.raises(ValueError, match="rotation"):
        wholearm.evaluate(SMALL_BOX, "base", rotation=float("inf"))


def test_evaluate_base_policy():
    ev = wholearm.evaluate(SMALL_BOX, "base")
    s = ev.summary
    assert s["policy"] == "base" and s["episodes"] == 100 == len(ev.episodes)
    assert 0.0 <= s["success_rate"] <= 1.0
    assert s["successes"] == int((ev.episodes["outcome"] == "goal").sum())
    assert np.isclose(s["mean_steps"], ev.episodes["steps"].mean())
    assert list(ev.episodes["point"]) == list(range(100))
    assert set(ev.episodes["outcome"]) <= set(wholearm.OUTCOMES)


def test_short_training_beats_the_base_policy(tmp_path):
    # Fifteen passes of the default region case (36 starts each) on the dual-arm box,
    # whose goal is a grasp that holds (`hold.goal: Held`): the greedy policy's mean
    # return is far above the base policy's, which presses on until its arms touch.
    run = wholearm.train(LARGE_BOX, episodes=15, eval_every=5, out=tmp_path / "run")
    assert run.summary["mean_return"] > run.base["mean_return"] + 10
    assert run.summary["success_rate"] > run.base["success_rate"]
    assert run.base["policy"] == "base" and run.summary["policy"] == "sarsa-region"
    assert [p["pass"] for p in run.curve] == list(range(1, 16))
    assert [p["greedy"] is not None for p in run.curve] == [p % 5 == 0 for p in range(1, 16)]
    assert run.curve[-1]["greedy"] == run.summary
    region = wholearm.load_scenario(LARGE_BOX)["training"]["region"]
    assert len(run.train_episodes) == 15 * region
    assert list(run.train_episodes["pass"]) == sorted(run.train_episodes["pass"])
    assert "episodes: 15" in run.config

    # The returned policy is the one evaluated: evaluating it again gives the summary.
    again = wholearm.evaluate(LARGE_BOX, run.policy)
    for k in ("success_rate", "successes", "failures", "mean_return", "mean_steps"):
        assert again.summary[k] == run.summary[k], k
    # Field by field: NaN (no ε, no hold test) equals NaN there, not in a whole record.
    for name in run.episodes.dtype.names:
        np.testing.assert_array_equal(again.episodes[name], run.episodes[name])

    # Saved and loaded (config.ron beside the file), it acts the same.
    loaded = wholearm.Policy.load(tmp_path / "run" / "policy.bin")
    assert loaded.obs_dim == 9 and loaded.num_actions == 27
    obs, _ = wholearm.VectorEnv(LARGE_BOX, num_envs=64).reset()
    np.testing.assert_array_equal(loaded.act(obs), run.policy.act(obs))
    assert isinstance(loaded.act(obs[0]), int)
    q = loaded.q_values(obs)
    assert q.shape == (64, 27)
    np.testing.assert_array_equal(np.argmax(q, axis=1), loaded.act(obs))
    with pytest.raises(ValueError, match="length 9"):
        loaded.act(np.zeros((2, 6), dtype=np.float32))
    with pytest.raises(ValueError, match="does not fit"):
        wholearm.evaluate(SMALL_BOX, loaded)
    with pytest.raises(FileNotFoundError):
        wholearm.Policy.load(tmp_path / "nothing.bin")
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not a policy")
    with pytest.raises(ValueError, match="not a wholearm policy file"):
        wholearm.Policy.load(bad, scenario=LARGE_BOX)
    lone = tmp_path / "lone" / "policy.bin"
    lone.parent.mkdir()
    lone.write_bytes((tmp_path / "run" / "policy.bin").read_bytes())
    with pytest.raises(ValueError, match="config.ron"):
        wholearm.Policy.load(lone)
    assert wholearm.Policy.load(lone, scenario=LARGE_BOX).act(obs[0]) == loaded.act(obs[0])
    with pytest.raises(ValueError, match="does not fit"):
        wholearm.Policy.load(lone, scenario=SMALL_BOX)


def test_overrides_take_the_cli_spellings():
    run = wholearm.train(
        SMALL_BOX,
        episodes=1,
        case="single",
        traces="replacing",
        epsilon=0.1,
        lambda_=0.5,
        prior=2.0,
        timeout="failure",
        eval_every=0,
        **{"control.action_cap": 20},
    )
    cfg = run.config
    for text in ("case: Single", "traces: Replacing", "epsilon: Constant(0.1)", "lambda: 0.5",
                 "default_prior: 2.0", "timeout: Failure", "action_cap: 20"):
        assert text in cfg, text
    assert len(run.curve) == 1 and run.curve[0]["greedy"] == run.summary
    # Warm start: training on from the learned policy.
    more = wholearm.train(SMALL_BOX, episodes=1, case="single", init=run.policy, first_pass=1)
    assert more.curve[0]["pass"] == 2


def test_many_envs_train_one_learner_the_same_at_any_thread_count(tmp_path):
    # Six multiple-case starts dealt out among three envs that share the one learner.
    args = dict(episodes=1, case="multiple", envs=3, eval_every=0, **{"control.action_cap": 12})
    one = wholearm.train(SMALL_BOX, threads=1, **args)
    two = wholearm.train(SMALL_BOX, threads=2, **args)
    assert "envs: 3" in one.config
    assert one.summary == two.summary
    one.policy.save(tmp_path / "one.bin")
    two.policy.save(tmp_path / "two.bin")
    assert (tmp_path / "one.bin").read_bytes() == (tmp_path / "two.bin").read_bytes()
    # The episodes in the run's order, whatever env ran them.
    assert list(one.train_episodes["episode"]) == list(range(6))
