"""End to end: a smoke training through the real CLI, read back from MLflow; resume; Ctrl-C."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import run_in_process, sandbox_env

# Its tests share slow fixtures: one pytest-xdist worker runs them all.
pytestmark = pytest.mark.xdist_group("train")

SMOKE = ["budget=smoke", "algo=ddpg_smoke", "env.max_steps=100"]


def cli_env(tmp_path: Path) -> dict[str, str]:
    return sandbox_env(tmp_path)


def test_cli_env_drops_a_parent_run_id_of_the_caller(tmp_path, monkeypatch):
    monkeypatch.setenv("USV_RL_PARENT_RUN_ID", "0123abcd")
    assert "USV_RL_PARENT_RUN_ID" not in cli_env(tmp_path)


def train_cli(tmp_path: Path, *overrides: str, **kwargs) -> subprocess.CompletedProcess:
    args = [
        sys.executable,
        "-m",
        "usv_rl.apps.train",
        *SMOKE,
        f"logger.store_dir={tmp_path / 'store'}",
        *overrides,
    ]
    return subprocess.run(
        args, cwd=tmp_path, env=cli_env(tmp_path), capture_output=True, text=True, **kwargs
    )


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("smoke")
    run_dir = tmp / "run"
    result = train_cli(tmp, f"hydra.run.dir={run_dir}", timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return tmp, run_dir, result


def test_a_run_ends_with_its_folder_figures_and_the_mlflow_command(smoke_run):
    tmp, run_dir, result = smoke_run
    lines = result.stdout.splitlines()
    assert f"run directory: {run_dir.resolve()}" in lines
    record = json.loads((run_dir / "eval.json").read_text())["paper"]
    shown = [line for line in lines if line.strip().startswith("paper (")]
    assert shown == [
        f"  paper ({record['episodes']} episodes): success {record['success_rate']:.2f}"
        + f" (reached {record['reach_rate']:.2f}), path "
        + (
            "-"
            if record["path_length_m"] is None
            else f"{record['path_length_m']:.0f} m (x{record['path_ratio']:.3f} the bound)"
        )
        + ", turns "
        + ("-" if record["turns"] is None else f"{record['turns']:.1f}")
        + f", collisions {record['collisions']:.2f}"
    ]
    store = (tmp / "store" / "mlflow.db").resolve()
    assert any(line.endswith(f"mlflow ui --backend-store-uri sqlite:///{store}") for line in lines)
    # progress and results only: the prioritized sampler's numpy DeprecationWarning is silenced
    assert "DeprecationWarning" not in result.stderr


def client_for(tmp: Path):
    from mlflow import MlflowClient

    return MlflowClient(tracking_uri=f"sqlite:///{tmp / 'store' / 'mlflow.db'}")


def test_smoke_training_logs_a_complete_mlflow_run(smoke_run):
    tmp, run_dir, _ = smoke_run
    client = client_for(tmp)
    experiment = client.get_experiment_by_name("usv-rl")
    (run,) = client.search_runs([experiment.experiment_id])
    assert run.info.status == "FINISHED"
    params = run.data.params
    assert params["algo.actor_lr"] == "0.001"
    assert params["algo.n_steps"] == "8"
    assert params["map.name"] == "paper"
    assert params["reward.name"] == "shaped"
    tags = run.data.tags
    assert tags["algorithm"] == "ddpg" and tags["map"] == "paper" and tags["seed"] == "0"
    metrics = run.data.metrics
    for key in ("loss_value", "loss_actor", "fps", "reward_term/goal", "reward_term/steering"):
        assert key in metrics, key
    history = client.get_metric_history(run.info.run_id, "frames")
    assert [m.value for m in history] == [256.0 * i for i in range(1, 9)]
    artifacts = {a.path for a in client.list_artifacts(run.info.run_id)}
    for name in (
        "config.yaml",
        "machine.json",
        "checkpoint.pt",
        "eval.json",
        "reward_curve.png",
        "cumulative_steps.png",
        "trajectories.png",
    ):
        assert name in artifacts, name
    record = json.loads((run_dir / "eval.json").read_text())
    for set_name in ("paper", "held_out"):
        assert set(record[set_name]) >= {
            "algorithm",
            "map",
            "episodes",
            "success_rate",
            "avg_reward",
            "avg_steps",
            "path_length_m",
            "turns",
            "collisions",
        }


def test_resume_continues_the_same_run_and_step_counter(smoke_run, tmp_path):
    tmp, run_dir, _ = smoke_run
    client = client_for(tmp)
    (run,) = client.search_runs([client.get_experiment_by_name("usv-rl").experiment_id])
    resumed_dir = tmp / "resumed"
    result = train_cli(
        tmp,
        f"resume={run.info.run_id}",
        "budget.total_frames=3072",
        f"hydra.run.dir={resumed_dir}",
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    history = client.get_metric_history(run.info.run_id, "frames")
    assert sorted(m.value for m in history)[-1] == 3072.0
    assert len(client.search_runs([run.info.experiment_id])) == 1  # same run, not a new one
    state = torch.load(resumed_dir / "checkpoint.pt", weights_only=False)
    assert state["counters"]["frames"] == 3072
    assert state["counters"]["iteration"] == 12


def test_a_bad_value_through_the_console_script_exits_2_with_one_line(tmp_path):
    result = train_cli(tmp_path, "algo.actor_lr=fast", "logger=none", timeout=120)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert lines == [
        "error: algo.actor_lr: Value 'fast' of type 'str' could not be converted to Float"
        " (Error merging override algo.actor_lr=fast)"
    ]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("algo.actor_lr=fast", "algo.actor_lr: Value 'fast'"),
        ("algo.bogus=1", "algo.bogus: Key 'bogus' not in 'DDPGConfig'"),
        ("algo=dqn", "Could not find 'algo/dqn'"),
        ("resume=/no/such/checkpoint.pt", "resume: '/no/such/checkpoint.pt'"),
        ("algo.replay=lifo", "algo.replay: Invalid value 'lifo', expected one of [uniform,"),
        ("budget.checkpoint_every=0", "budget.checkpoint_every: 0 must be >= 1"),
        ("device=tpu", "device: 'tpu' is not one of cpu, cuda, cuda:N, mps"),
    ],
)
def test_bad_config_values_exit_2_with_one_line(tmp_path, monkeypatch, capsys, override, message):
    assert run_in_process(monkeypatch, tmp_path, "train", *SMOKE, override, "logger=none") == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], lines
    assert not [path for path in tmp_path.rglob("*") if path.is_file()]  # no run folder left


def test_usv_evaluate_scores_a_checkpoint_on_another_map(smoke_run, tmp_path, monkeypatch, capsys):
    _, run_dir, _ = smoke_run
    out = tmp_path / "e.json"
    checkpoint = f"checkpoint={run_dir / 'checkpoint.pt'}"
    args = (checkpoint, "map=cluttered", "episodes=3", f"out={out}")
    assert run_in_process(monkeypatch, tmp_path, "evaluate", *args) == 0
    record = json.loads(out.read_text())
    assert record["cluttered"]["map"] == "cluttered" and record["cluttered"]["episodes"] == 3
    assert record["held_out"]["episodes"] == 3
    assert (tmp_path / "trajectories.png").exists()
    capsys.readouterr()
    missing = run_in_process(monkeypatch, tmp_path, "evaluate", f"checkpoint={tmp_path / 'none'}")
    assert missing == 2
    assert (
        capsys.readouterr().err.strip()
        == f"error: checkpoint: '{tmp_path / 'none'}' does not exist"
    )


def test_usv_evaluate_sweeps_maps(smoke_run, tmp_path, monkeypatch):
    from usv_rl.apps.evaluate import cli

    _, run_dir, _ = smoke_run
    sweep = tmp_path / "sweep"
    monkeypatch.chdir(tmp_path)
    args = [
        "-m",
        f"checkpoint={run_dir / 'checkpoint.pt'}",
        "map=harbor,channel",
        "episodes=1",
        "env.max_steps=60",
        "out=${hydra:runtime.output_dir}/e.json",
        f"hydra.sweep.dir={sweep}",
    ]
    monkeypatch.setattr(sys, "argv", ["usv-evaluate", *args])
    cli()
    for job, name in enumerate(("harbor", "channel")):
        record = json.loads((sweep / str(job) / "e.json").read_text())
        assert record[name]["episodes"] == 1 and record["held_out"]["episodes"] == 1


@pytest.mark.parametrize("algorithm", ["td3", "sac", "ppo"])
def test_each_new_learner_trains_and_evaluates_through_the_cli(
    algorithm, tmp_path, monkeypatch, capsys
):
    run_dir = tmp_path / "run"
    args = [
        "budget=smoke",
        f"algo={algorithm}_smoke",
        "env.max_steps=60",
        "logger=none",
        f"hydra.run.dir={run_dir}",
    ]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0
    assert f"run directory: {run_dir.resolve()}" in capsys.readouterr().out
    records = json.loads((run_dir / "eval.json").read_text())
    assert set(records) == {"paper", "held_out"}
    for record in records.values():
        assert record["algorithm"] == algorithm
        assert 0.0 <= record["success_rate"] <= record["reach_rate"] <= 1.0
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert state["config"]["algo"]["name"] == algorithm
    assert state["counters"]["frames"] == 2048


def test_max_minutes_stops_training_after_the_iteration_that_passes_it(
    tmp_path, monkeypatch, capsys
):
    run_dir = tmp_path / "run"
    args = [*SMOKE, "budget.max_minutes=1e-6", "logger=none", f"hydra.run.dir={run_dir}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0
    counters = torch.load(run_dir / "checkpoint.pt", weights_only=False)["counters"]
    assert counters["iteration"] == 1 and counters["frames"] == 256  # of 2048
    assert 0 < counters["train_s"] < 60
