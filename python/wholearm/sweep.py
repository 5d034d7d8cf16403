"""Grids of training runs on Ray: ``python -m wholearm.sweep CONFIG`` (or ``wholearm-sweep``).

A grid is scenarios × learner settings × seeds. Every (scenario, setting, seed) is one
task: a call into the Rust trainer (``wholearm sweep``'s training of that seed, on its own
``threads``), and every (scenario, setting) has one more task, the base policy's
evaluation. The tasks run as Ray tasks — on a local Ray started for the sweep
(``ray.init()``), or on the cluster ``RAY_ADDRESS`` (or ``--address``) names — or one by
one in this process with ``--sequential``. Results do not depend on where or in which
order tasks run: the same configuration gives the same numbers as running each
``wholearm sweep`` (or :func:`wholearm.train`) one after the other on one machine.

Each (scenario, setting) gets the folder ``wholearm sweep`` writes, built by the same
code (the ``wholearm-lab`` crate, through the extension)::

    OUT/<scenario stem>/<setting>/
        config.ron  base/  seed-S/ (summary.json, episodes.csv, curve.csv,
        train_episodes.csv, policy.bin)  sweep.csv  sweep_curve.csv  sweep.json
        sweep_success.svg  sweep_return.svg

and the grid as a whole ``OUT/grid.csv`` (one row per (scenario, setting): mean ± 95 %
CI over the seeds beside the base policy), ``OUT/grid.json`` (every ``sweep.json``),
``OUT/tasks.csv`` (every task: status, attempts, seconds, host, error) and a copy of the
configuration. A finished task leaves ``task.json`` in its folder (``seed-S/`` or
``base/``); running the same command again resumes: tasks whose result is there (for the
same scenario, settings, seed and ``eval_every``) are read back, the others run.

A task that fails is retried once; one that fails again is reported (stderr,
``tasks.csv``), its (scenario, setting) is left without aggregate, and the command exits
with status 1 — nothing is dropped silently.

The configuration is TOML (or JSON with a ``.json`` name)::

    scenarios = ["../scenarios/single_arm_small_box.ron"]  # relative to this file
    seeds = "0..10"           # A..B (B excluded), A..=B, or a list [0, 4, 9]
    eval_every = 5            # greedy evaluation every N passes (0: after the last only)
    threads = 1               # threads of each task (its Ray CPUs)
    out = "grid-out"          # optional, relative to this file (default runs/<config stem>)

    [overrides]               # every setting: any `wholearm.train` override
    episodes = 20

    [grid]                    # the product of these lists ...
    case = ["single", "multiple"]
    tiles = [4, 8]

    [settings.replacing]      # ... times these named settings (optional)
    traces = "replacing"

Override names are those of :func:`wholearm.train` (learner fields, ``lambda_``,
``prior``, ``timeout``, ``time_left``, ``region_starts``, dotted scenario paths as quoted
keys: ``"test_region.grid" = 5``). A setting's folder is named after its settings
(``replacing_case-single_tiles-4``; ``default`` when there are none).
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import io
import itertools
import json
import os
import platform
import re
import sys
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from . import __version__, _core

#: The most seeds a grid takes (the CLI's bound).
MAX_SEEDS = 10_000

_KEYS = ("scenarios", "seeds", "eval_every", "threads", "out", "overrides", "grid", "settings")


class ConfigError(ValueError):
    """A sweep configuration that cannot be run: names the file, the field and why."""


@dataclass(frozen=True)
class Cell:
    """One (scenario, setting) of a grid: a ``wholearm sweep`` folder."""

    #: The scenario file.
    scenario_path: Path
    #: The setting's name (its folder).
    setting: str
    #: Every override of the setting (``[overrides]``, the named setting, the grid).
    overrides: dict[str, Any]
    #: The scenario with the overrides applied (what every task of the cell runs).
    scenario: dict[str, Any]
    #: The folder under the output folder: ``<scenario stem>/<setting>``.
    rel: str


@dataclass(frozen=True)
class Task:
    """One task: a seed's training run, or (``seed`` None) the base policy's evaluation."""

    cell: int
    seed: int | None
    #: Fingerprint of what the task computes (scenario, seed, ``eval_every``, version).
    key: str

    def folder(self) -> str:
        return "base" if self.seed is None else f"seed-{self.seed}"


@dataclass
class SweepConfig:
    """A parsed configuration: see the module documentation."""

    path: Path
    text: str
    seeds: list[int]
    eval_every: int
    threads: int
    out: Path | None
    cells: list[Cell]

    def tasks(self) -> list[Task]:
        """Every task: each cell's base evaluation, then its seeds in order."""
        out = []
        for i, c in enumerate(self.cells):
            out.append(Task(i, None, _key({"scenario": c.scenario, "base": True})))
            for s in self.seeds:
                out.append(
                    Task(i, s, _key({"scenario": c.scenario, "seed": s, "eval_every": self.eval_every}))
                )
        return out


