"""MLflow tracking: a TorchRL `Logger` on an embedded SQLite store, a Hydra multirun callback, and
the queries that read runs back (a run's checkpoint for resume, a sweep's runs for Table 4).

One concept, every place usv-rl talks to MLflow, so its store, client and telemetry rules live
once; hence over 400 lines.

Why not `torchrl.record.loggers.MLFlowLogger`: its `get_logger("mlflow", ...)` builds a `file://`
store that MLflow 3 refuses, it never ends its run (a second run in one process fails with "run
already active") and it logs each top-level config group as one string param. This module talks
to MLflow only through an explicit `MlflowClient`, so no global active-run state is touched.

Multirun wiring (lead, in `conf/config.yaml`)::

    hydra:
      callbacks:
        mlflow:
          _target_: usv_rl.tracking.MultirunMLflowCallback

The callback makes one parent run per sweep and exports its id in `USV_RL_PARENT_RUN_ID`;
`make_logger` nests every job's run under it (tag `mlflow.parentRunId`).
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any
from urllib.parse import urlparse

import torch
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, ListConfig, OmegaConf
from torch import Tensor
from torchrl.record.loggers import Logger
from torchrl.record.loggers.common import _make_metrics_safe

from usv_rl.checkpoint import CHECKPOINT_NAME, load_checkpoint
from usv_rl.devices import machine
from usv_rl.errors import UsvConfigError
from usv_rl.fields import as_schema, check_fields, ranged

try:
    import fcntl
except ImportError:  # not POSIX: no cross-process lock around SQLite schema creation
    fcntl = None

if TYPE_CHECKING:
    from mlflow import MlflowClient
    from mlflow.entities import Run

PARENT_RUN_ENV = "USV_RL_PARENT_RUN_ID"
PARENT_RUN_TAG = "mlflow.parentRunId"
GIT_COMMIT_TAG = "mlflow.source.git.commit"
SWEEP_DIR_TAG = "usv_rl.sweep_dir"
CHECKPOINT_TAG = "usv_rl.checkpoint"  # a training run's checkpoint file, for resume=<run id>
STALE_TAG = "usv_rl.stale_run"  # set when a resume finds its run RUNNING with nobody training
END_STATUSES = ("FINISHED", "KILLED", "FAILED")
DB_FILE_NAME = "mlflow.db"
ARTIFACT_DIR_NAME = "mlartifacts"
GIT_TIMEOUT_S = 5.0
SERVER_TIMEOUT_S = 5.0


class Backend(StrEnum):
    """Where runs are tracked."""

    mlflow = "mlflow"
    none = "none"  # nothing is logged


@dataclass
class LoggerConfig:
    """Experiment tracking settings (Hydra group `logger`)."""

    backend: Backend = Backend.mlflow
    experiment: str = "usv-rl"
    tracking_uri: str | None = None  # None: sqlite:///<store_dir>/mlflow.db (absolute)
    store_dir: str = "outputs"  # relative paths resolve against the working directory
    artifact_dir: str | None = None  # None: <store_dir>/mlartifacts (absolute)
    run_name: str | None = None  # None: MLflow picks a random name
    log_every: int = ranged(1, ge=1)  # training iterations between two metric logs

    def __post_init__(self) -> None:
        check_fields(self, "logger")
        if not self.experiment:
            raise UsvConfigError(f"logger.experiment: {self.experiment!r} must be a non-empty name")


def logger_config(cfg: LoggerConfig | DictConfig | Mapping[str, Any]) -> LoggerConfig:
    """`cfg` as a checked `LoggerConfig` (accepts the dataclass, a DictConfig or a dict)."""
    return as_schema(cfg, LoggerConfig, "logger")


def _store_dir(cfg: LoggerConfig) -> Path:
    """Absolute store directory (relative `store_dir` is taken from the working directory)."""
    return Path(cfg.store_dir).expanduser().resolve()


def resolve_tracking_uri(cfg: LoggerConfig | DictConfig) -> str:
    """Tracking URI: `cfg.tracking_uri`, or an absolute `sqlite:///` URI under `store_dir`."""
    cfg = logger_config(cfg)
    if cfg.tracking_uri is None:
        return f"sqlite:///{_store_dir(cfg) / DB_FILE_NAME}"
    allow_file_store = os.environ.get("MLFLOW_ALLOW_FILE_STORE", "").lower() in ("1", "true")
    if urlparse(cfg.tracking_uri).scheme in ("", "file") and not allow_file_store:
        raise UsvConfigError(
            f"logger.tracking_uri: {cfg.tracking_uri!r} is a file store, which MLflow 3 refuses;"
            " use null (embedded SQLite), sqlite:///ABS/PATH.db or http://HOST:PORT"
        )
    return cfg.tracking_uri


def resolve_artifact_location(cfg: LoggerConfig | DictConfig) -> str | None:
    """Artifact root for a new experiment: absolute `artifact_dir` or `<store_dir>/mlartifacts`."""
    cfg = logger_config(cfg)
    if cfg.artifact_dir is not None:
        return str(Path(cfg.artifact_dir).expanduser().resolve())
    if urlparse(resolve_tracking_uri(cfg)).scheme in ("http", "https"):
        return None  # a tracking server picks its own artifact root
    return str(_store_dir(cfg) / ARTIFACT_DIR_NAME)


def _import_mlflow() -> Any:
    """Import mlflow with its usage telemetry off unless the user opted in (it phones home)."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    return mlflow


