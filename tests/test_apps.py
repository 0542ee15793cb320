"""The four console scripts are Hydra apps: ``--help``, ``--cfg job`` and ``-m`` sweeps work, and
every user error is one line with exit status 2 (run in this process, as the console scripts
run them)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from conftest import run_in_process

APPS = ("usv-train", "usv-evaluate", "usv-plan", "usv-table4")
OWN_KEYS = {  # each app's own top-level options, beside the usv-train config
    "usv-train": {"seed", "device", "resume"},
    "usv-evaluate": {"checkpoint", "episodes", "out"},
    "usv-plan": {"planner", "episodes", "out", "picture"},
    "usv-table4": {"planner", "methods", "seeds", "smooth", "out_dir", "from_sweep"},
}


def run_app(monkeypatch, tmp_path: Path, app: str, *args: str) -> int:
    """Run a console script with ``args`` in ``tmp_path``; its exit status (0 if it returned)."""
    return run_in_process(monkeypatch, tmp_path, app.removeprefix("usv-"), *args)


@pytest.mark.parametrize("app", APPS)
def test_help_names_the_app_and_its_groups(app, monkeypatch, tmp_path, capsys):
    assert run_app(monkeypatch, tmp_path, app, "--help") == 0
    shown = capsys.readouterr().out
    assert shown.startswith(app)
    for group in ("map", "env", "reward", "algo", "logger", "budget", "experiment"):
        assert f"\n{group}: " in shown, group
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("app", APPS)
def test_cfg_job_prints_the_composed_config(app, monkeypatch, tmp_path, capsys):
    args = ["checkpoint=c.pt"] if app == "usv-evaluate" else []
    assert run_app(monkeypatch, tmp_path, app, "--cfg", "job", "map=harbor", *args) == 0
    cfg = yaml.safe_load(capsys.readouterr().out)
    assert cfg["map"]["name"] == "harbor"
    assert set(cfg) >= {"map", "env", "reward", "algo", "logger", "budget"} | OWN_KEYS[app]
    assert not list(tmp_path.iterdir())  # showing the config runs nothing


@pytest.mark.parametrize("app", APPS)
@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["env.n_rays=many"], "env.n_rays: Value 'many' of type 'str' could not be converted"),
        (["map=atlantis"], "Could not find 'map/atlantis'"),
        (["reward.goal=nan"], "reward.goal: nan must be finite"),
        (["--cfg", "job", "budget.total_frames=abc"], "budget.total_frames: Value 'abc'"),
    ],
)
def test_user_errors_are_one_line_and_exit_2(app, args, expected, monkeypatch, tmp_path, capsys):
    more = ["checkpoint=c.pt"] if app == "usv-evaluate" else []
    assert run_app(monkeypatch, tmp_path, app, *args, *more, "logger=none") == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0], lines
    assert not [p for p in tmp_path.rglob("*") if p.is_file()]  # nothing written


def test_plan_sweeps_two_planners(monkeypatch, tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", "planner=astar,theta_star", "map=harbor", f"hydra.sweep.dir={sweep}"]
    assert run_app(monkeypatch, tmp_path, "usv-plan", *args) == 0
    records = {
        name: json.loads((tmp_path / "outputs" / "plan" / f"harbor_{name}.json").read_text())
        for name in ("astar", "theta_star")
    }
    assert {r["algorithm"] for r in records.values()} == {"astar", "theta_star"}
    for record in records.values():  # the exact shortest path bounds every plan from below
        assert record["planned_length_m"] >= record["shortest_path_length_m"] - 1e-6
    assert not (tmp_path / "outputs" / "mlflow.db").exists()  # planning logs no runs


def test_table4_sweeps_two_rewards(monkeypatch, tmp_path):
    sweep = tmp_path / "sweep"
    args = ["-m", "preset=quick", "methods=[astar]", "reward=paper,shaped", "logger=none"]
    assert run_app(monkeypatch, tmp_path, "usv-table4", *args, f"hydra.sweep.dir={sweep}") == 0
    tables = [json.loads((sweep / str(job) / "table4.json").read_text()) for job in (0, 1)]
    rewards = [table["astar"]["avg_reward"]["mean"] for table in tables]
    assert rewards[0] != rewards[1]  # the same A* path, scored under two rewards
    assert tables[0]["astar"]["path_length_m"] == tables[1]["astar"]["path_length_m"]


def test_table4_moves_a_seed_folder_of_another_run_aside(monkeypatch, tmp_path):
    """An interrupted or other-config seed folder is kept beside the new run, not refused."""
    from usv_rl.apps.table4 import one_run
    from usv_rl.config import compose

    out = tmp_path / "out"
    job = compose(["preset=quick", "methods=[astar]", "logger=none", f"out_dir={out}"], "table4")
    seed_dir = out / "astar" / "seed0"
    seed_dir.mkdir(parents=True)
    (seed_dir / "checkpoint.pt").write_bytes(b"an interrupted run")
    monkeypatch.chdir(tmp_path)
    run = one_run("astar", job, seed_dir, [])
    (aside,) = (out / "astar").glob("seed0.replaced-*")
    assert (aside / "checkpoint.pt").read_bytes() == b"an interrupted run"
    assert run["method"] == "astar" and (seed_dir / "table4_run.json").is_file()


def test_table4_reuses_a_run_saved_before_a_field_was_added(tmp_path):
    """A finished run whose saved config lacks a field read back at its default is this
    config's run; one that lacks A2C's target_kl ran without the adaptive rate, so it is not."""
    from usv_rl.config import compose
    from usv_rl.runs import RUN_FILE, container, reusable

    def reused(config):
        (tmp_path / RUN_FILE).write_text(json.dumps({"method": "a2c", "config": config}))
        return reusable(tmp_path, job)

    def without(node, field):
        config = container(job)
        del config[node][field]
        return config

    job = compose(["preset=quick", "algo=a2c", "logger=none", f"out_dir={tmp_path}"], "table4")
    assert reused(container(job))["method"] == "a2c"
    # its default: what the run did
    assert reused(without("budget", "check_shield_steps"))["method"] == "a2c"
    # read back as None, where the job has 0.01
    assert job.algo.target_kl == 0.01 and reused(without("algo", "target_kl")) is None
    assert job.algo.restart_frames is not None and reused(without("algo", "restart_frames")) is None
    other = container(job)
    other["budget"]["solved_success_rate"] = 0.5  # a run of another config
    assert reused(other) is None
    for broken in ({**container(job), "budget": None}, {**container(job), "algo": {"name": []}}):
        assert reused(broken) is None  # a damaged record is rerun, not a crash
    assert reused(None) is None  # a record without a config