@dataclass
class CellResult:
    """A finished (scenario, setting): the aggregate ``wholearm sweep`` prints and writes."""

    cell: Cell
    #: ``sweep.json``'s content.
    summary: dict[str, Any]
    #: The readable table (``wholearm sweep``'s output).
    table: str


@dataclass
class SweepResult:
    """What :func:`run` returns."""

    out: Path
    cells: list[CellResult]
    #: Tasks that failed twice (``"<cell>/<seed-S|base>: error"``).
    failed: list[str] = field(default_factory=list)
    #: Tasks that failed once and succeeded when retried.
    retried: list[str] = field(default_factory=list)
    #: Tasks read back from an earlier run.
    resumed: int = 0
    #: Tasks run now.
    ran: int = 0
    #: Wall time of the run, s.
    seconds: float = 0.0
    #: (scenario, setting) pairs in the grid (``cells`` holds the complete ones).
    total_cells: int = 0


def _key(obj: Any) -> str:
    text = json.dumps({"wholearm": __version__, **obj}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def parse_seeds(value: Any, where: str = "seeds") -> list[int]:
    """Seeds as ``wholearm sweep --seeds`` takes them: ``"A..B"`` (B excluded),
    ``"A..=B"``, ``"1,5,9"``, or a list of non-negative integers; at most
    :data:`MAX_SEEDS`, none twice."""

    def bad(why: str = "expected A..B, A..=B or a list of non-negative integers") -> ConfigError:
        return ConfigError(f"{where} {value!r}: {why}")

    def integer(x: Any) -> int:
        if isinstance(x, bool):
            raise bad()
        if isinstance(x, str):
            x = x.strip()
            if not x.isdigit():
                raise bad()
            return int(x)
        if not isinstance(x, int) or x < 0:
            raise bad()
        return x

    if isinstance(value, str):
        m = re.fullmatch(r"\s*(\S+?)\s*\.\.(=?)\s*(\S+)\s*", value)
        if m:
            a, b = integer(m.group(1)), integer(m.group(3))
            seeds = list(range(a, b + 1 if m.group(2) else b))
        else:
            seeds = [integer(x) for x in value.split(",")]
    elif isinstance(value, list):
        seeds = [integer(x) for x in value]
    else:
        raise bad()
    if not 1 <= len(seeds) <= MAX_SEEDS:
        raise bad(f"1 to {MAX_SEEDS} seeds")
    if len(set(seeds)) != len(seeds):
        raise bad("a seed is listed twice")
    if max(seeds) >= 2**64:
        raise bad("a seed is a 64-bit unsigned integer")
    return seeds


def _label(value: Any) -> str:
    text = value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))
    return re.sub(r"[^A-Za-z0-9.=+-]+", "-", str(text)).strip("-") or "x"