def _client(tracking_uri: str) -> MlflowClient:
    """An `MlflowClient` bound to `tracking_uri` (never the global fluent tracking URI)."""
    return _import_mlflow().MlflowClient(tracking_uri=tracking_uri)


@contextlib.contextmanager
def _store_lock(tracking_uri: str) -> Iterator[None]:
    """Hold an exclusive file lock next to a SQLite store (first access migrates its schema)."""
    if fcntl is None or not tracking_uri.startswith("sqlite:///"):
        yield
        return
    db_path = Path(tracking_uri.removeprefix("sqlite:///"))
    db_path.parent.mkdir(parents=True, exist_ok=True)
    with open(db_path.with_name(db_path.name + ".lock"), "a") as lock_file:
        fcntl.flock(lock_file, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock_file, fcntl.LOCK_UN)


def _check_server(tracking_uri: str) -> None:
    """An http(s) store must answer its /health page within SERVER_TIMEOUT_S: one line, not
    minutes of MLflow's retries, when nobody is there."""
    if urlparse(tracking_uri).scheme not in ("http", "https"):
        return
    try:
        with urllib.request.urlopen(
            f"{tracking_uri.rstrip('/')}/health", timeout=SERVER_TIMEOUT_S
        ) as answer:
            answer.read()
    except urllib.error.HTTPError as err:
        if err.code in (401, 403):  # a server that wants credentials: MLflow will bring them
            return
        raise UsvConfigError(
            f"logger.tracking_uri: {tracking_uri} answers, but not as an MLflow server"
            f" (HTTP {err.code} for /health)"
        ) from None
    except (OSError, ValueError) as err:
        reason = getattr(err, "reason", err)
        raise UsvConfigError(
            f"logger.tracking_uri: no MLflow server answers at {tracking_uri} ({reason})"
        ) from None


def ensure_experiment(cfg: LoggerConfig | DictConfig) -> str:
    """Create store schema and experiment (pinned artifact root) if missing; return its id."""
    cfg = logger_config(cfg)
    mlflow = _import_mlflow()
    tracking_uri = resolve_tracking_uri(cfg)
    _check_server(tracking_uri)
    with _store_lock(tracking_uri):
        client = _client(tracking_uri)
        experiment = client.get_experiment_by_name(cfg.experiment)
        if experiment is None:
            try:
                return client.create_experiment(
                    cfg.experiment, artifact_location=resolve_artifact_location(cfg)
                )
            except mlflow.MlflowException:  # created meanwhile by another process
                experiment = client.get_experiment_by_name(cfg.experiment)
                if experiment is None:
                    raise
    if experiment.lifecycle_stage == "deleted":
        raise UsvConfigError(
            f"logger.experiment: {cfg.experiment!r} is deleted in {tracking_uri}; restore it"
            " (mlflow experiments restore) or choose another name"
        )
    return experiment.experiment_id


def parent_run_id_from_env() -> str | None:
    """The sweep's parent run id exported by `MultirunMLflowCallback`, or None."""
    return os.environ.get(PARENT_RUN_ENV) or None


@contextlib.contextmanager
def nested_under(run_id: str | None) -> Iterator[None]:
    """Runs started inside the block become children of ``run_id`` (None: no change)."""
    if run_id is None:
        yield
        return
    before = os.environ.get(PARENT_RUN_ENV)
    os.environ[PARENT_RUN_ENV] = run_id
    try:
        yield
    finally:
        _restore_env(PARENT_RUN_ENV, before)


