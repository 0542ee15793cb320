"""usv-table4: the CI statistic by hand, aggregation of hand-made runs, one real quick run
(files, JSON structure, figures, from_sweep round trip), sweeps and MLflow, and bad inputs."""

from __future__ import annotations

import contextlib
import csv
import json
import math
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import sandbox_env
from omegaconf import OmegaConf

from usv_rl import compose
from usv_rl.apps.table4 import cli
from usv_rl.evaluation import EVAL_KEYS, SHIELDED
from usv_rl.maps import map_from_dict
from usv_rl.report import (
    METHODS,
    PAPER_TABLE4,
    aggregate,
    mean_ci95,
    table_markdown,
    table_metrics,
    write_figures,
    write_tables,
)
from usv_rl.runs import RUN_FILE, dir_runs, fill_paths, grid_of, make_run

# Its tests share slow fixtures: one pytest-xdist worker runs them all.
pytestmark = pytest.mark.xdist_group("sweeps")

REPO = Path(__file__).resolve().parent.parent
NUMERIC_KEYS = [key for key in EVAL_KEYS if key not in ("algorithm", "map")]
# Student-t quantiles t(0.975, df) from a printed table (df = 1, 2).
T_975 = {1: 12.706204736174707, 2: 4.302652729749464}
FIGURES = ("figure4_paths.png", "figure5_rewards.png", "figure6_cumulative_steps.png")
GRID_FIGURE = "figure4_paths_held_out_maps.png"  # Figure 4 on each held-out map
EXAMPLE_MAP = json.loads((REPO / "tests" / "data" / "map_example.json").read_text())