def load_config(path: str | os.PathLike[str]) -> SweepConfig:
    """Reads and checks a sweep configuration (TOML, or JSON for a ``.json`` file) and
    resolves every cell's scenario, so that a bad file, field or override is reported
    before anything runs. Raises :class:`ConfigError` (or ``FileNotFoundError``)."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"{p}: no such sweep configuration") from None
    except OSError as e:
        raise ConfigError(f"{p}: cannot read: {e.strerror or e}") from None
    try:
        raw = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as e:
        raise ConfigError(f"{p}: {e}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{p}: expected a table of settings")
    unknown = sorted(set(raw) - set(_KEYS))
    if unknown:
        raise ConfigError(f"{p}: unknown field `{unknown[0]}` (expected one of {', '.join(_KEYS)})")
    base = p.parent

    def field_error(name: str, why: str) -> ConfigError:
        return ConfigError(f"{p}: field `{name}`: {why}")

    scenarios = raw.get("scenarios")
    if isinstance(scenarios, str):
        scenarios = [scenarios]
    if not isinstance(scenarios, list) or not scenarios or not all(isinstance(s, str) for s in scenarios):
        raise field_error("scenarios", "expected a non-empty list of scenario files")
    paths = [(base / s) for s in scenarios]
    stems = [q.stem for q in paths]
    if len(set(stems)) != len(stems):
        raise field_error("scenarios", "two scenarios share a file name (their folders would collide)")
    seeds = parse_seeds(raw.get("seeds", "0..10"), f"{p}: field `seeds`:")

    def count(name: str, default: int, low: int, high: int) -> int:
        v = raw.get(name, default)
        if isinstance(v, bool) or not isinstance(v, int) or not low <= v <= high:
            raise field_error(name, f"expected an integer in {low}..={high}, got {v!r}")
        return v

    eval_every = count("eval_every", 5, 0, 1_000_000)
    threads = count("threads", 1, 1, 1024)
    out = raw.get("out")
    if out is not None and not isinstance(out, str):
        raise field_error("out", "expected a folder name")

    def table(name: str) -> dict[str, Any]:
        v = raw.get(name, {})
        if not isinstance(v, dict):
            raise field_error(name, "expected a table")
        return v

    common = table("overrides")
    grid = table("grid")
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise field_error(f"grid.{k}", "expected a non-empty list of values")
        if len({json.dumps(x, sort_keys=True) for x in v}) != len(v):
            raise field_error(f"grid.{k}", "a value is listed twice")
    named = table("settings")
    for k, v in named.items():
        if not isinstance(v, dict):
            raise field_error(f"settings.{k}", "expected a table of overrides")
        if not re.fullmatch(r"[A-Za-z0-9._=+-]+", k):
            raise field_error(f"settings.{k}", "a setting's name is letters, digits and . _ = + -")
    settings: list[tuple[str, dict[str, Any]]] = []
    keys = list(grid)
    for name, extra in (named.items() if named else [("", {})]):
        for combo in itertools.product(*(grid[k] for k in keys)):
            over = dict(common)
            over.update(extra)
            parts = [name] if name else []
            for k, v in zip(keys, combo):
                if k in extra:
                    raise field_error(f"settings.{name}.{k}", "also a `grid` key")
                over[k] = v
                parts.append(f"{_label(k)}-{_label(v)}")
            settings.append(("_".join(parts) or "default", over))
    names = [n for n, _ in settings]
    if len(set(names)) != len(names):
        raise field_error("grid", "two settings get the same folder name")

    cells = []
    for sp in paths:
        for name, over in settings:
            try:
                resolved = json.loads(_core.scenario_json(str(sp), over))
            except FileNotFoundError:
                raise field_error("scenarios", f"{sp}: no such scenario file") from None
            except (TypeError, ValueError) as e:
                raise ConfigError(f"{p}: scenario {sp.name}, setting `{name}`: {e}") from None
            cells.append(Cell(sp, name, over, resolved, f"{sp.stem}/{name}"))
    return SweepConfig(
        path=p,
        text=text,
        seeds=seeds,
        eval_every=eval_every,
        threads=threads,
        out=None if out is None else base / out,
        cells=cells,
    )


def run_task(
    scenario: dict[str, Any], seed: int | None, eval_every: int, threads: int, key: str
) -> tuple[str, bytes | None, float, str]:
    """One task (what a Ray worker runs): the base policy's evaluation (``seed`` None) or
    one seed's training. Returns the result text, the policy file's bytes (training), the
    task's seconds and the host it ran on."""
    t0 = time.perf_counter()
    if seed is None:
        text, policy = _core.sweep_base(scenario, threads, key), None
    else:
        text, policy = _core.sweep_train(scenario, seed, eval_every, threads, key)
    return text, policy, time.perf_counter() - t0, platform.node()


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def _short(e: BaseException) -> str:
    """An exception's last meaningful line (a Ray task error carries the worker's
    traceback before it)."""
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    last = lines[-1] if lines else type(e).__name__
    return last if ":" in last else f"{type(e).__name__}: {last}"


