"""Throughput of wholearm from Python next to the Rust batch API, in the same run.

    python python/bench.py [--scenario FILE] [--envs 4096] [--steps 40] [--repeats 3]

Both sides step the same batch (scenario, envs, envs per world, seed) through the same
random actions, drawn up front, from a fresh `BatchEnv` built and reset outside the
timing: the **Rust** side in a Rust loop over `wholearm::batch::BatchEnv::step`
(`BatchEnv.step_rows`, GIL released, no Python in the loop), the **Python** side through
`wholearm.VectorEnv.step` (one call per step for the whole batch, results copied into
fresh numpy arrays, Gymnasium's default). A third line draws the actions inside the
loop (`action_space.sample()`, as an agent would), and a fourth runs the asynchronous
mode (`batch_size` = envs / 4, `send`/`recv`, each env taking its own column of the same
actions). The runs alternate (Rust, Python,
Python with sampling, Rust, …) so that load from other processes hits every side
alike; the best repeat of each is reported, with its wall rate, the CPU the process used
(`cores`: CPU time / wall time) and its rate per CPU-second, and the engine's counters
must agree (the same work). Build the extension with `maturin develop --release` first.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import wholearm

ROOT = Path(__file__).resolve().parents[1]


def timed(f) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    f()
    return time.perf_counter() - w, time.process_time() - c


def one_run(kind: str, scenario: str, n: int, k: int, seed: int, actions: np.ndarray) -> dict:
    batch = max(1, n // 4) if kind == "async" else None
    env = wholearm.VectorEnv(scenario, num_envs=n, seed=seed, envs_per_world=k, batch_size=batch)
    env.reset()
    if kind == "async":
        steps = len(actions)

        def loop():
            env.async_reset()
            used = np.zeros(n, dtype=np.int64)
            while True:
                *_, info = env.recv()
                ids = info["env_id"]
                if ids.size == 0:
                    break
                go = ids[used[ids] < steps]
                if go.size:
                    env.send(actions[used[go], go], go)
                    used[go] += 1

        wall, cpu = timed(loop)
    elif kind == "rust":
        wall, cpu = timed(lambda: env._core.step_rows(actions))
    elif kind == "python":

        def loop():
            for a in actions:
                env.step(a)

        wall, cpu = timed(loop)
    else:
        env.action_space.seed(seed)

        def loop():
            for _ in range(len(actions)):
                env.step(env.action_space.sample())

        wall, cpu = timed(loop)
    s = env.stats()
    env.close()
    return {"seconds": wall, "cpu": cpu, "decisions": s["decisions"], "env_steps": s["env_steps"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(ROOT / "scenarios" / "single_arm_small_box.ron"))
    ap.add_argument("--envs", type=int, default=4096)
    ap.add_argument("--envs-per-world", type=int, default=1)
    ap.add_argument("--steps", type=int, default=40, help="steps (decisions per env) per repeat")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", help="also write the figures to this file")
    args = ap.parse_args()

    n, k = args.envs, args.envs_per_world
    probe = wholearm.VectorEnv(args.scenario, num_envs=1)
    actions = np.random.default_rng(args.seed).integers(
        0, probe.single_action_space.n, size=(args.steps, n), dtype=np.int64
    )
    name = probe.scenario_name
    probe.close()

    kinds = ("rust", "python", "python+sampling", "async")
    load0 = os.getloadavg()
    runs: dict[str, list[dict]] = {kind: [] for kind in kinds}
    for _ in range(args.repeats):
        for kind in kinds:
            runs[kind].append(one_run(kind, args.scenario, n, k, args.seed, actions))
    load1 = os.getloadavg()
    r, p, a = runs["rust"][0], runs["python"][0], runs["async"][0]
    assert (r["decisions"], r["env_steps"]) == (p["decisions"], p["env_steps"]), (r, p)
    # The same actions per env: at one env per world, the same work in the async mode.
    if k == 1:
        assert (a["decisions"], a["env_steps"]) == (r["decisions"], r["env_steps"]), (r, a)

    threads = os.environ.get("RAYON_NUM_THREADS", str(os.cpu_count()))
    print(
        f"scenario {name}: {n} envs, K = {k}, {args.steps} steps x {args.repeats} repeats, "
        f"{threads} threads, random actions; load average {load0[0]:.1f} -> {load1[0]:.1f}"
    )
    print(
        f"{'':<28}{'env-steps/s':>13}{'decisions/s':>13}{'ms/step':>9}{'cores':>7}"
        f"{'steps/cpu-s':>13}{'vs rust':>9}{'per cpu-s':>11}"
    )
    best = {kind: min(v, key=lambda x: x["seconds"]) for kind, v in runs.items()}
    rust = best["rust"]
    rust_rate, rust_cpu_rate = rust["env_steps"] / rust["seconds"], rust["env_steps"] / rust["cpu"]
    labels = {
        "rust": "rust BatchEnv::step loop",
        "python": "python VectorEnv.step",
        "python+sampling": "python + action_space.sample",
        "async": "python send/recv, batch n/4",
    }
    figures = {}
    for kind, b in best.items():
        rate, cpu_rate = b["env_steps"] / b["seconds"], b["env_steps"] / b["cpu"]
        figures[kind] = {
            **b,
            "env_steps_per_s": rate,
            "decisions_per_s": b["decisions"] / b["seconds"],
            "env_steps_per_cpu_s": cpu_rate,
            "vs_rust": rate / rust_rate,
            "vs_rust_per_cpu_s": cpu_rate / rust_cpu_rate,
        }
        print(
            f"{labels[kind]:<28}{rate:>13,.0f}{b['decisions'] / b['seconds']:>13,.0f}"
            f"{1000 * b['seconds'] / args.steps:>9.1f}{b['cpu'] / b['seconds']:>7.2f}"
            f"{cpu_rate:>13,.0f}{rate / rust_rate:>9.3f}{cpu_rate / rust_cpu_rate:>11.3f}"
        )
    if args.json:
        meta = {"scenario": name, "envs": n, "envs_per_world": k, "steps": args.steps,
                "repeats": args.repeats, "threads": threads, "load": [load0[0], load1[0]]}  # fmt: skip
        Path(args.json).write_text(json.dumps({**meta, "best": figures, "runs": runs}, indent=2))


if __name__ == "__main__":
    main()
