"""Tests for usv_rl.tracking: runs are read back through a fresh MlflowClient and the filesystem."""

from __future__ import annotations

import dataclasses
import os
import pickle
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import torch
from mlflow import MlflowClient
from omegaconf import OmegaConf
from torchrl.record.loggers import Logger

from usv_rl.errors import UsvConfigError
from usv_rl.tracking import (
    PARENT_RUN_ENV,
    LoggerConfig,
    MLflowRunLogger,
    MultirunMLflowCallback,
    NullLogger,
    flatten_params,
    git_commit,
    make_logger,
    parent_run_id_from_env,
    provenance,
    resolve_tracking_uri,
)

MLFLOW_PARAM_LIMIT = 6000  # documented MLflow 3 limit on a param value's length


@pytest.fixture(scope="module")
def sandbox(tmp_path_factory: pytest.TempPathFactory):
    """Offline env, HOME and cwd in a temp dir, one shared store (schema creation is slow)."""
    root = tmp_path_factory.mktemp("tracking")
    guard_db = root / "fluent-guard.db"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("MLFLOW_DISABLE_TELEMETRY", "true")
        mp.setenv("DO_NOT_TRACK", "true")
        mp.setenv("HOME", str(root / "home"))
        mp.setenv("XDG_CONFIG_HOME", str(root / "home" / ".config"))
        mp.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{guard_db}")  # fluent API would land here
        mp.delenv(PARENT_RUN_ENV, raising=False)
        mp.chdir(root)
        yield root
    assert not guard_db.exists(), "something used the global (fluent) MLflow tracking URI"
    assert not (root / "mlruns").exists()
    assert not (root / "home").exists(), "MLflow wrote under HOME"


@pytest.fixture
def cfg(sandbox: Path, request: pytest.FixtureRequest) -> LoggerConfig:
    """Logger config on the shared store, one experiment per test."""
    return LoggerConfig(store_dir=str(sandbox / "store"), experiment=request.node.name)


def client_for(cfg: LoggerConfig) -> MlflowClient:
    """A fresh client on the store, built from the path, not from the code under test."""
    return MlflowClient(tracking_uri=f"sqlite:///{Path(cfg.store_dir) / 'mlflow.db'}")


def history(client: MlflowClient, run_id: str, key: str) -> list[tuple[int, float]]:
    """Metric history as sorted (step, value) pairs."""
    return sorted((m.step, m.value) for m in client.get_metric_history(run_id, key))


def test_run_roundtrip_params_metrics_tags_artifact(cfg: LoggerConfig, sandbox: Path) -> None:
    train_cfg = OmegaConf.create(
        {"algo": {"lr": 1e-3, "gamma": 0.99, "net": {"hidden": [64, 64]}}, "seed": 7, "name": None}
    )
    report = sandbox / "report.txt"
    report.write_text("hello artifact")
    with make_logger(cfg, tags={"purpose": "test"}) as lg:
        assert isinstance(lg, MLflowRunLogger) and isinstance(lg, Logger)
        lg.log_hparams(train_cfg)
        for step in range(4):
            lg.log_metrics({"train/reward": 0.5 * step, "loss": torch.tensor(10.0 - step)}, step)
        lg.log_scalar("eval/success", 1.0, step=3)
        lg.log_artifact(report, artifact_path="reports")
        run_id = lg.run_id

    client = client_for(cfg)
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED"
    assert run.data.params == {
        "algo.lr": "0.001",
        "algo.gamma": "0.99",
        "algo.net.hidden": "[64, 64]",
        "seed": "7",
        "name": "None",
    }
    assert history(client, run_id, "train/reward") == [(0, 0.0), (1, 0.5), (2, 1.0), (3, 1.5)]
    assert history(client, run_id, "loss") == [(0, 10.0), (1, 9.0), (2, 8.0), (3, 7.0)]
    assert history(client, run_id, "eval/success") == [(3, 1.0)]
    assert run.data.tags["purpose"] == "test"
    assert [a.path for a in client.list_artifacts(run_id, "reports")] == ["reports/report.txt"]
    experiment = client.get_experiment(run.info.experiment_id)
    assert experiment.name == cfg.experiment
    assert experiment.artifact_location == str(Path(cfg.store_dir) / "mlartifacts")
    stored = Path(cfg.store_dir) / "mlartifacts" / run_id / "artifacts" / "reports" / "report.txt"
    assert stored.read_text() == "hello artifact"