def git_commit(path: str | Path | None = None) -> str | None:
    """Short sha of HEAD of the git repo containing `path` (default: this package), or None."""
    where = Path(path) if path is not None else Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=GIT_TIMEOUT_S,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def provenance() -> dict[str, Any]:
    """Where a benchmark's numbers came from: HEAD's short sha (None outside git) and the
    machine (:func:`usv_rl.devices.machine`, with the thread count torch has now)."""
    return {"commit": git_commit(), "machine": machine()}


def flatten_params(cfg: Any, sep: str = ".") -> dict[str, str]:
    """Flatten a nested dict / DictConfig / dataclass into `{"algo.lr": "0.001", ...}`."""
    if dataclasses.is_dataclass(cfg) and not isinstance(cfg, type):
        cfg = OmegaConf.structured(cfg)
    if isinstance(cfg, DictConfig | ListConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True, enum_to_str=True)
    if not isinstance(cfg, Mapping):
        raise TypeError(f"log_hparams: expected a mapping, got {type(cfg).__name__}")
    flat: dict[str, str] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, Mapping) and value:
            for key, item in value.items():
                walk(f"{prefix}{sep}{key}" if prefix else str(key), item)
        else:
            flat[prefix] = str(value)

    walk("", cfg)
    return flat


def _exit_status(exc_type: type[BaseException] | None, exc: BaseException | None) -> str:
    """Run status for leaving a `with` block: FINISHED, KILLED (Ctrl-C) or FAILED."""
    if exc_type is None:
        return "FINISHED"
    if issubclass(exc_type, KeyboardInterrupt):
        return "KILLED"
    if issubclass(exc_type, SystemExit) and getattr(exc, "code", None) in (0, None):
        return "FINISHED"
    return "FAILED"


def _chunks(items: Sequence[Any], size: int) -> Iterator[Sequence[Any]]:
    """Consecutive slices of at most `size` items."""
    for start in range(0, len(items), size):
        yield items[start : start + size]


def _now_ms() -> int:
    """Wall-clock time in milliseconds (MLflow timestamps)."""
    return int(time.time() * 1000)


class TrackingLogger(Logger):
    """Common interface of `MLflowRunLogger` and `NullLogger`: a TorchRL logger and a context."""

    cfg: LoggerConfig

    @property
    def run_id(self) -> str | None:
        """MLflow run id (None when nothing is tracked)."""
        return None

    def should_log(self, iteration: int) -> bool:
        """Whether training iteration `iteration` is a logging one (`logger.log_every`)."""
        return iteration % self.cfg.log_every == 0

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        """Attach a file or directory to the run."""

    def last_step(self, key: str) -> int | None:
        """The highest step at which metric ``key`` was logged (None: never, or not tracked)."""
        return None

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        """Set run tags (values are stringified)."""

    def end(self, status: str = "FINISHED") -> None:
        """End the run with `status` in FINISHED | KILLED | FAILED (idempotent)."""

    def shutdown(self, timeout: float | None = None) -> None:
        """TorchRL shutdown/close: end the run as FINISHED unless already ended."""
        self.end("FINISHED")
        self._service_shutdown = True

    def __enter__(self) -> TrackingLogger:
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> bool:
        self.end(_exit_status(exc_type, exc))
        return False


class NullLogger(TrackingLogger):
    """Logger for `logger.backend=none`: same interface, records nothing."""

    def __init__(self, cfg: LoggerConfig | DictConfig | None = None) -> None:
        self.cfg = logger_config(cfg if cfg is not None else LoggerConfig(backend="none"))
        super().__init__(exp_name=self.cfg.experiment, log_dir=None)

    def _create_experiment(self) -> None:
        return None

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        """Discard a scalar."""

    def log_video(self, name: str, video: Tensor, step: int | None = None, **kwargs: Any) -> None:
        """Discard a video."""

    def log_hparams(self, cfg: Any) -> None:
        """Discard hyper-parameters."""

    def log_histogram(self, name: str, data: Sequence, **kwargs: Any) -> None:
        """Discard a histogram."""

    def log_metrics(
        self, metrics: Mapping[str, Any], step: int | None = None, *, keys_sep: str = "/"
    ) -> dict[str, Any]:
        """Convert metrics like the MLflow logger would, then discard them."""
        return _make_metrics_safe(metrics, keys_sep=keys_sep)

    def __repr__(self) -> str:
        return "NullLogger()"


