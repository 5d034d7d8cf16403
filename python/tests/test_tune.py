"""Training pass by pass (wholearm.Trainer) and the Ray Tune trainable built on it."""

from __future__ import annotations

import pytest

import wholearm
from wholearm import tune as wtune

from conftest import SMALL_BOX

try:
    from ray import tune as ray_tune
except ImportError:  # the Tune test below skips, saying so
    ray_tune = None

SETTINGS = {"episodes": 3, "case": "multiple", "test_region.grid": 4}


def test_pass_by_pass_equals_one_run():
    run = wholearm.train(SMALL_BOX, seed=4, eval_every=1, threads=1, **SETTINGS)
    t = wholearm.Trainer(SMALL_BOX, seed=4, threads=1, **SETTINGS)
    assert t.passes == 0 and t.policy is None
    assert t.scenario["learner"]["episodes"] == 3 and "episodes: 3" in t.config
    reports = [t.train_pass() for _ in range(3)]
    assert t.passes == 3
    # The Trainer's evaluations are learning-curve points: no hold test (a `train` run
    # hold-tests its last evaluation only).
    def unheld(summary):
        return {k: v for k, v in summary.items() if k not in ("hold_rate", "holds", "lift_rate")}

    for mine, theirs in zip(reports, run.curve):
        assert mine["pass"] == theirs["pass"]
        assert unheld(mine["greedy"]) == unheld(theirs["greedy"])
        assert mine["train_success"] == theirs["train_success"]
        assert mine["train_return"] == theirs["train_return"]
        assert mine["episodes"] == 6  # this pass's: the multiple case's six starts
    obs, _ = wholearm.VectorEnv(SMALL_BOX, num_envs=16).reset()
    assert (t.policy.act(obs) == run.policy.act(obs)).all()


def untimed(reports):
    """Reports without their wall times."""
    return [{k: v for k, v in m.items() if k != "train_secs"} for m in reports]


def test_run_passes_reports_and_restores_exactly(tmp_path):
    config = {"scenario": str(SMALL_BOX), "seed": 2, "alpha": 0.3, **SETTINGS}
    reports, saved = [], []

    def report(m, ckpt):
        reports.append(m)
        keep = tmp_path / f"ckpt-{m['pass']}"
        keep.mkdir()
        for f in ckpt.iterdir():
            (keep / f.name).write_bytes(f.read_bytes())
        saved.append(keep)

    wtune.run_passes(config, report)
    assert [m["pass"] for m in reports] == [1, 2, 3]
    run = wholearm.train(SMALL_BOX, seed=2, eval_every=1, alpha=0.3, **SETTINGS)
    for m, p in zip(reports, run.curve):
        assert m["success"] == p["greedy"]["success_rate"]
        assert m["return"] == p["greedy"]["mean_return"]
        assert m["timeout"] == p["greedy"]["failures"]["timeout"]
    # Continued from the checkpoint after pass 1 (as Tune does for a paused trial).
    resumed = []
    wtune.run_passes(config, lambda m, c: resumed.append(m), restore=saved[0])
    assert untimed(resumed) == untimed(reports[1:])
    unchecked = []
    wtune.run_passes({**config, "checkpoint": False}, lambda m, c: unchecked.append((m, c)))
    assert untimed(m for m, _ in unchecked) == untimed(reports)
    assert all(c is None for _, c in unchecked)
    with pytest.raises(ValueError, match="scenario"):
        wtune.run_passes({"episodes": 2}, report)
    with pytest.raises(TypeError, match="unknown argument `alfa`"):
        wtune.run_passes({"scenario": str(SMALL_BOX), "alfa": 0.1}, report)


@pytest.mark.skipif(ray_tune is None, reason="ray[tune] is not installed (pip install 'ray[tune]')")
def test_tune_drives_the_trainable(tmp_path):
    import ray

    ray.init(num_cpus=2, include_dashboard=False)
    try:
        tuner = ray_tune.Tuner(
            ray_tune.with_resources(wtune.trainable, {"cpu": 1}),
            param_space={
                "scenario": str(SMALL_BOX),
                "seed": 2,
                **SETTINGS,
                "alpha": ray_tune.grid_search([0.3, 0.9]),
            },
            tune_config=ray_tune.TuneConfig(metric="success", mode="max"),
            run_config=ray_tune.RunConfig(storage_path=str(tmp_path), name="t", verbose=0),
        )
        grid = tuner.fit()
    finally:
        ray.shutdown()
    assert len(grid) == 2 and not grid.errors
    for result in grid:
        alpha = result.config["alpha"]
        expected = []
        wtune.run_passes({"scenario": str(SMALL_BOX), "seed": 2, **SETTINGS, "alpha": alpha},
                         lambda m, c: expected.append(m), )  # fmt: skip
        history = result.metrics_dataframe
        assert list(history["pass"]) == [1, 2, 3]
        assert list(history["success"]) == [m["success"] for m in expected]
        assert list(history["return"]) == [m["return"] for m in expected]
        assert result.checkpoint is not None
    best = grid.get_best_result()
    assert best.metrics["success"] == max(r.metrics["success"] for r in grid)