def test_two_runs_in_one_process_even_overlapping(cfg: LoggerConfig) -> None:
    first = make_logger(cfg)
    second = make_logger(cfg)
    first.log_scalar("x", 1.0, step=0)
    second.log_scalar("x", 2.0, step=0)
    first.end()
    second.end()
    third = make_logger(cfg)
    third.end()
    client = client_for(cfg)
    ids = [first.run_id, second.run_id, third.run_id]
    assert len(set(ids)) == 3
    assert [client.get_run(i).info.status for i in ids] == ["FINISHED"] * 3
    assert history(client, first.run_id, "x") == [(0, 1.0)]
    assert history(client, second.run_id, "x") == [(0, 2.0)]


def test_keyboard_interrupt_marks_killed_and_keeps_metrics(cfg: LoggerConfig) -> None:
    with pytest.raises(KeyboardInterrupt), make_logger(cfg) as lg:
        lg.log_metrics({"reward": 1.0}, step=0)
        lg.log_metrics({"reward": 2.0}, step=1)
        raise KeyboardInterrupt
    client = client_for(cfg)
    assert client.get_run(lg.run_id).info.status == "KILLED"
    assert history(client, lg.run_id, "reward") == [(0, 1.0), (1, 2.0)]


def test_exception_marks_failed_and_reraises(cfg: LoggerConfig) -> None:
    with pytest.raises(RuntimeError, match="boom"), make_logger(cfg) as lg:
        raise RuntimeError("boom")
    assert client_for(cfg).get_run(lg.run_id).info.status == "FAILED"


def test_resume_appends_to_same_run_and_params_are_immutable(cfg: LoggerConfig) -> None:
    hparams = {"algo": {"lr": 0.01}, "seed": 1}
    with make_logger(cfg) as lg:
        lg.log_hparams(hparams)
        lg.log_metrics({"reward": 1.0}, step=0)
        lg.log_metrics({"reward": 2.0}, step=1)
    with make_logger(cfg, run_id=lg.run_id) as resumed:
        assert resumed.run_id == lg.run_id
        assert client_for(cfg).get_run(lg.run_id).info.status == "RUNNING"
        resumed.log_hparams({**hparams, "extra": {"note": "resumed"}})  # identical keys skipped
        resumed.log_metrics({"reward": 3.0}, step=2)
        with pytest.raises(UsvConfigError, match="algo.lr"):
            resumed.log_hparams({"algo": {"lr": 0.02}})
    client = client_for(cfg)
    run = client.get_run(lg.run_id)
    assert run.info.status == "FINISHED"
    assert run.data.params == {"algo.lr": "0.01", "seed": "1", "extra.note": "resumed"}
    assert history(client, lg.run_id, "reward") == [(0, 1.0), (1, 2.0), (2, 3.0)]
    assert len(client.search_runs([run.info.experiment_id])) == 1


def test_resume_unknown_run_is_a_user_error(cfg: LoggerConfig) -> None:
    with pytest.raises(UsvConfigError, match="run_id"):
        make_logger(cfg, run_id="0" * 32)


def test_long_param_values_are_truncated(cfg: LoggerConfig) -> None:
    with make_logger(cfg) as lg:
        lg.log_hparams({"map": {"obstacles": "x" * (MLFLOW_PARAM_LIMIT + 500)}})
        lg.log_hparams({"map": {"obstacles": "x" * (MLFLOW_PARAM_LIMIT + 500)}})  # same: skipped
    assert client_for(cfg).get_run(lg.run_id).data.params["map.obstacles"] == (
        "x" * MLFLOW_PARAM_LIMIT
    )


@dataclass
class _Algo:
    lr: float = 3e-4
    layers: list[int] = field(default_factory=lambda: [32, 32])


@dataclass
class _Train:
    algo: _Algo = field(default_factory=_Algo)
    steps: int = 100