class _Progress:
    """`done/total`, elapsed and ETA on stderr: one rewritten line on a terminal, a line
    every ten seconds (and at the end) otherwise."""

    def __init__(self, total: int, resumed: int, enabled: bool) -> None:
        self.total, self.done, self.base = total, resumed, resumed
        self.t0 = time.monotonic()
        self.enabled = enabled
        self.tty = enabled and sys.stderr.isatty()
        self.last = 0.0

    def note(self, text: str) -> None:
        if self.enabled:
            if self.tty:
                sys.stderr.write("\r\x1b[K")
            print(text, file=sys.stderr, flush=True)

    def step(self, what: str) -> None:
        self.done += 1
        if not self.enabled:
            return
        now = time.monotonic()
        elapsed = now - self.t0
        ran = self.done - self.base
        left = self.total - self.done
        eta = elapsed / ran * left if ran else float("nan")
        line = (
            f"[{self.done}/{self.total}] {100 * self.done / max(self.total, 1):.0f}% · "
            f"{_clock(elapsed)} elapsed · ETA {_clock(eta)} · {what}"
        )
        if self.tty:
            sys.stderr.write("\r\x1b[K" + line)
            sys.stderr.flush()
            if left == 0:
                sys.stderr.write("\n")
        elif left == 0 or now - self.last >= 10:
            print(line, file=sys.stderr, flush=True)
            self.last = now


def _clock(s: float) -> str:
    if s != s:  # NaN
        return "--"
    s = int(round(s))
    return f"{s // 3600}h{s // 60 % 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


TaskFn = Callable[[dict, "int | None", int, int, str], tuple]


def run(
    config: str | os.PathLike[str] | SweepConfig,
    out: str | os.PathLike[str] | None = None,
    *,
    sequential: bool = False,
    address: str | None = None,
    num_cpus: int | None = None,
    fresh: bool = False,
    progress: bool = True,
    task: TaskFn | None = None,
) -> SweepResult:
    """Runs a grid (a configuration file or a :class:`SweepConfig`) and writes its
    results into ``out`` (default: the configuration's ``out``, else
    ``runs/<config stem>``).

    Tasks run on Ray unless ``sequential``: an already initialised Ray is used as it is;
    otherwise ``ray.init(address=address)`` — with neither ``address`` nor
    ``RAY_ADDRESS`` that starts a local Ray (of ``num_cpus`` CPUs, default every core).
    Results already in ``out`` for the same tasks are reused unless ``fresh``. ``task``
    is the function each task calls (default :func:`run_task`; it must be picklable
    for Ray).
    """
    if task is None:
        task = run_task
    cfg = config if isinstance(config, SweepConfig) else load_config(config)
    if out is not None:
        dest = Path(out)
    elif cfg.out is not None:
        dest = cfg.out
    else:
        dest = Path("runs") / cfg.path.stem
    if dest.exists() and not dest.is_dir():
        raise ConfigError(f"--out {dest}: is a file, not a folder")
    dest.mkdir(parents=True, exist_ok=True)
    suffix = ".json" if cfg.path.suffix == ".json" else ".toml"
    _write_atomic(dest / f"sweep-config{suffix}", cfg.text.encode())
    t0 = time.monotonic()
    tasks = cfg.tasks()
    name = {t: f"{cfg.cells[t.cell].rel}/{t.folder()}" for t in tasks}
    status: dict[Task, dict[str, Any]] = {
        t: {"status": "", "attempts": 0, "seconds": "", "host": "", "error": ""} for t in tasks
    }
    done: set[Task] = set()
    if not fresh:
        for t in tasks:
            if _finished(dest, cfg, t):
                done.add(t)
                status[t]["status"] = "resumed"
    result = SweepResult(out=dest, cells=[], resumed=len(done), total_cells=len(cfg.cells))
    bar = _Progress(len(tasks), len(done), progress)
    if done:
        bar.note(f"resuming: {len(done)} of {len(tasks)} tasks already in {dest}")
    by_cell: dict[int, list[Task]] = {}
    for t in tasks:
        by_cell.setdefault(t.cell, []).append(t)
    written: dict[int, CellResult] = {}

    def finish_cells() -> None:
        for i, ts in by_cell.items():
            if i not in written and all(t in done for t in ts):
                written[i] = _write_cell(dest, cfg, i, ts)

    finish_cells()

    def stored(t: Task, value: tuple) -> None:
        text, policy, secs, host = value
        if _core.sweep_result_key(text) != t.key:
            raise ValueError("the task returned the result of another task")
        d = dest / cfg.cells[t.cell].rel / t.folder()
        d.mkdir(parents=True, exist_ok=True)
        if policy is not None:
            _write_atomic(d / "policy.bin", policy)
        _write_atomic(d / "task.json", text.encode())  # last: marks the task finished
        done.add(t)
        st = status[t]
        st.update(status="retried" if st["attempts"] > 1 else "done", seconds=f"{secs:.3f}", host=host)
        result.ran += 1
        bar.step(name[t])
        finish_cells()

    def failed(t: Task, e: BaseException) -> bool:
        """Records a failure; True when the task is to be retried."""
        st = status[t]
        why = _short(e)
        st["error"] = why
        if st["attempts"] < 2:
            bar.note(f"task {name[t]} failed ({why}); retrying once")
            return True
        st["status"] = "failed"
        result.failed.append(f"{name[t]}: {why}")
        bar.note(f"task {name[t]} failed again ({why}); reported, not retried")
        bar.step(name[t] + " (failed)")
        return False

    todo = [t for t in tasks if t not in done]
    args = {
        t: (cfg.cells[t.cell].scenario, t.seed, cfg.eval_every, cfg.threads, t.key) for t in todo
    }
    if sequential:
        queue = list(todo)
        while queue:
            t = queue.pop(0)
            status[t]["attempts"] += 1
            try:
                stored(t, task(*args[t]))
            except Exception as e:  # noqa: BLE001 - every failure is reported
                if failed(t, e):
                    queue.insert(0, t)
    elif todo:
        _run_on_ray(todo, args, status, task, cfg.threads, address, num_cpus, stored, failed)

    for t in tasks:
        if status[t]["status"] == "retried":
            result.retried.append(f"{name[t]}: {status[t]['error']}")
    result.cells = [written[i] for i in sorted(written)]
    _write_tasks(dest, cfg, tasks, status)
    _write_grid(dest, cfg, result.cells)
    result.seconds = time.monotonic() - t0
    return result


