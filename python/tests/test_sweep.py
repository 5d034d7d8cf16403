"""Grids of training runs (wholearm.sweep): configuration checks, the folders
`wholearm sweep` writes, Ray against one-by-one runs, retries, failures and resuming."""

from __future__ import annotations

import csv
import json
import re
import subprocess
from pathlib import Path

import pytest

import wholearm
from wholearm import sweep

from conftest import SMALL_BOX

try:
    import ray
except ImportError:  # the Ray tests below skip, saying so
    ray = None

needs_ray = pytest.mark.skipif(ray is None, reason="ray is not installed (pip install 'ray[tune]')")


@pytest.fixture
def tiny_scenario(tmp_path) -> Path:
    """The single-arm box with a 3 × 3 test grid: a task takes well under a second."""
    text = SMALL_BOX.read_text()
    text, n = re.subn(r"grid: 10,", "grid: 3,", text, count=1)
    assert n == 1
    p = tmp_path / "tiny_box.ron"
    p.write_text(text)
    return p


def write_config(tmp_path: Path, scenario: Path, extra: str = "", name: str = "grid.toml") -> Path:
    cfg = tmp_path / name
    cfg.write_text(
        f'scenarios = ["{scenario.name}"]\n'
        'seeds = "0..3"\n'
        "eval_every = 1\n"
        "threads = 1\n"
        "[overrides]\n"
        "episodes = 2\n"
        "[grid]\n"
        'case = ["single", "multiple"]\n' + extra
    )
    return cfg