class MLflowRunLogger(TrackingLogger):
    """One MLflow run, written through an explicit `MlflowClient` (no fluent active-run state)."""

    def __init__(
        self,
        cfg: LoggerConfig | DictConfig,
        *,
        run_id: str | None = None,
        parent_run_id: str | None = None,
        tags: Mapping[str, Any] | None = None,
    ) -> None:
        self.cfg = logger_config(cfg)
        self.tracking_uri = resolve_tracking_uri(self.cfg)
        self._resume_run_id = run_id
        self._parent_run_id = parent_run_id
        self._start_tags = {key: str(value) for key, value in (tags or {}).items()}
        self._ended = False
        super().__init__(exp_name=self.cfg.experiment, log_dir=str(_store_dir(self.cfg)))

    def _create_experiment(self) -> Run:
        """Create (or reopen, for `run_id`) the run; TorchRL keeps it as `self.experiment`."""
        mlflow = _import_mlflow()
        experiment_id = ensure_experiment(self.cfg)
        self.mlflow_client = _client(self.tracking_uri)
        tags = dict(self._start_tags)
        if self._parent_run_id is not None:
            tags[PARENT_RUN_TAG] = self._parent_run_id
        if self._resume_run_id is None:
            commit = git_commit()
            if commit is not None:
                tags.setdefault(GIT_COMMIT_TAG, commit)
            return self.mlflow_client.create_run(
                experiment_id, tags=tags, run_name=self.cfg.run_name
            )
        try:
            run = self.mlflow_client.get_run(self._resume_run_id)
        except mlflow.MlflowException:
            raise UsvConfigError(
                f"logger run_id: no run {self._resume_run_id!r} in {self.tracking_uri}"
            ) from None
        if run.info.status == "RUNNING":  # no live process holds it (the caller's lock): stale
            self.mlflow_client.set_terminated(run.info.run_id, status="KILLED")
            tags[STALE_TAG] = "RUNNING without a live process when resumed; marked KILLED"
        self.mlflow_client.update_run(run.info.run_id, status="RUNNING")
        self._log_tags(run.info.run_id, tags)
        return self.mlflow_client.get_run(run.info.run_id)

    def last_step(self, key: str) -> int | None:
        """The highest step at which metric ``key`` was logged in this run (None: never)."""
        history = self.mlflow_client.get_metric_history(self.run_id, key)
        return max((m.step for m in history), default=None)

    @property
    def run_id(self) -> str:
        """MLflow run id."""
        return self.experiment.info.run_id

    @property
    def experiment_id(self) -> str:
        """MLflow experiment id of the run."""
        return self.experiment.info.experiment_id

    def _log_tags(self, run_id: str, tags: Mapping[str, str]) -> None:
        """Write tags in batches of MLflow's per-request limit."""
        from mlflow.entities import RunTag
        from mlflow.utils.validation import MAX_PARAMS_TAGS_PER_BATCH

        entries = [RunTag(key, str(value)) for key, value in tags.items()]
        for chunk in _chunks(entries, MAX_PARAMS_TAGS_PER_BATCH):
            self.mlflow_client.log_batch(run_id, tags=chunk, synchronous=True)

    def set_tags(self, tags: Mapping[str, Any]) -> None:
        """Set run tags (values are stringified)."""
        self._log_tags(self.run_id, {key: str(value) for key, value in tags.items()})

    def log_metrics(
        self, metrics: Mapping[str, Any], step: int | None = None, *, keys_sep: str = "/"
    ) -> dict[str, Any]:
        """Log scalars (floats or tensors; TensorDicts flattened with `keys_sep`) in one batch."""
        from mlflow.entities import Metric
        from mlflow.utils.validation import MAX_METRICS_PER_BATCH

        safe = _make_metrics_safe(metrics, keys_sep=keys_sep)
        timestamp = _now_ms()
        step_int = 0 if step is None else int(step)
        entries = []
        for key, value in safe.items():
            if isinstance(value, list | tuple | str):
                raise ValueError(f"log_metrics: {key!r} is not a scalar ({value!r})")
            entries.append(Metric(key, float(value), timestamp, step_int))
        for chunk in _chunks(entries, MAX_METRICS_PER_BATCH):
            self.mlflow_client.log_batch(self.run_id, metrics=chunk, synchronous=True)
        return safe

    def log_scalar(self, name: str, value: float, step: int | None = None) -> None:
        """Log one scalar metric at `step` (None: 0)."""
        self.log_metrics({name: value}, step=step)

    def log_hparams(self, cfg: Any) -> None:
        """Log a nested config as flat dotted params; already-logged identical keys are skipped."""
        from mlflow.entities import Param
        from mlflow.utils.validation import MAX_PARAM_VAL_LENGTH, MAX_PARAMS_TAGS_PER_BATCH

        logged = self.mlflow_client.get_run(self.run_id).data.params
        entries = []
        for key, value in flatten_params(cfg).items():
            value = value[:MAX_PARAM_VAL_LENGTH]
            if key in logged:
                if logged[key] != value:
                    raise UsvConfigError(
                        f"{key}: {value!r} differs from {logged[key]!r} already logged in run"
                        f" {self.run_id} (MLflow params are immutable; start a new run)"
                    )
                continue
            entries.append(Param(key, value))
        for chunk in _chunks(entries, MAX_PARAMS_TAGS_PER_BATCH):
            self.mlflow_client.log_batch(self.run_id, params=chunk, synchronous=True)

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        """Copy a file or directory into the run's artifacts (under `artifact_path`)."""
        path = Path(path)
        if not path.exists():
            raise UsvConfigError(f"log_artifact path: {str(path)!r} does not exist")
        if path.is_dir():
            self.mlflow_client.log_artifacts(self.run_id, str(path), artifact_path)
        else:
            self.mlflow_client.log_artifact(self.run_id, str(path), artifact_path)

    def log_video(
        self, name: str, video: Tensor, step: int | None = None, fps: int = 30, **kwargs: Any
    ) -> None:
        """Save a uint8 video `[T, C, H, W]` (or `[N, T, C, H, W]`: last one) as a GIF artifact."""
        from PIL import Image

        if video.ndim == 5:
            video = video[-1]
        frames = video.detach().cpu().permute(0, 2, 3, 1).to(torch.uint8)
        images = [Image.fromarray(frame.squeeze(-1).numpy()) for frame in frames]
        file_name = f"{name}_step_{step:06d}.gif" if step is not None else f"{name}.gif"
        with tempfile.TemporaryDirectory() as tmp:
            gif_path = Path(tmp) / file_name
            duration_ms = max(1, round(1000 / fps))
            images[0].save(gif_path, save_all=True, append_images=images[1:], duration=duration_ms)
            self.log_artifact(gif_path, "videos")

    def log_histogram(self, name: str, data: Sequence, step: int | None = None, **kwargs) -> None:
        """MLflow has no histograms: log `name/min`, `name/mean`, `name/max` instead."""
        values = torch.as_tensor(data, dtype=torch.float64).flatten()
        summary = {f"{name}/min": values.min(), f"{name}/mean": values.mean()}
        summary[f"{name}/max"] = values.max()
        self.log_metrics(summary, step=step)

    def end(self, status: str = "FINISHED") -> None:
        """End the run with `status` in FINISHED | KILLED | FAILED (idempotent)."""
        if status not in END_STATUSES:
            raise ValueError(f"end: status {status!r} is not one of {list(END_STATUSES)}")
        if self._ended:
            return
        self.mlflow_client.set_terminated(self.run_id, status=status)
        self._ended = True

    def _checkpoint_state(self) -> dict[str, Any]:
        """Resume hint for checkpoints: `make_logger(cfg, run_id=state["local"]["run_id"])`."""
        return {"run_id": self.run_id, "tracking_uri": self.tracking_uri}

    def __repr__(self) -> str:
        return f"MLflowRunLogger(run_id={self.run_id!r}, tracking_uri={self.tracking_uri!r})"


