"""Throughput of wholearm from Python next to the Rust batch API, in the same run.

    python python/bench.py [--scenario FILE] [--envs 4096] [--steps 40] [--repeats 3]

Both sides step the same batch (scenario, envs, envs-per-world, seed) through the same
random actions, drawn up front: the Rust side in a Rust loop over
`wholearm::batch::BatchEnv::step` (`_core.rust_bench`), the Python side through
`wholearm.VectorEnv.step` (one call per step for the whole batch, results copied into
fresh numpy arrays as Gymnasium's default). A third line draws the actions inside the
loop (`rng.integers`, as an agent would). The runs alternate (Rust, Python, Python with
sampling, Rust, …) so that load from other processes hits every side alike; the best
repeat of each is reported, and the engine's counters must agree (the same work).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

import wholearm
from wholearm import _core

ROOT = Path(__file__).resolve().parents[1]


def python_run(scenario, n, k, seed, actions, sample):
    env = wholearm.VectorEnv(scenario, num_envs=n, seed=seed, envs_per_world=k)
    env.reset()
    rng = np.random.default_rng(seed)
    a_count = env.single_action_space.n
    t0 = time.perf_counter()
    if sample:
        for _ in range(len(actions)):
            env.step(rng.integers(0, a_count, size=n))
    else:
        for a in actions:
            env.step(a)
    secs = time.perf_counter() - t0
    s = env.stats()
    env.close()
    return {"seconds": secs, "decisions": s["decisions"], "env_steps": s["env_steps"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "single_arm_small_box.ron"))
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--envs-per-world", type=int, default=1)
    ap.add_argument("--steps", type=int, default=40, help="steps (decisions per env) per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    n, k = args.envs, args.envs_per_world
    probe = wholearm.VectorEnv(args.scenario, num_envs=1)
    actions = np.random.default_rng(args.seed).integers(
        0, probe.single_action_space.n, size=(args.steps, n), dtype=np.int64
    )
    name = probe.scenario_name
    probe.close()

    runs: dict[str, list[dict]] = {"rust": [], "python": [], "python+sampling": []}
    for _ in range(args.repeats):
        runs["rust"].append(_core.rust_bench(args.scenario, n, actions, args.seed, k))
        runs["python"].append(python_run(args.scenario, n, k, args.seed, actions, False))
        runs["python+sampling"].append(python_run(args.scenario, n, k, args.seed, actions, True))
    r, p = runs["rust"][0], runs["python"][0]
    assert (r["decisions"], r["env_steps"]) == (p["decisions"], p["env_steps"]), (r, p)

    threads = os.environ.get("RAYON_NUM_THREADS", str(os.cpu_count()))
    print(
        f"scenario {name}: {n} envs, K = {k}, {args.steps} steps x {args.repeats} repeats, "
        f"{threads} threads, random actions"
    )
    print(f"{'':<26}{'env-steps/s':>14}{'decisions/s':>14}{'ms/step':>10}{'vs rust':>9}")
    best = {kind: min(v, key=lambda x: x["seconds"]) for kind, v in runs.items()}
    rust_rate = best["rust"]["env_steps"] / best["rust"]["seconds"]
    labels = {
        "rust": "rust BatchEnv loop",
        "python": "python VectorEnv.step",
        "python+sampling": "python + rng.integers",
    }
    for kind, b in best.items():
        rate = b["env_steps"] / b["seconds"]
        print(
            f"{labels[kind]:<26}{rate:>14,.0f}{b['decisions'] / b['seconds']:>14,.0f}"
            f"{1000 * b['seconds'] / args.steps:>10.2f}{rate / rust_rate:>9.3f}"
        )


if __name__ == "__main__":
    main()