def files(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` by relative path, timing columns blanked."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if not p.is_file():
            continue
        rel = p.relative_to(folder).as_posix()
        data = p.read_bytes()
        if p.name == "curve.csv":  # train_secs: wall time of the run
            rows = [r.split(",") for r in data.decode().splitlines()]
            i = rows[0].index("train_secs")
            data = "\n".join(",".join(r[:i] + r[i + 1 :]) for r in rows).encode()
        if p.name == "task.json":  # the same result, with the pass times in it
            data = re.sub(rb'"train_secs":[0-9.e+-]+', b'"train_secs":0', data)
        out[rel] = data
    return out


def cell_files(out: Path, rel: str) -> dict[str, bytes]:
    return {k: v for k, v in files(out / rel).items() if not k.endswith("task.json")}


def test_config_is_checked_before_anything_runs(tmp_path, tiny_scenario):
    def error(text: str, match: str, name: str = "bad.toml"):
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(sweep.ConfigError, match=match):
            sweep.load_config(p)

    ok = f'scenarios = ["{tiny_scenario.name}"]\n'
    error(ok + "seedz = 3\n", r"bad\.toml: unknown field `seedz`")
    error(ok + 'seeds = "3..1"\n', r"field `seeds`.*1 to 10000 seeds")
    error(ok + 'seeds = "0,1,1"\n', "listed twice")
    error(ok + 'seeds = "a..b"\n', "expected A..B")
    error(ok + "threads = 0\n", r"field `threads`: expected an integer in 1\.\.=1024")
    error(ok + "[grid]\ncase = []\n", r"field `grid\.case`: expected a non-empty list")
    error(ok + '[grid]\ncase = "single"\n', r"field `grid\.case`")
    error(ok + "[overrides]\ntiless = 3\n", r"setting `default`: unknown argument `tiless`")
    error(ok + "[overrides]\ngamma = 2.0\n", r"learner\.gamma")
    error(ok + "[settings.a]\ncase = 'single'\n[grid]\ncase = ['multiple']\n", "also a `grid` key")
    error('scenarios = ["nope.ron"]\n', r"nope\.ron: no such scenario file")
    error("scenarios = [\n", r"bad\.toml: ")
    error('{"scenarios": 3}', r"field `scenarios`", name="bad.json")
    with pytest.raises(FileNotFoundError, match="no such sweep configuration"):
        sweep.load_config(tmp_path / "missing.toml")
    assert sweep.parse_seeds("2..=4") == [2, 3, 4]
    assert sweep.parse_seeds("7, 1") == [7, 1]
    assert sweep.parse_seeds([0, 5]) == [0, 5]


def test_grid_cells_and_tasks(tmp_path, tiny_scenario):
    cfg_path = write_config(
        tmp_path, tiny_scenario, "tiles = [3, 4]\n[settings.plain]\n[settings.replacing]\ntraces = 'replacing'\n"
    )
    cfg = sweep.load_config(cfg_path)
    names = [c.setting for c in cfg.cells]
    assert names == [
        "plain_case-single_tiles-3", "plain_case-single_tiles-4",
        "plain_case-multiple_tiles-3", "plain_case-multiple_tiles-4",
        "replacing_case-single_tiles-3", "replacing_case-single_tiles-4",
        "replacing_case-multiple_tiles-3", "replacing_case-multiple_tiles-4",
    ]  # fmt: skip
    c = cfg.cells[-1]
    assert c.overrides == {"episodes": 2, "traces": "replacing", "case": "multiple", "tiles": 4}
    assert c.rel == "tiny_box/replacing_case-multiple_tiles-4"
    lr = c.scenario["learner"]
    assert (lr["episodes"], lr["traces"], lr["case"], lr["tiles"]) == (2, "Replacing", "Multiple", 4)
    tasks = cfg.tasks()
    assert len(tasks) == 8 * (1 + 3)
    assert len({t.key for t in tasks}) == len(tasks)
    # A key names what is computed: the same scenario, seed and eval_every, the same key.
    again = sweep.load_config(cfg_path).tasks()
    assert [t.key for t in again] == [t.key for t in tasks]


def test_sequential_sweep_writes_what_wholearm_sweep_writes(tmp_path, tiny_scenario, cli):
    cfg = write_config(tmp_path, tiny_scenario, "[settings.plain]\n[settings.tiles3]\ntiles = 3\n")
    out = tmp_path / "seq"
    r = sweep.run(cfg, out, sequential=True, progress=False)
    assert r.failed == [] and r.retried == [] and r.resumed == 0 and r.ran == 4 * 4
    assert [c.cell.setting for c in r.cells] == [
        "plain_case-single", "plain_case-multiple", "tiles3_case-single", "tiles3_case-multiple"
    ]
    for setting, flags in (("tiles3_case-multiple", ["--case", "multiple", "--tiles", "3"]),
                           ("plain_case-single", ["--case", "single"])):  # fmt: skip
        ref = tmp_path / f"cli-{setting}"
        printed = subprocess.run(
            [str(cli), "sweep", str(tiny_scenario), "--episodes", "2", "--seeds", "0..3",
             "--eval-every", "1", "--threads", "1", "--out", str(ref), *flags],
            capture_output=True, text=True, check=True,
        ).stdout  # fmt: skip
        mine = cell_files(out, f"tiny_box/{setting}")
        theirs = files(ref)
        assert sorted(mine) == sorted(theirs)
        for k in theirs:
            assert mine[k] == theirs[k], k
        cell = next(c for c in r.cells if c.cell.setting == setting)
        assert cell.table in printed
        assert cell.summary == json.loads((ref / "sweep.json").read_text())
    rows = list(csv.DictReader((out / "grid.csv").open()))
    assert [row["setting"] for row in rows] == [c.cell.setting for c in r.cells]
    for row, c in zip(rows, r.cells):
        assert float(row["success_mean"]) == c.summary["success"]["mean"]
        assert float(row["return_ci95"]) == c.summary["mean_return"]["ci95"]
        assert int(row["seeds"]) == 3
    grid = json.loads((out / "grid.json").read_text())
    assert [g["sweep"] for g in grid] == [c.summary for c in r.cells]
    tasks = list(csv.DictReader((out / "tasks.csv").open()))
    assert len(tasks) == 16 and {t["status"] for t in tasks} == {"done"}


def test_a_failing_task_is_retried_once_then_reported(tmp_path, tiny_scenario):
    cfg = write_config(tmp_path, tiny_scenario)
    marker = tmp_path / "failed-once"

    def flaky(scenario, seed, eval_every, threads, key):
        if seed == 1 and scenario["learner"]["case"] == "Single" and not marker.exists():
            marker.write_text("")
            raise RuntimeError("worker lost")
        if seed == 2 and scenario["learner"]["case"] == "Multiple":
            raise ValueError("always broken")
        return sweep.run_task(scenario, seed, eval_every, threads, key)

    out = tmp_path / "out"
    r = sweep.run(cfg, out, sequential=True, progress=False, task=flaky)
    assert r.retried == ["tiny_box/case-single/seed-1: RuntimeError: worker lost"]
    assert r.failed == ["tiny_box/case-multiple/seed-2: ValueError: always broken"]
    assert [c.cell.setting for c in r.cells] == ["case-single"]  # the other is incomplete
    assert not (out / "tiny_box/case-multiple/sweep.csv").exists()
    assert (out / "tiny_box/case-multiple/seed-1/task.json").exists()  # kept for a resume
    status = {(t["setting"], t["task"]): t for t in csv.DictReader((out / "tasks.csv").open())}
    assert status[("case-single", "seed-1")]["status"] == "retried"
    assert status[("case-single", "seed-1")]["attempts"] == "2"
    assert status[("case-multiple", "seed-2")]["status"] == "failed"
    assert status[("case-multiple", "seed-2")]["error"] == "ValueError: always broken"
    assert status[("case-multiple", "seed-2")]["attempts"] == "2"
    assert [r["setting"] for r in csv.DictReader((out / "grid.csv").open())] == ["case-single"]



def test_the_command_reports_failures_and_exits_1(tmp_path, tiny_scenario, monkeypatch, capsys):
    cfg = write_config(tmp_path, tiny_scenario)

    def broken(scenario, seed, eval_every, threads, key):
        if seed == 0:
            raise ValueError("disk full")
        return real(scenario, seed, eval_every, threads, key)

    real = sweep.run_task
    monkeypatch.setattr(sweep, "run_task", broken)
    assert sweep.main([str(cfg), "--out", str(tmp_path / "out"), "--sequential", "--quiet"]) == 1
    printed = capsys.readouterr().out
    assert "FAILED: tiny_box/case-single/seed-0: ValueError: disk full" in printed
    assert "FAILED: tiny_box/case-multiple/seed-0: ValueError: disk full" in printed
    assert "6 tasks run, 0 resumed, 0 retried, 2 failed; 0/2 settings complete" in printed
    # Run again once the cause is gone: the finished tasks are read back.
    monkeypatch.setattr(sweep, "run_task", real)
    assert sweep.main([str(cfg), "--out", str(tmp_path / "out"), "--sequential", "--quiet"]) == 0
    assert "2 tasks run, 6 resumed, 0 retried, 0 failed; 2/2 settings complete" in capsys.readouterr().out


def test_resume_reads_back_what_is_written(tmp_path, tiny_scenario):
    cfg = write_config(tmp_path, tiny_scenario)
    out = tmp_path / "out"
    first = sweep.run(cfg, out, sequential=True, progress=False)
    before = files(out)
    calls = []

    def counting(scenario, seed, eval_every, threads, key):
        calls.append((scenario["learner"]["case"], seed))
        return sweep.run_task(scenario, seed, eval_every, threads, key)

    again = sweep.run(cfg, out, sequential=True, progress=False, task=counting)
    assert calls == [] and again.resumed == 8 and again.ran == 0
    assert [c.summary for c in again.cells] == [c.summary for c in first.cells]
    after = files(out)
    after.pop("tasks.csv"), before.pop("tasks.csv")
    assert after == before
    # One result lost (and one corrupted): only those two tasks run again.
    (out / "tiny_box/case-multiple/seed-1/task.json").unlink()
    (out / "tiny_box/case-single/base/task.json").write_text("{")
    third = sweep.run(cfg, out, sequential=True, progress=False, task=counting)
    assert sorted(calls, key=str) == sorted([("Multiple", 1), ("Single", None)], key=str)
    assert third.resumed == 6 and third.ran == 2
    assert [c.summary for c in third.cells] == [c.summary for c in first.cells]
    # Other settings are other tasks: a changed eval_every runs everything again.
    calls.clear()
    cfg.write_text(cfg.read_text().replace("eval_every = 1", "eval_every = 2"))
    sweep.run(cfg, out, sequential=True, progress=False, task=counting)
    assert len([c for c in calls if c[1] is not None]) == 6


@needs_ray
def test_ray_sweep_equals_one_by_one(tmp_path, tiny_scenario):
    cfg = write_config(tmp_path, tiny_scenario)
    seq = sweep.run(cfg, tmp_path / "seq", sequential=True, progress=False)
    marker = tmp_path / "failed-once"

    def flaky(scenario, seed, eval_every, threads, key):  # runs in a Ray worker
        if seed == 0 and scenario["learner"]["case"] == "Multiple" and not marker.exists():
            marker.write_text("")
            raise RuntimeError("worker lost")
        return sweep.run_task(scenario, seed, eval_every, threads, key)

    par = sweep.run(cfg, tmp_path / "ray", num_cpus=2, progress=False, task=flaky)
    assert not ray.is_initialized()  # the sweep stopped the Ray it started
    assert par.failed == []
    assert par.retried == ["tiny_box/case-multiple/seed-0: RuntimeError: worker lost"]
    assert [c.summary for c in par.cells] == [c.summary for c in seq.cells]
    a, b = files(tmp_path / "seq"), files(tmp_path / "ray")
    a.pop("tasks.csv"), b.pop("tasks.csv")
    assert sorted(a) == sorted(b)
    for k in a:
        assert a[k] == b[k], k


def test_module_entry_point(tmp_path, tiny_scenario):
    cfg = write_config(tmp_path, tiny_scenario)
    out = tmp_path / "out"
    r = subprocess.run(
        [__import__("sys").executable, "-m", "wholearm.sweep", str(cfg), "--out", str(out),
         "--sequential", "--quiet"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert "== tiny_box/case-single" in r.stdout and "learned success" in r.stdout
    assert "8 tasks run, 0 resumed, 0 retried, 0 failed; 2/2 settings complete" in r.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("seeds = 1\n")
    r = subprocess.run([__import__("sys").executable, "-m", "wholearm.sweep", str(bad)],
                       capture_output=True, text=True)  # fmt: skip
    assert r.returncode == 2 and r.stderr.startswith("error: ") and "scenarios" in r.stderr


@pytest.mark.parametrize("name, cells, tasks", [("small_grid.toml", 4, 4 * 6), ("thesis_grid.toml", 16, 16 * 21)])
def test_example_configurations_load(name, cells, tasks):
    cfg = sweep.load_config(Path(__file__).parents[1] / "examples" / name)
    assert len(cfg.cells) == cells and len(cfg.tasks()) == tasks
    for c in cfg.cells:
        assert c.scenario_path.is_file()
    if name == "thesis_grid.toml":
        lr = cfg.cells[0].scenario["learner"]
        assert (lr["tilings"], lr["traces"], lr["epsilon"], lr["default_prior"]) == (1, "Accumulating", "InverseT", 0.0)
        assert cfg.cells[0].scenario["control"]["timeout"] == "Failure"