def make_logger(
    cfg_logger: LoggerConfig | DictConfig,
    *,
    run_id: str | None = None,
    parent_run_id: str | None = None,
    tags: Mapping[str, Any] | None = None,
) -> TrackingLogger:
    """`MLflowRunLogger` (nested under the sweep's parent run, if any) or `NullLogger`."""
    cfg = logger_config(cfg_logger)
    if cfg.backend == Backend.none:
        return NullLogger(cfg)
    if parent_run_id is None:
        parent_run_id = parent_run_id_from_env()
    return MLflowRunLogger(cfg, run_id=run_id, parent_run_id=parent_run_id, tags=tags)


class MultirunMLflowCallback(Callback):
    """Hydra callback: one parent run per sweep, created before any job touches the store."""

    def __init__(self, logger_key: str = "logger", enabled: bool = True) -> None:
        self.logger_key = logger_key
        self.enabled = enabled
        self.parent_run_id: str | None = None
        self.tracking_uri: str | None = None
        self._env_before_sweep: str | None = None
        self._env_before_job: str | None = None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Create store, experiment and parent run; export the parent id to the jobs."""
        node = OmegaConf.select(config, self.logger_key)
        if node is None or not self.enabled:
            return
        cfg = logger_config(node)
        if cfg.backend == Backend.none:
            return
        experiment_id = ensure_experiment(cfg)
        self.tracking_uri = resolve_tracking_uri(cfg)
        sweep_dir = str(config.hydra.sweep.dir)
        tags = {SWEEP_DIR_TAG: str(Path(sweep_dir).resolve())}
        commit = git_commit()
        if commit is not None:
            tags[GIT_COMMIT_TAG] = commit
        run = _client(self.tracking_uri).create_run(experiment_id, tags=tags, run_name=sweep_dir)
        self.parent_run_id = run.info.run_id
        self._env_before_sweep = os.environ.get(PARENT_RUN_ENV)
        os.environ[PARENT_RUN_ENV] = self.parent_run_id
        atexit.register(self._end_parent, "FAILED")  # a failed job skips on_multirun_end

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Re-export the parent id in the job's process (covers reused joblib workers)."""
        if self.parent_run_id is None:
            return
        self._env_before_job = os.environ.get(PARENT_RUN_ENV)
        os.environ[PARENT_RUN_ENV] = self.parent_run_id

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        """Restore the job process's environment."""
        if self.parent_run_id is not None:
            _restore_env(PARENT_RUN_ENV, self._env_before_job)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        """End the parent run as FINISHED and restore the environment."""
        atexit.unregister(self._end_parent)
        self._end_parent("FINISHED")

    def _end_parent(self, status: str) -> None:
        """Terminate the parent run once."""
        if self.parent_run_id is None:
            return
        _client(self.tracking_uri).set_terminated(self.parent_run_id, status=status)
        _restore_env(PARENT_RUN_ENV, self._env_before_sweep)
        self.parent_run_id = None