def _run_on_ray(todo, args, status, task, threads, address, num_cpus, stored, failed) -> None:
    try:
        import ray
    except ImportError:
        raise RuntimeError(
            "Ray is not installed: `pip install ray` (or run with --sequential)"
        ) from None
    started = False
    if not ray.is_initialized():
        kw: dict[str, Any] = {"address": address}
        if address is None and "RAY_ADDRESS" not in os.environ:
            kw.update(num_cpus=num_cpus, include_dashboard=False)
        elif num_cpus is not None:
            raise ConfigError("--num-cpus is for a local Ray; a cluster has its own CPUs")
        ray.init(**kw)
        started = True
    try:
        cpus = ray.cluster_resources().get("CPU", 0)
        if cpus < threads:
            raise ConfigError(f"threads = {threads}: the Ray cluster has only {cpus:g} CPUs")
        remote = ray.remote(task).options(num_cpus=threads, max_retries=0)
        pending = {}

        def submit(t):
            status[t]["attempts"] += 1
            pending[remote.remote(*args[t])] = t

        for t in todo:
            submit(t)
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                t = pending.pop(ref)
                try:
                    value = ray.get(ref)
                except Exception as e:  # noqa: BLE001 - a task error or a lost worker
                    if failed(t, e):
                        submit(t)
                    continue
                try:
                    stored(t, value)
                except Exception as e:  # noqa: BLE001 - a malformed result is a failure too
                    if failed(t, e):
                        submit(t)
    finally:
        if started:
            ray.shutdown()


def _finished(dest: Path, cfg: SweepConfig, t: Task) -> bool:
    d = dest / cfg.cells[t.cell].rel / t.folder()
    try:
        text = (d / "task.json").read_text()
        key = _core.sweep_result_key(text)
    except (OSError, ValueError):
        return False
    # A seed's task is done with its policy, or without one if its learner diverged.
    return key == t.key and (
        t.seed is None or (d / "policy.bin").is_file() or "diverged" in json.loads(text)
    )


def _write_cell(dest: Path, cfg: SweepConfig, i: int, ts: list[Task]) -> CellResult:
    cell = cfg.cells[i]
    d = dest / cell.rel
    base = next(t for t in ts if t.seed is None)
    runs = [t for t in ts if t.seed is not None]
    read = lambda t: (d / t.folder() / "task.json").read_text()  # noqa: E731
    table, summary = _core.sweep_write(str(d), cell.scenario, read(base), [read(t) for t in runs])
    return CellResult(cell=cell, summary=json.loads(summary), table=table)


