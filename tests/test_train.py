"""End to end: a smoke training through the real CLI, read back from MLflow; resume; Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

REPO = Path(__file__).resolve().parent.parent
SMOKE = [
    "budget=smoke",
    "algo.num_envs=4",
    "algo.frames_per_batch=256",
    "algo.init_random_frames=512",
    "algo.batch_size=64",
    "algo.buffer_size=8192",
    "algo.utd_ratio=0.05",
]


def cli_env(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO)
    env["MLFLOW_DISABLE_TELEMETRY"] = "true"
    env.pop(os.environ.get("USV_RL_PARENT_RUN_ID", "USV_RL_PARENT_RUN_ID"), None)
    env["HOME"] = str(tmp_path)
    return env


def train_cli(tmp_path: Path, *overrides: str, **kwargs) -> subprocess.CompletedProcess:
    args = [
        sys.executable,
        "-m",
        "usv_rl.train",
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
    return tmp, run_dir


def client_for(tmp: Path):
    from mlflow import MlflowClient

    return MlflowClient(tracking_uri=f"sqlite:///{tmp / 'store' / 'mlflow.db'}")


def test_smoke_training_logs_a_complete_mlflow_run(smoke_run):
    tmp, run_dir = smoke_run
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
    tmp, run_dir = smoke_run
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


def test_sigint_saves_a_checkpoint_and_marks_the_run_killed(tmp_path):
    run_dir = tmp_path / "run"
    args = [
        sys.executable,
        "-m",
        "usv_rl.train",
        *SMOKE,
        "budget.total_frames=1000000",
        f"logger.store_dir={tmp_path / 'store'}",
        f"hydra.run.dir={run_dir}",
    ]
    proc = subprocess.Popen(args, cwd=tmp_path, env=cli_env(tmp_path), stderr=subprocess.PIPE)
    deadline = time.time() + 240
    while not (run_dir / "checkpoint.pt").exists() and time.time() < deadline:
        time.sleep(0.5)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    assert proc.returncode != 0
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert state["counters"]["frames"] > 0
    client = client_for(tmp_path)
    (run,) = client.search_runs([client.get_experiment_by_name("usv-rl").experiment_id])
    assert run.info.status == "KILLED"
    assert client.get_metric_history(run.info.run_id, "frames")  # metrics logged before survive


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("algo.actor_lr=fast", "algo.actor_lr=fast"),
        ("algo.bogus=1", "algo.bogus"),
        ("algo=sac", "algo/sac"),
        ("resume=/no/such/checkpoint.pt", "resume: '/no/such/checkpoint.pt'"),
        ("algo.replay=lifo", "algo.replay: 'lifo'"),
    ],
)
def test_bad_config_values_exit_2_with_one_line(tmp_path, override, message):
    result = train_cli(tmp_path, override, "logger=none", timeout=120)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = [line for line in result.stderr.splitlines() if line.startswith("error:")]
    assert len(lines) == 1 and message in lines[0], result.stderr[-2000:]
    assert "Traceback" not in result.stderr


def test_usv_evaluate_scores_a_checkpoint_on_another_map(smoke_run, tmp_path):
    _, run_dir = smoke_run
    out = tmp_path / "e.json"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "usv_rl.evaluate",
            f"checkpoint={run_dir / 'checkpoint.pt'}",
            "map=cluttered",
            "episodes=3",
            f"out={out}",
        ],
        cwd=tmp_path,
        env=cli_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    record = json.loads(out.read_text())
    assert record["cluttered"]["map"] == "cluttered" and record["cluttered"]["episodes"] == 3
    assert (tmp_path / "trajectories.png").exists()
    missing = subprocess.run(
        [sys.executable, "-m", "usv_rl.evaluate", f"checkpoint={tmp_path / 'none.pt'}"],
        cwd=tmp_path,
        env=cli_env(tmp_path),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert missing.returncode == 2 and "checkpoint:" in missing.stderr
    assert "Traceback" not in missing.stderr