def _restore_env(name: str, value: str | None) -> None:
    """Set `name` back to `value` (None: unset)."""
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


def checkpoint_path_of_run(cfg: LoggerConfig | DictConfig, run_id: str) -> str | None:
    """The checkpoint file a training run recorded in its ``usv_rl.checkpoint`` tag, if any."""
    if logger_config(cfg).backend != Backend.mlflow:
        return None
    client = _client(resolve_tracking_uri(cfg))
    try:
        run = client.get_run(run_id)
    except Exception:  # unknown id, or not an MLflow run id at all
        return None
    return run.data.tags.get(CHECKPOINT_TAG)


def run_lock_path(cfg: LoggerConfig | DictConfig, run_id: str | None) -> Path | None:
    """Where the lock of an MLflow run lives: beside a local (SQLite) store; None for a server
    (runs on other machines are not seen) or no run."""
    uri = resolve_tracking_uri(cfg)
    if run_id is None or not uri.startswith("sqlite:///"):
        return None
    return Path(uri.removeprefix("sqlite:///")).parent / "locks" / f"{run_id}.lock"


def find_checkpoint(resume: str, cfg: LoggerConfig | DictConfig) -> Path:
    """``resume`` is a checkpoint file, a run folder holding one, or an MLflow run id. A run's
    checkpoint is the file its tag names when this machine has it, else the run's
    ``checkpoint.pt`` artifact, fetched once per process (:func:`fetch_checkpoint_artifact`)."""
    candidate = Path(str(resume))
    if candidate.is_dir():
        candidate = candidate / CHECKPOINT_NAME
    if candidate.is_file():
        return candidate
    if candidate.suffix or os.sep in str(resume):
        raise UsvConfigError(f"resume: {str(resume)!r} is not a checkpoint file or run folder")
    path = checkpoint_path_of_run(cfg, str(resume))
    if path is not None and Path(path).is_file():
        return Path(path)
    fetched = None
    if logger_config(cfg).backend == Backend.mlflow:
        fetched = fetch_checkpoint_artifact(cfg, str(resume))
    if fetched is None:
        raise UsvConfigError(f"resume: no checkpoint found for MLflow run {str(resume)!r}")
    return fetched