def test_flatten_params_accepts_dataclasses() -> None:
    flat = flatten_params(_Train())
    assert flat == {"algo.lr": "0.0003", "algo.layers": "[32, 32]", "steps": "100"}


def test_video_and_histogram(cfg: LoggerConfig) -> None:
    video = torch.zeros(3, 3, 4, 5, dtype=torch.uint8)  # [T, C, H, W]
    with make_logger(cfg) as lg:
        lg.log_video("clip", video, step=2)
        lg.log_histogram("action", [1.0, 2.0, 6.0], step=5)
    client = client_for(cfg)
    assert [a.path for a in client.list_artifacts(lg.run_id, "videos")] == [
        "videos/clip_step_000002.gif"
    ]
    assert history(client, lg.run_id, "action/min") == [(5, 1.0)]
    assert history(client, lg.run_id, "action/mean") == [(5, 3.0)]
    assert history(client, lg.run_id, "action/max") == [(5, 6.0)]


def test_state_dict_carries_run_id(cfg: LoggerConfig) -> None:
    with make_logger(cfg) as lg:
        assert lg.state_dict()["local"]["run_id"] == lg.run_id


def test_relative_store_dir_gives_absolute_sqlite_uri(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    uri = resolve_tracking_uri(LoggerConfig(store_dir="runs/store"))
    assert uri == "sqlite:///" + str(tmp_path.resolve() / "runs" / "store" / "mlflow.db")
    assert uri.startswith("sqlite:////")
    from_dictconfig = OmegaConf.merge(OmegaConf.structured(LoggerConfig), {"store_dir": "s"})
    assert resolve_tracking_uri(from_dictconfig) == f"sqlite:///{tmp_path.resolve()}/s/mlflow.db"
    assert resolve_tracking_uri(LoggerConfig(tracking_uri="http://host:5000")) == "http://host:5000"
    assert not (tmp_path / "runs").exists()  # resolving creates nothing


@pytest.mark.parametrize(
    ("changes", "field_name"),
    [
        ({"backend": "wandb"}, "logger.backend"),
        ({"log_every": 0}, "logger.log_every"),
        ({"tracking_uri": "file:///tmp/mlruns"}, "logger.tracking_uri"),
        ({"tracking_uri": "./mlruns"}, "logger.tracking_uri"),
    ],
)
def test_bad_config_is_a_user_error(changes: dict, field_name: str) -> None:
    with pytest.raises(UsvConfigError, match=field_name):
        make_logger({**dataclasses.asdict(LoggerConfig()), **changes})
    with pytest.raises(UsvConfigError, match=field_name):
        make_logger(dataclasses.replace(LoggerConfig(), **changes))


def test_unknown_field_is_a_user_error() -> None:
    with pytest.raises(UsvConfigError, match="logger.colour"):
        make_logger({"colour": "red"})


def test_null_logger_does_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with make_logger(LoggerConfig(backend="none", log_every=5)) as lg:
        assert isinstance(lg, NullLogger) and isinstance(lg, Logger)
        assert lg.run_id is None
        lg.log_hparams({"a": {"b": 1}})
        assert lg.log_metrics({"r": torch.tensor(2.0)}, step=1) == {"r": 2.0}
        lg.log_scalar("r", 1.0)
        lg.log_artifact(tmp_path / "missing.txt")
        lg.set_tags({"t": 1})
        assert [i for i in range(12) if lg.should_log(i)] == [0, 5, 10]
    assert list(tmp_path.iterdir()) == []


def test_multirun_callback_parent_run_and_child_nesting(
    cfg: LoggerConfig, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(PARENT_RUN_ENV, raising=False)
    config = OmegaConf.create(
        {"logger": OmegaConf.structured(cfg), "hydra": {"sweep": {"dir": "multirun/sweep-1"}}}
    )
    callback = MultirunMLflowCallback()
    callback.on_multirun_start(config)
    parent_id = callback.parent_run_id
    assert parent_id is not None and os.environ[PARENT_RUN_ENV] == parent_id

    with make_logger(config.logger) as child:  # job in the same process (basic launcher)
        child.log_scalar("reward", 1.0, step=0)

    worker_copy = pickle.loads(pickle.dumps(callback))  # what a joblib worker receives
    monkeypatch.delenv(PARENT_RUN_ENV)
    worker_copy.on_job_start(config.logger, task_function=None)
    assert parent_run_id_from_env() == parent_id
    worker_copy.on_job_end(config.logger, job_return=None)
    assert parent_run_id_from_env() is None
    monkeypatch.setenv(PARENT_RUN_ENV, parent_id)

    callback.on_multirun_end(config)
    assert PARENT_RUN_ENV not in os.environ
    client = client_for(cfg)
    parent = client.get_run(parent_id)
    assert parent.info.status == "FINISHED"
    assert parent.info.run_name == "multirun/sweep-1"
    assert parent.data.tags["usv_rl.sweep_dir"].endswith("multirun/sweep-1")
    child_run = client.get_run(child.run_id)
    assert child_run.data.tags["mlflow.parentRunId"] == parent_id
    assert child_run.info.experiment_id == parent.info.experiment_id


def test_multirun_callback_skips_backend_none(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PARENT_RUN_ENV, raising=False)
    callback = MultirunMLflowCallback()
    callback.on_multirun_start(OmegaConf.create({"logger": {"backend": "none"}}))
    callback.on_multirun_end(OmegaConf.create({}))
    assert callback.parent_run_id is None and PARENT_RUN_ENV not in os.environ


def test_git_commit(tmp_path: Path) -> None:
    assert git_commit(tmp_path) is None
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    (tmp_path / "f.txt").write_text("x")
    subprocess.run([*git, "add", "f.txt"], check=True)
    subprocess.run([*git, "commit", "-q", "-m", "c"], check=True)
    expected = subprocess.run(
        [*git, "log", "-1", "--format=%h"], check=True, capture_output=True, text=True
    ).stdout.strip()
    assert git_commit(tmp_path) == expected


def test_provenance_names_this_checkout_and_this_machine() -> None:
    repo = Path(__file__).resolve().parent.parent
    head = subprocess.run(
        ["git", "-C", str(repo), "log", "-1", "--format=%h"], capture_output=True, text=True
    ).stdout.strip()
    record = provenance()
    assert record["commit"] == (head or None)
    assert set(record) == {"commit", "machine"}
    assert record["machine"]["torch_threads"] == torch.get_num_threads()


def test_a_fetched_checkpoint_is_downloaded_once_and_removed_with_the_process_folder(
    cfg: LoggerConfig, sandbox: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A run's checkpoint artifact, fetched for a run id this machine has no file of: one
    download for any number of reads, all in one folder that remove_fetched_checkpoints (run at
    exit) deletes; a run without the artifact gives None and leaves nothing behind."""
    import usv_rl.tracking as tracking

    source = sandbox / "made-elsewhere" / "checkpoint.pt"
    source.parent.mkdir()
    torch.save({"frames": 123}, source)
    with make_logger(cfg) as lg:
        lg.log_artifact(source)
        with_artifact = lg.run_id
    with make_logger(cfg) as lg:
        without = lg.run_id
    source.unlink()

    downloads = []
    real = MlflowClient.download_artifacts

    def counting(self, run_id, path, dst_path=None):
        downloads.append(run_id)
        return real(self, run_id, path, dst_path)

    monkeypatch.setattr(MlflowClient, "download_artifacts", counting)
    first = tracking.find_checkpoint(with_artifact, cfg)
    second = tracking.find_checkpoint(with_artifact, cfg)
    assert first == second and torch.load(first)["frames"] == 123
    assert downloads == [with_artifact]
    folder = tracking.fetched_checkpoints_folder()
    assert first.is_relative_to(folder)
    assert tracking.fetch_checkpoint_artifact(cfg, without) is None
    assert sorted(p.name for p in folder.iterdir()) == [with_artifact]
    tracking.remove_fetched_checkpoints()
    assert not folder.exists()
    third = tracking.find_checkpoint(with_artifact, cfg)  # a fresh folder after removal
    assert third.is_file() and not third.is_relative_to(folder)
    tracking.remove_fetched_checkpoints()