def _write_tasks(dest: Path, cfg: SweepConfig, tasks: list[Task], status) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "setting", "task", "status", "attempts", "seconds", "host", "error"])
    for t in tasks:
        c, st = cfg.cells[t.cell], status[t]
        w.writerow(
            [c.scenario_path.stem, c.setting, t.folder(), st["status"] or "not run", st["attempts"],
             st["seconds"], st["host"], st["error"]]
        )
    _write_atomic(dest / "tasks.csv", buf.getvalue().encode())


#: ``grid.csv``'s columns after scenario, setting and overrides.
GRID_COLUMNS = [
    "case", "passes", "timeout", "seeds",
    "success_mean", "success_ci95", "success_min", "success_max",
    "return_mean", "return_ci95", "return_min", "return_max",
    "base_success", "base_return",
    "seeds_above_base_success", "seeds_above_base_return",
    "sign_success_p", "sign_return_p", "folder",
]  # fmt: skip


def _write_grid(dest: Path, cfg: SweepConfig, cells: list[CellResult]) -> None:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["scenario", "setting", "overrides"] + GRID_COLUMNS)
    for r in cells:
        s = r.summary
        w.writerow(
            [r.cell.scenario_path.stem, r.cell.setting, json.dumps(r.cell.overrides, sort_keys=True),
             s["case"], s["passes"], s["timeout"], len(s["seeds"]),
             s["success"]["mean"], s["success"]["ci95"], s["success"]["min"], s["success"]["max"],
             s["mean_return"]["mean"], s["mean_return"]["ci95"], s["mean_return"]["min"],
             s["mean_return"]["max"], s["base_success"], s["base_return"],
             s["seeds_above_base_success"], s["seeds_above_base_return"],
             s["sign_success"]["p_value"], s["sign_return"]["p_value"], r.cell.rel]
        )  # fmt: skip
    _write_atomic(dest / "grid.csv", buf.getvalue().encode())
    grid = [
        {
            "scenario": str(r.cell.scenario_path),
            "setting": r.cell.setting,
            "overrides": r.cell.overrides,
            "folder": r.cell.rel,
            "sweep": r.summary,
        }
        for r in cells
    ]
    _write_atomic(dest / "grid.json", (json.dumps(grid, indent=2) + "\n").encode())


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m wholearm.sweep``."""
    ap = argparse.ArgumentParser(
        prog="python -m wholearm.sweep",
        description="Run a grid of scenarios x learner settings x seeds as Ray tasks and "
        "write the per-seed and mean ± 95%% CI tables `wholearm sweep` writes.",
    )
    ap.add_argument("config", help="sweep configuration (TOML, or JSON)")
    ap.add_argument("--out", help="output folder (default: the configuration's `out`, else runs/<config stem>)")
    ap.add_argument("--address", help="Ray cluster to use (default: $RAY_ADDRESS, else a local Ray)")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (default: every core)")
    ap.add_argument("--sequential", action="store_true", help="run the tasks one by one in this process, without Ray")
    ap.add_argument("--fresh", action="store_true", help="run every task, even those whose results are in the output folder")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    a = ap.parse_args(argv)
    try:
        r = run(
            a.config,
            a.out,
            sequential=a.sequential,
            address=a.address,
            num_cpus=a.num_cpus,
            fresh=a.fresh,
            progress=not a.quiet,
        )
    except (ConfigError, FileNotFoundError, RuntimeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for c in r.cells:
        print(f"== {c.cell.rel}")
        print(c.table, end="")
    for line in r.retried:
        print(f"retried once: {line}")
    for line in r.failed:
        print(f"FAILED: {line}")
    complete, total = len(r.cells), r.total_cells
    print(
        f"{r.ran} tasks run, {r.resumed} resumed, {len(r.retried)} retried, {len(r.failed)} failed; "
        f"{complete}/{total} settings complete\nwall time {r.seconds:.1f} s\nwrote     {r.out}"
    )
    return 1 if r.failed else 0


if __name__ == "__main__":
    # `python -m wholearm.sweep`: the package's module, not a second copy as __main__
    # (Ray workers import the task function from it by name).
    from wholearm.sweep import main as _main

    sys.exit(_main())