# Checkpoints fetched from an artifact store: one folder per process, each run fetched once
# (a resume reads its checkpoint twice, a table reads many), removed when the process exits.
_FETCHED: dict[tuple[str, str], Path] = {}
_FETCH_FOLDER: list[Path] = []


def fetched_checkpoints_folder() -> Path:
    """This process's folder of fetched checkpoints (made on first use, removed at exit)."""
    if not _FETCH_FOLDER:
        _FETCH_FOLDER.append(Path(tempfile.mkdtemp(prefix="usv-rl-checkpoints-")))
        atexit.unregister(remove_fetched_checkpoints)  # registered once, whatever was removed
        atexit.register(remove_fetched_checkpoints)
    return _FETCH_FOLDER[0]


def remove_fetched_checkpoints() -> None:
    """Delete the fetched checkpoints of this process (what is loaded stays loaded)."""
    while _FETCH_FOLDER:
        shutil.rmtree(_FETCH_FOLDER.pop(), ignore_errors=True)
    _FETCHED.clear()


def fetch_checkpoint_artifact(cfg: LoggerConfig | DictConfig, run_id: str) -> Path | None:
    """Run ``run_id``'s ``checkpoint.pt`` artifact, downloaded once per process into
    :func:`fetched_checkpoints_folder`; None when the run or the artifact is not in the store."""
    mlflow = _import_mlflow()
    uri = resolve_tracking_uri(cfg)
    known = _FETCHED.get((uri, run_id))
    if known is not None and known.is_file():
        return known
    folder = fetched_checkpoints_folder() / run_id
    folder.mkdir(exist_ok=True)
    try:
        path = _client(uri).download_artifacts(run_id, CHECKPOINT_NAME, str(folder))
    except (mlflow.MlflowException, OSError):
        shutil.rmtree(folder, ignore_errors=True)
        return None
    _FETCHED[(uri, run_id)] = Path(path)
    return Path(path)


def finished_runs(name: str, cfg: LoggerConfig | DictConfig) -> list[dict[str, Any]]:
    """The FINISHED runs of MLflow experiment ``name`` that trained something (an ``algorithm``
    tag other than ``table4``): each its run id, tags, last metrics and checkpoint (the file
    its tag names, else its ``checkpoint.pt`` artifact; ``{}`` when neither is there)."""
    uri = resolve_tracking_uri(cfg)
    missing = f"from_sweep: {name!r} is neither a folder nor an MLflow experiment in {uri}"
    if uri.startswith("sqlite:///") and not Path(uri.removeprefix("sqlite:///")).is_file():
        raise UsvConfigError(missing)
    client = _client(uri)
    experiment = client.get_experiment_by_name(name)
    if experiment is None:
        raise UsvConfigError(missing)
    found, token = [], None
    while True:
        page = client.search_runs(
            [experiment.experiment_id],
            filter_string="attributes.status = 'FINISHED'",
            page_token=token,
        )
        found.extend(page)
        token = page.token
        if not token:
            break
    runs = []
    for run in found:
        if run.data.tags.get("algorithm") in (None, "table4"):
            continue
        path = run.data.tags.get(CHECKPOINT_TAG)
        if not path or not Path(path).is_file():
            path = fetch_checkpoint_artifact(cfg, run.info.run_id)
        state = {**load_checkpoint(path), "path": str(path)} if path else {}
        runs.append(
            {
                "run_id": run.info.run_id,
                "tags": dict(run.data.tags),
                "metrics": dict(run.data.metrics),
                "checkpoint": state,
            }
        )
    return runs


def ui_command(cfg: LoggerConfig | DictConfig) -> str:
    """How to look at the runs: the exact ``mlflow ui`` command for the store, or the server."""
    uri = resolve_tracking_uri(cfg)
    if urlparse(uri).scheme in ("http", "https"):
        return f"open {uri} in a browser"
    beside_python = Path(sys.executable).with_name("mlflow")
    mlflow_cli = str(beside_python) if beside_python.is_file() else "mlflow"
    return f"{mlflow_cli} ui --backend-store-uri {uri}"
