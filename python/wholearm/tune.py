"""Ray Tune: :func:`trainable`, a function trainable that trains a SARSA(λ) learner pass by
pass and reports the greedy policy's success and return after each pass, so that Tune's
search algorithms choose the learner settings and its schedulers (ASHA, median
stopping, PBT) stop or continue runs.

    from ray import tune
    import wholearm.tune

    tuner = tune.Tuner(
        tune.with_resources(wholearm.tune.trainable, {"cpu": 1}),
        param_space={
            "scenario": os.path.abspath("scenarios/single_arm_small_box.ron"),
            "episodes": 30,                       # passes per trial
            "alpha": tune.loguniform(0.05, 1.0),  # any wholearm.train override
            "lambda_": tune.uniform(0.5, 0.99),
            "tiles": tune.choice([4, 6, 8]),
        },
        tune_config=tune.TuneConfig(
            metric="success", mode="max", num_samples=16,
            scheduler=tune.schedulers.ASHAScheduler(grace_period=5),
        ),
    )
    best = tuner.fit().get_best_result().config

The config's keys: ``scenario`` (a path — absolute, since Tune runs trials in folders of
their own — or a dict from :func:`wholearm.load_scenario`), ``seed`` (default 0),
``threads`` (default 1: the trial's CPUs), ``checkpoint`` (default True: a checkpoint of
the policy after every pass, so that paused or perturbed trials continue exactly), and
any override :func:`wholearm.train` takes; ``episodes`` is the number of passes.

Each report holds ``pass``, ``success`` and ``return`` (the greedy policy over the test
points after the pass), ``timeout``, ``arms_touch`` and ``too_far`` (its failures),
``mean_steps``, and ``train_success``, ``train_return`` and ``train_secs`` of the pass's
training episodes. The figures after pass P equal those of ``wholearm.train(…,
episodes=N, eval_every=1)``'s curve at pass P, for any N ≥ P.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Any, Callable

from . import Policy, Trainer

def metrics(report: dict[str, Any]) -> dict[str, Any]:
    """The figures reported to Tune from one pass's report (see the module
    documentation)."""
    g = report["greedy"]
    return {
        "pass": report["pass"],
        "success": g["success_rate"],
        "return": g["mean_return"],
        "timeout": g["failures"]["timeout"],
        "arms_touch": g["failures"]["arms_touch"],
        "too_far": g["failures"]["too_far"],
        "mean_steps": g["mean_steps"],
        "train_success": report["train_success"],
        "train_return": report["train_return"],
        "train_secs": report["train_secs"],
    }


def run_passes(
    config: dict[str, Any],
    report: Callable[[dict[str, Any], Path | None], None],
    restore: Path | None = None,
) -> None:
    """The trainable's loop without Tune: trains ``config["episodes"]`` passes (the
    scenario's when not given) and calls ``report(metrics, checkpoint_dir)`` after each,
    ``checkpoint_dir`` a folder holding ``policy.bin`` and ``state.json`` (None when
    ``config["checkpoint"]`` is false; the folder is removed after the call). With
    ``restore`` (such a folder), continues from the pass it was written after."""
    cfg = dict(config)
    if "scenario" not in cfg:
        raise ValueError("config: `scenario` is required (a scenario file or dict)")
    scenario = cfg.pop("scenario")
    seed = int(cfg.pop("seed", 0))
    threads = int(cfg.pop("threads", 1))
    checkpoint = bool(cfg.pop("checkpoint", True))
    init, first = None, 0
    if restore is not None:
        state = json.loads((restore / "state.json").read_text())
        first = int(state["pass"])
        init = Policy.load(restore / "policy.bin", scenario=state["scenario"])
    trainer = Trainer(scenario, seed=seed, threads=threads, init=init, first_pass=first, **cfg)
    passes = trainer.scenario["learner"]["episodes"]
    for _ in range(first, passes):
        m = metrics(trainer.train_pass())
        if not checkpoint:
            report(m, None)
            continue
        with tempfile.TemporaryDirectory(prefix="wholearm-ckpt-") as d:
            ckpt = Path(d)
            policy = trainer.policy
            assert policy is not None  # trained at least one pass
            policy.save(ckpt / "policy.bin")
            state = {"pass": trainer.passes, "scenario": trainer.scenario}
            (ckpt / "state.json").write_text(json.dumps(state))
            report(m, ckpt)


def trainable(config: dict[str, Any]) -> None:
    """A Ray Tune function trainable (see the module documentation): reports after
    every pass with ``ray.tune.report``, with a checkpoint that ``ray.tune.get_checkpoint``
    restores."""
    from ray import tune

    def report(m: dict[str, Any], ckpt: Path | None) -> None:
        if ckpt is None:
            tune.report(m)
        else:
            tune.report(m, checkpoint=tune.Checkpoint.from_directory(str(ckpt)))

    restored = tune.get_checkpoint()
    if restored is None:
        run_passes(config, report)
        return
    with restored.as_directory() as d:
        run_passes(config, report, restore=Path(d))