def table4_cli(tmp: Path, *args: str, timeout: int = 300) -> subprocess.CompletedProcess:
    """``usv-table4`` in a subprocess with its working directory and HOME in ``tmp``."""
    return subprocess.run(
        [sys.executable, "-m", "usv_rl.apps.table4", *args],
        cwd=tmp,
        env=sandbox_env(tmp),
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def table4_in_process(monkeypatch: pytest.MonkeyPatch, tmp: Path, *args: str) -> None:
    """``usv-table4`` in this process (the console script's code path, without a new python)."""
    monkeypatch.chdir(tmp)
    monkeypatch.setattr(sys, "argv", ["usv-table4", *args])
    cli()


# ----------------------------------------------------------------------------------------------
# The statistic
# ----------------------------------------------------------------------------------------------


def test_ci95_of_three_seeds_by_hand():
    stat = mean_ci95([1.0, 2.0, 3.0])
    # mean 2, sample std 1: half-width t(0.975, 2) * 1 / sqrt(3) = 2.4841...
    assert stat["mean"] == pytest.approx(2.0)
    assert stat["ci95"] == pytest.approx(T_975[2] / math.sqrt(3))
    assert stat["ci95"] == pytest.approx(2.48414, abs=1e-5)
    assert stat["n"] == 3


def test_ci95_two_values_one_value_none():
    two = mean_ci95([2.0, 4.0])  # std sqrt(2): t(0.975, 1) * sqrt(2) / sqrt(2)
    assert two == {"mean": pytest.approx(3.0), "ci95": pytest.approx(T_975[1]), "n": 2}
    assert mean_ci95([None, 5.0, float("nan")]) == {"mean": 5.0, "ci95": None, "n": 1}
    assert mean_ci95([]) == {"mean": None, "ci95": None, "n": 0}


# ----------------------------------------------------------------------------------------------
# Aggregation of hand-made runs (no training)
# ----------------------------------------------------------------------------------------------


def record(
    algorithm: str, success: float, reward: float, steps: float, length, turns, bound=280.0
) -> dict:
    return {
        "algorithm": algorithm,
        "map": "example",
        "episodes": 2,
        "success_rate": success,
        "reach_rate": 1.0,
        "avg_reward": reward,
        "avg_steps": steps,
        "path_length_m": length,
        "path_ratio": None if length is None else length / bound,
        "turns": turns,
        "collisions": 0.0,
    }


@pytest.fixture
def hand_runs() -> list[dict]:
    path = [[4.5, 4.5], [30.0, 35.0], [58.0, 40.0]]
    runs = []
    for seed, (success, length, turns) in enumerate([(1.0, 300.0, 2.0), (0.5, 330.0, 4.0)]):
        records = {
            "example": record("ddpg", success, 10.0 + seed, 50.0, length, turns),
            "held_out": record("ddpg", 0.0, -5.0, 100.0, None, None),
        }
        history = {"episode_reward": [1.0, 2.0 + seed, 3.0], "step_count": [10, 20, 30]}
        runs.append(make_run("ddpg", seed, records, history=history, paths={"example": path}))
    for seed, success in enumerate([0.0, 0.5, 1.0]):
        records = {"example": record("a2c", success, 1.0, 80.0, None if not success else 400.0, 9)}
        history = {"episode_reward": [-1.0, 0.0], "step_count": [40, 40]}
        runs.append(make_run("a2c", seed, records, history=history))
    astar = record("astar", 1.0, 5.0, 60.0, 290.0, 6.0)
    astar_held = record("astar", 0.5, 5.0, 60.0, 330.0, 4.0, bound=300.0)
    records = {"example": {**astar, "planning_time_ms": 3.0}, "held_out": astar_held}
    runs.append(make_run("astar", 0, records))
    for run in runs:
        run["maps"] = {"example": EXAMPLE_MAP, "held_out": EXAMPLE_MAP}
        run["lower_bound_m"] = {"example": 280.0}
    return runs


def test_aggregate_hand_made_runs(hand_runs, tmp_path):
    table = aggregate(hand_runs)
    ddpg, a2c, astar = table["ddpg"], table["a2c"], table["astar"]
    assert ddpg["success_rate"]["mean"] == pytest.approx(0.75)
    assert ddpg["success_rate"]["ci95"] == pytest.approx(T_975[1] * math.sqrt(0.125) / math.sqrt(2))
    assert ddpg["path_length_m"]["mean"] == pytest.approx(315.0)
    assert ddpg["seeds"] == [0, 1] and ddpg["runs"] == 2
    # training columns: mean episode reward per seed (2.0, 2.333), mean episode length 20
    assert ddpg["train_avg_reward"]["mean"] == pytest.approx((2.0 + 7.0 / 3.0) / 2.0)
    assert ddpg["train_avg_steps"] == {"mean": pytest.approx(20.0), "ci95": 0.0, "n": 2}
    # a seed that never reached the goal has no path length: n counts the two that did
    assert a2c["path_length_m"] == {"mean": 400.0, "ci95": 0.0, "n": 2}
    assert a2c["success_rate"]["ci95"] == pytest.approx(T_975[2] * 0.5 / math.sqrt(3))
    assert astar["success_rate"] == {"mean": 1.0, "ci95": None, "n": 1}
    assert astar["planning_time_ms"]["mean"] == 3.0
    assert astar["train_avg_reward"] == {"mean": None, "ci95": None, "n": 0}
    for method in ("ddpg", "a2c", "astar"):
        assert set(NUMERIC_KEYS) <= set(table[method])
    assert table["lower_bound"] == {"map": "example", "shortest_path_length_m": 280.0}
    assert table["paper"] == PAPER_TABLE4
    held = table["generalisation"]
    assert list(held) == ["ddpg", "astar", "lower_bound"]
    assert held["ddpg"]["avg_steps"]["mean"] == 100.0
    assert "train_avg_reward" not in held["ddpg"]
    # every row carries its held-out success and path ratio beside the training-map columns
    assert ddpg["held_out_success_rate"]["mean"] == 0.0
    assert ddpg["held_out_path_ratio"] == {"mean": None, "ci95": None, "n": 0}
    assert astar["held_out_success_rate"]["mean"] == 0.5
    assert astar["held_out_path_ratio"]["mean"] == pytest.approx(1.1)
    assert astar["path_ratio"]["mean"] == pytest.approx(290.0 / 280.0)
    assert "held_out_success_rate" not in a2c  # no held-out set in its runs

    written = write_tables(table, tmp_path)
    assert [p.name for p in written] == ["table4.md", "table4.csv", "table4.json"]
    assert json.loads((tmp_path / "table4.json").read_text()) == json.loads(json.dumps(table))
    md = (tmp_path / "table4.md").read_text()
    assert md == table_markdown(table)
    assert "| DDPG | 2 | 2.17 ± " in md
    assert "| DDPG, paper |  | 170.65 | 366.42 |" in md
    assert (
        "| A* | 1 | n/a | n/a | 1.00 | 1.00 | 5.00 | 60.00 | 290.00 | 1.04 | 6.00 | 0.00 | 0.50"
        " | 1.10 |" in md
    )
    assert "| A-star, paper |  |  |  |  |  | 105.63 | 537.51 | 2607.93 |  | 6 |  |  |  |" in md
    assert "| shortest path (lower bound) |  |  |  |  |  |  |  | 280.00 |" in md
    assert "## Generalisation" in md
    rows = list(csv.DictReader((tmp_path / "table4.csv").open()))
    ours = {(r["section"], r["method"]): r for r in rows if r["source"] == "ours"}
    assert float(ours[("train_map", "ddpg")]["path_length_m_mean"]) == pytest.approx(315.0)
    assert ours[("train_map", "astar")]["success_rate_ci95"] == ""
    assert float(ours[("held_out", "ddpg")]["avg_reward_mean"]) == -5.0
    paper = {r["method"]: r for r in rows if r["source"] == "paper"}
    assert float(paper["a2c"]["turns_mean"]) == 19

    figures = write_figures(hand_runs, tmp_path, smooth=2)
    names = [p.name for p in figures]
    assert names == [FIGURES[0], "figure4_paths_held_out.png", *FIGURES[1:]]
    assert all(p.stat().st_size > 0 for p in figures)
    # runs that carry a path on each held-out map also get the grid of those maps
    for run in hand_runs:
        run["grid_maps"] = {"held_out": [EXAMPLE_MAP, EXAMPLE_MAP]}
        run["grid_paths"] = {"held_out": [[[4.5, 4.5], [30.0, 35.0]], [[4.5, 4.5], [58.0, 40.0]]]}
    names = [p.name for p in write_figures(hand_runs, tmp_path, smooth=2)]
    assert names == [FIGURES[0], "figure4_paths_held_out.png", GRID_FIGURE, *FIGURES[1:]]


def test_the_shielded_held_out_maps_get_a_section_of_their_own(hand_runs, tmp_path):
    """Runs with budget.eval_shield_steps carry held_out_shielded: its own section, CSV rows and
    metrics; runs without it (A2C, A* here) are not in it."""
    for run, success in zip(
        [r for r in hand_runs if r["method"] == "ddpg"], (1.0, 0.5), strict=True
    ):
        shielded = {**record("ddpg", success, 8.0, 90.0, 300.0, 3.0, bound=250.0), "map": SHIELDED}
        run["eval"][SHIELDED] = {**shielded, "shield_interventions": 2.0 * success}
        run["lower_bound_m"][SHIELDED] = 250.0
    table = aggregate(hand_runs)
    section = table["generalisation_shielded"]
    assert list(section) == ["ddpg", "lower_bound"]
    assert section["ddpg"]["success_rate"]["mean"] == pytest.approx(0.75)
    assert section["ddpg"]["path_ratio"]["mean"] == pytest.approx(1.2)
    assert section["ddpg"]["shield_interventions"]["mean"] == pytest.approx(1.5)
    assert section["lower_bound"]["shortest_path_length_m"] == 250.0
    assert "held_out_shielded" not in table["ddpg"]  # the held-out columns stay unshielded
    assert table["ddpg"]["held_out_success_rate"]["mean"] == 0.0
    write_tables(table, tmp_path)
    md = (tmp_path / "table4.md").read_text()
    assert "## The same held-out maps, sailed with the safety shield" in md
    rows = list(csv.DictReader((tmp_path / "table4.csv").open()))
    ours = {(r["section"], r["method"]) for r in rows if r["source"] == "ours"}
    assert (SHIELDED, "ddpg") in ours and (SHIELDED, "a2c") not in ours
    assert table_metrics(table)[f"{SHIELDED}/ddpg/success_rate"] == pytest.approx(0.75)
    assert "generalisation_shielded" not in aggregate(
        [r for r in hand_runs if r["method"] != "ddpg"]
    )


# ----------------------------------------------------------------------------------------------
# One real quick run
# ----------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("table4")
    out = tmp / "out"
    args = ("preset=quick", "env.max_steps=100", f"out_dir={out}", "logger=none")
    result = table4_cli(tmp, *args, timeout=900)
    assert result.returncode == 0, result.stderr[-4000:]
    return tmp, out, result


def test_sigterm_stops_the_table_and_the_trainings_it_runs(tmp_path):
    """SIGTERM to usv-table4 (a cluster's time limit, a plain kill) stops it as Ctrl-C does:
    exit status 130, each running training checkpointed, no worker left, and no queued run
    started. (Before, the table died at once and its two trainings trained on, orphaned.)"""
    psutil = pytest.importorskip("psutil")
    out = tmp_path / "out"
    args = ["preset=quick", "methods=[ddpg]", "seeds=[0,1,2,3]", "workers=2", "logger=none"]
    # both first trainings still run when the signal comes; the pool has queued the third
    args += [f"out_dir={out}", "budget.total_frames=100000000", "budget.max_minutes=3"]
    log = tmp_path / "table4.log"
    workers: list = []
    with log.open("w") as sink:
        proc = subprocess.Popen(
            [sys.executable, "-m", "usv_rl.apps.table4", *args],
            cwd=tmp_path,
            env=sandbox_env(tmp_path),
            stdout=sink,
            stderr=subprocess.STDOUT,
        )
        try:
            checkpoints = [out / "ddpg" / f"seed{seed}" / "checkpoint.pt" for seed in (0, 1)]
            deadline = time.monotonic() + 300
            while not all(path.exists() for path in checkpoints):  # both are training
                assert proc.poll() is None, log.read_text()[-3000:]
                assert time.monotonic() < deadline, log.read_text()[-3000:]
                time.sleep(0.5)
            workers = psutil.Process(proc.pid).children(recursive=True)
            assert len(workers) >= 2
            proc.send_signal(signal.SIGTERM)
            status = proc.wait(timeout=120)
            _, alive = psutil.wait_procs(workers, timeout=30)
            left = [process.pid for process in alive]
        finally:  # nothing of this test trains on after it, whatever failed
            if proc.poll() is None:
                workers += psutil.Process(proc.pid).children(recursive=True)
                proc.kill()
            for process in workers:
                with contextlib.suppress(psutil.NoSuchProcess):
                    process.kill()
    assert status == 130, log.read_text()[-3000:]
    assert not left, f"workers of the stopped table still running: {left}"
    printed = log.read_text()
    assert f"interrupted: finished runs and their table are in {out}" in printed
    for path in checkpoints:  # each training stopped as on Ctrl-C: its checkpoint saved
        assert f"interrupted: checkpoint saved to {path.resolve()}" in printed
    assert not (out / "ddpg" / "seed2").exists() and not (out / "ddpg" / "seed3").exists()


def test_quick_run_writes_table_and_figures(quick_run):
    _, out, result = quick_run
    for name in ("table4.md", "table4.csv", "table4.json", *FIGURES):
        assert (out / name).is_file(), name
    table = json.loads((out / "table4.json").read_text())
    for method in ("ddpg", "a2c", "astar"):
        entry = table[method]
        assert entry["algorithm"] == method and entry["map"] == "paper"
        for key in NUMERIC_KEYS:
            assert set(entry[key]) >= {"mean", "ci95"}, (method, key)
        assert 0.0 <= entry["success_rate"]["mean"] <= 1.0
    for learner in ("ddpg", "a2c"):
        assert table[learner]["seeds"] == [0, 1]
        assert table[learner]["train_avg_steps"]["n"] == 2
        assert (out / learner / "seed1" / "table4_run.json").is_file()
        assert (out / learner / "seed1" / "eval.json").is_file()
    assert table["astar"]["runs"] == 1 and table["astar"]["success_rate"]["ci95"] is None
    # the exact shortest path is no shorter than the straight line from start to goal
    straight_m = math.hypot(300 - 20, 300 - 20) * 5.0
    assert table["lower_bound"]["shortest_path_length_m"] >= straight_m
    assert table["paper"]["ddpg"]["path_length_m"] == 2315.76
    assert set(table["generalisation"]) == {"ddpg", "a2c", "astar", "lower_bound"}
    assert "| DDPG, paper |" in (out / "table4.md").read_text()
    assert "Traceback" not in result.stderr
    # the table's progress: a line for each finished run (2 DDPG, 2 A2C, A*), in order
    assert f"table4: 5 runs, 2 at a time, into {out}" in result.stderr
    counts = re.findall(r"table4: (\d+) of (\d+) runs finished", result.stderr)
    assert counts == [(str(k), "5") for k in range(1, 6)]


def test_quick_run_draws_every_method_on_each_held_out_map(quick_run):
    """Each run carries its path on every held-out map: boat i sails map i, from that map's
    start; the first is the path of the one-map Figure 4 rollout."""
    _, out, _ = quick_run
    assert (out / GRID_FIGURE).is_file()
    for method in ("ddpg", "astar"):
        run = json.loads((out / method / "seed0" / "table4_run.json").read_text())
        maps, grid = run["grid_maps"]["held_out"], run["grid_paths"]["held_out"]
        assert len(maps) == len(grid) == 2  # preset=quick: 2 held-out maps
        assert maps[0] == run["maps"]["held_out"] and maps[0] != maps[1]
        for m, path in zip(maps, grid, strict=True):
            assert path[0] == pytest.approx(m["start"])
        np.testing.assert_allclose(grid[0], run["paths"]["held_out"], atol=1e-4)
        assert "paper" not in run["grid_paths"]  # one map: Figure 4 alone


def test_quick_run_rows_carry_held_out_success_and_path_ratio(quick_run):
    _, out, _ = quick_run
    table = json.loads((out / "table4.json").read_text())
    for method in ("ddpg", "a2c", "astar"):
        held = table["generalisation"][method]
        assert table[method]["held_out_success_rate"] == held["success_rate"]
        assert table[method]["held_out_path_ratio"] == held["path_ratio"]
    astar = table["astar"]  # sailed without a collision on the paper map: a real path ratio
    assert astar["success_rate"]["mean"] == 1.0 and astar["path_ratio"]["mean"] >= 1.0
    header = (out / "table4.md").read_text().splitlines()[5]
    assert "success (no collision)" in header and "held-out path / bound" in header


def test_the_extended_table_runs_every_learner(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    args = ("preset=quick", "env.max_steps=60", "methods=[td3,sac,ppo,astar]", "seeds=[0]")
    # workers=1: in this process, one run after another (the quick run above used 2 workers)
    table4_in_process(monkeypatch, tmp_path, *args, "workers=1", f"out_dir={out}", "logger=none")
    err = capsys.readouterr().err
    assert f"table4: 4 runs, one after another, into {out}" in err
    progress = re.findall(r"table4: (\d) of 4 runs finished \((\w+) seed", err)
    assert progress == [("1", "td3"), ("2", "sac"), ("3", "ppo"), ("4", "astar")]
    table = json.loads((out / "table4.json").read_text())
    assert [m for m in table if m in METHODS] == ["td3", "sac", "ppo", "astar"]
    md = (out / "table4.md").read_text()
    assert all(f"| {label} | 1 |" in md for label in ("TD3", "SAC", "PPO"))
    for learner in ("td3", "sac", "ppo"):
        run = json.loads((out / learner / "seed0" / "table4_run.json").read_text())
        assert run["config"]["algo"]["name"] == learner


def test_from_sweep_reproduces_the_table(quick_run, monkeypatch):
    tmp, out, _ = quick_run
    again = tmp / "again"
    table4_in_process(monkeypatch, tmp, f"from_sweep={out}", f"out_dir={again}", "logger=none")
    for name in ("table4.json", "table4.md", "table4.csv"):
        assert (again / name).read_text() == (out / name).read_text(), name
    for name in FIGURES:
        assert (again / name).is_file()


def test_the_grid_takes_distinct_maps_and_leaves_out_sets_with_ships():
    """A set of one map repeated (the paper map's episodes) has no grid, nor has a set with
    target ships (the grid draws the own boat only); a pool repeated gives its distinct maps."""
    one, other = map_from_dict(EXAMPLE_MAP), map_from_dict({**EXAMPLE_MAP, "goal": [50.0, 40.0]})
    calm, ships = OmegaConf.create({"traffic": {"mode": "none"}}), compose(["traffic=random"])
    assert grid_of([one] * 20, calm) == []
    assert grid_of([one, other] * 10, calm) == [one, other]
    assert grid_of([one, other] * 10, ships) == []


def test_an_older_tables_runs_get_their_grid_paths_again(quick_run, tmp_path):
    """Run records written before the grid (no grid_maps, no grid_paths): from_sweep rolls the
    learners' out from their checkpoints and plans A* again, to the same paths."""
    _, out, _ = quick_run
    older = tmp_path / "older"
    shutil.copytree(out, older)
    originals = {}
    for run_file in older.rglob(RUN_FILE):
        run = json.loads(run_file.read_text())
        originals[(run["method"], run["seed"])] = run.pop("grid_paths")
        del run["grid_maps"]
        run_file.write_text(json.dumps(run))
    runs = dir_runs(older)
    fill_paths(runs)
    assert len(runs) == len(originals) == 5  # ddpg and a2c seeds 0 and 1, A*
    for run in runs:
        grid, first_grid = run["grid_paths"]["held_out"], originals[run["method"], run["seed"]]
        for again, first in zip(grid, first_grid["held_out"], strict=True):
            np.testing.assert_allclose(again, first, atol=1e-4)


# ----------------------------------------------------------------------------------------------
# Sweeps: Hydra multirun folders and an MLflow experiment (the shared sweep fixture)
# ----------------------------------------------------------------------------------------------


def test_from_sweep_multirun_folder_and_mlflow(sweep_store, tmp_path, monkeypatch):
    sweep = sweep_store.sweeps["basic"]
    from_dir = tmp_path / "from_dir"
    args = (f"from_sweep={sweep.sweep_dir}", f"out_dir={from_dir}", "logger=none")
    table4_in_process(monkeypatch, tmp_path, *args)
    table = json.loads((from_dir / "table4.json").read_text())
    assert table[sweep.algorithm]["seeds"] == [0, 1]
    assert table[sweep.algorithm]["train_avg_reward"]["n"] == 2
    from_mlflow = tmp_path / "from_mlflow"
    store = f"logger.store_dir={sweep_store.root / 'store'}"
    from_mlflow_args = (f"from_sweep={sweep_store.experiment}", f"out_dir={from_mlflow}")
    table4_in_process(monkeypatch, tmp_path, *from_mlflow_args, store, "logger=none")
    table = json.loads((from_mlflow / "table4.json").read_text())
    for sweep in sweep_store.sweeps.values():
        assert table[sweep.algorithm]["runs"] == len(sweep.seeds)
        assert table[sweep.algorithm]["success_rate"]["mean"] is not None
    assert (from_mlflow / FIGURES[1]).is_file()


# ----------------------------------------------------------------------------------------------
# Bad input: one line, exit status 2, no traceback
# ----------------------------------------------------------------------------------------------


WALLED = {
    "name": "walled",
    "size": [64, 48],
    "cell_size_m": 5.0,
    "start": [5.0, 5.0],
    "goal": [50.0, 30.0],
    "obstacles": [[44, 24, 56, 26], [44, 34, 56, 36], [44, 24, 46, 36], [54, 24, 56, 36]],
}


def bad_input_cases(tmp: Path) -> dict[str, tuple[list[str], str]]:
    """Arguments and the expected part of the one error line, per bad input."""
    map_path = tmp / "walled.json"
    map_path.write_text(json.dumps(WALLED))
    empty = tmp / "empty"
    empty.mkdir(exist_ok=True)
    out = tmp / "out"
    return {
        "unknown algorithm": (
            ["preset=quick", "methods=[ddpg,dqn]", f"out_dir={out}"],
            "methods[1]: Invalid value 'dqn', expected one of"
            " [ddpg, a2c, td3, sac, ppo, astar, astar_vo]",
        ),
        "a seed chosen by hand": (["seed=3", f"out_dir={out}"], "seed: chosen by usv-table4"),
        "unreachable goal": (
            ["preset=quick", "map=file", f"map.path={map_path}", f"out_dir={out}"],
            "map.goal: [50, 30] is unreachable",
        ),
        "empty sweep folder": ([f"from_sweep={empty}"], "from_sweep: no runs in"),
        "no such experiment": (
            ["from_sweep=no-such-experiment", f"logger.store_dir={tmp / 'store'}"],
            "'no-such-experiment' is neither a folder nor an MLflow experiment",
        ),
    }


@pytest.mark.parametrize(
    "case",
    [
        "unknown algorithm",
        "a seed chosen by hand",
        "unreachable goal",
        "empty sweep folder",
        "no such experiment",
    ],
)
def test_bad_input_exits_2_with_one_line(case, tmp_path, capsys, monkeypatch):
    args, expected = bad_input_cases(tmp_path)[case]
    with pytest.raises(SystemExit) as exit_info:
        table4_in_process(monkeypatch, tmp_path, *args, "logger=none")
    assert exit_info.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), lines
    assert expected in lines[0]
    assert not (tmp_path / "out" / "ddpg").exists()  # failed before any training
    assert not (tmp_path / "store").exists()  # no MLflow store created by looking


# ----------------------------------------------------------------------------------------------
# Traffic: the Imazu section
# ----------------------------------------------------------------------------------------------


def test_the_imazu_section_averages_each_run_over_the_cases_then_over_runs(tmp_path):
    def traffic(success, separation, astern):
        rec = record("x", success, 0.0, 30.0, 600.0 if success else None, 0.0, bound=600.0)
        rec.update(
            {"vessel_collision_rate": 1.0 - success, "min_separation_cells": separation,
             "domain_steps": 0.0, "colreg_astern": astern}
        )  # fmt: skip
        return rec

    runs = []
    for seed, (one, two) in enumerate([((1.0, 10.0, 1.0), (0.0, 2.0, 0.0)),
                                       ((0.0, 4.0, 0.0), (0.0, 2.0, None))]):  # fmt: skip
        records = {"example": record("ddpg", 1.0, 0.0, 30.0, 300.0, 1.0),
                   "imazu_01": traffic(*one), "imazu_02": traffic(*two)}  # fmt: skip
        runs.append(make_run("ddpg", seed, records))
    records = {
        "example": record("astar_vo", 1.0, 0.0, 30.0, 300.0, 1.0),
        "imazu_01": traffic(1.0, 12.0, 1.0),
        "imazu_02": traffic(1.0, 11.0, 1.0),
    }
    runs.append(make_run("astar_vo", 0, records))
    table = aggregate(runs)
    case1 = table["imazu"]["imazu_01"]["ddpg"]
    assert case1["success_rate"]["mean"] == 0.5 and case1["min_separation_cells"]["mean"] == 7.0
    summary = table["imazu_summary"]
    # ddpg, each seed over its two cases: success 0.5 and 0.0, separation 6 and 3, astern 0.5
    # and 0.0 (seed 1 has no value on case 2); then over the two seeds, with t(0.975, 1) =
    # 12.706 times the standard deviation over sqrt(2): 0.25 +- 3.18, 4.5 +- 19.06
    t_half = 12.706204736174707 / math.sqrt(2)
    assert summary["ddpg"]["cases"] == 2
    assert summary["ddpg"]["success_rate"]["mean"] == 0.25
    assert summary["ddpg"]["success_rate"]["ci95"] == pytest.approx(t_half * math.sqrt(0.125))
    assert summary["ddpg"]["min_separation_cells"]["mean"] == 4.5
    assert summary["ddpg"]["min_separation_cells"]["ci95"] == pytest.approx(t_half * math.sqrt(4.5))
    assert summary["ddpg"]["colreg_astern"]["mean"] == 0.25
    assert summary["ddpg"]["colreg_astern"]["n"] == 2
    assert summary["astar_vo"]["success_rate"] == {"mean": 1.0, "ci95": None, "n": 1}
    md = table_markdown(table)
    assert "## Traffic: the 22 Imazu cases" in md
    assert "| DDPG | 2 | 0.25 ± 3.18 |" in md
    assert "| A* + velocity obstacles | 2 | 1.00 |" in md
    assert "| imazu_02 | DDPG | 2 | 0.00 ± 0.00 |" in md
    write_tables(table, tmp_path)
    rows = list(csv.DictReader((tmp_path / "table4.csv").open()))
    imazu_rows = [row for row in rows if row["section"] == "imazu_01"]
    assert {row["method"] for row in imazu_rows} == {"ddpg", "astar_vo"}
    assert float(imazu_rows[0]["min_separation_cells_mean"]) == 7.0


def test_with_traffic_the_table_adds_the_collision_avoidance_baseline(tmp_path):
    from usv_rl.apps.table4 import planned_jobs

    cfg = compose(["+experiment=imazu", "methods=[astar]", f"out_dir={tmp_path}"], "table4")
    assert [job[0] for job in planned_jobs(cfg, ["+experiment=imazu"], tmp_path)] == [
        "astar",
        "astar_vo",
    ]
    plain = compose(["methods=[astar]", f"out_dir={tmp_path}"], "table4")
    assert [job[0] for job in planned_jobs(plain, [], tmp_path)] == ["astar"]
