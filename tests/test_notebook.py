"""notebooks/compare_runs.ipynb runs headless on the sweep store and tabulates what was logged."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import nbformat
import numpy as np
import pandas as pd
import pytest
from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel
from mlflow import MlflowClient
from nbclient import NotebookClient
from scipy import stats

# Its tests share slow fixtures: one pytest-xdist worker runs them all.
pytestmark = pytest.mark.xdist_group("sweeps")

NOTEBOOK = Path(__file__).resolve().parent.parent / "notebooks" / "compare_runs.ipynb"
KERNEL = "python3"


@pytest.fixture
def kernel_env(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Kernel env: HOME, runtime and IPython dirs in tmp; a python3 kernelspec of this python."""
    for name, sub in [("HOME", "home"), ("IPYTHONDIR", "ipython"), ("JUPYTER_RUNTIME_DIR", "rt")]:
        monkeypatch.setenv(name, str(tmp_path / sub))
    monkeypatch.setenv("MLFLOW_DISABLE_TELEMETRY", "true")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    try:
        KernelSpecManager().get_kernel_spec(KERNEL)
    except NoSuchKernel:
        prefix = tmp_path / "jupyter"
        subprocess.run(
            [sys.executable, "-m", "ipykernel", "install", "--prefix", str(prefix)], check=True
        )
        monkeypatch.setenv("JUPYTER_PATH", str(prefix / "share" / "jupyter"))
    return tmp_path


def execute(cwd: Path) -> nbformat.NotebookNode:
    """Run the notebook from disk in a fresh kernel with cwd ``cwd``."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = NotebookClient(
        nb, kernel_name=KERNEL, timeout=300, resources={"metadata": {"path": str(cwd)}}
    )
    client.execute()
    return nb


def t_interval(values: list[float]) -> tuple[float, float]:
    """Mean and 95% Student-t half-width, straight from the textbook formula."""
    x = np.asarray(values, dtype=float)
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean()), float(half)


def test_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)
    first = code[0].source
    assert "TRACKING_URI = None" in first and 'EXPERIMENT = "usv-rl"' in first
    assert "USV_RL_TRACKING_URI" in first and "USV_RL_EXPERIMENT" in first
    assert sum(cell.cell_type == "markdown" for cell in nb.cells) >= len(code)


def store_with_a_table4_run(sweep_store, folder: Path) -> str:
    """A copy of the sweep store plus a finished run as ``usv-table4`` logs it (a summary of
    other runs, tagged algorithm=table4), which the notebook must not count as an algorithm."""
    copy = folder / "mlflow.db"
    shutil.copy(sweep_store.tracking_uri.removeprefix("sqlite:///"), copy)
    client = MlflowClient(tracking_uri=f"sqlite:///{copy}")
    experiment = client.get_experiment_by_name(sweep_store.experiment)
    run = client.create_run(experiment.experiment_id, tags={"algorithm": "table4"})
    client.log_metric(run.info.run_id, "eval/paper/success_rate", 1.0)
    client.set_terminated(run.info.run_id, "FINISHED")
    return f"sqlite:///{copy}"


def test_notebook_tabulates_every_logged_algorithm(sweep_store, kernel_env, monkeypatch):
    out = kernel_env / "out"
    monkeypatch.setenv("USV_RL_TRACKING_URI", store_with_a_table4_run(sweep_store, kernel_env))
    monkeypatch.setenv("USV_RL_EXPERIMENT", sweep_store.experiment)
    monkeypatch.setenv("USV_RL_NOTEBOOK_OUT", str(out))
    nb = execute(kernel_env)

    (cell,) = [c for c in nb.cells if "table4" in c.metadata.get("tags", [])]
    shown = "".join(o.get("data", {}).get("text/plain", "") for o in cell.outputs)
    algorithms = {sweep.algorithm for sweep in sweep_store.sweeps.values()}
    assert algorithms == {"ddpg", "a2c"} and all(a in shown for a in algorithms)
    assert (out / "learning_curves.png").stat().st_size > 0
    assert (out / "table4_bars.png").stat().st_size > 0

    table = pd.read_csv(out / "table4.csv").set_index(["algorithm", "metric"])
    assert set(table.index.get_level_values("algorithm")) == algorithms
    client = MlflowClient(tracking_uri=sweep_store.tracking_uri)
    experiment = client.get_experiment_by_name(sweep_store.experiment)
    runs = client.search_runs([experiment.experiment_id])  # the original store: no table4 run
    for algorithm in algorithms:
        mine = [run for run in runs if run.data.tags.get("algorithm") == algorithm]
        (sweep,) = [s for s in sweep_store.sweeps.values() if s.algorithm == algorithm]
        assert len(mine) == len(sweep.seeds)
        for metric in ("eval/held_out/avg_reward", "eval/paper/reach_rate", "train/return_100"):
            mean, half = t_interval([run.data.metrics[metric] for run in mine])
            row = table.loc[(algorithm, metric)]
            assert row["n"] == len(mine)
            assert row["mean"] == pytest.approx(mean, rel=1e-9, abs=1e-12)
            assert row["ci95"] == pytest.approx(half, rel=1e-9, abs=1e-12)


def run_setup_cells(namespace: dict) -> None:
    """Run the first two code cells (parameters, connect) in this process, without a kernel."""
    import mlflow

    nb = nbformat.read(NOTEBOOK, as_version=4)
    parameters, connect = [c.source for c in nb.cells if c.cell_type == "code"][:2]
    before = mlflow.get_tracking_uri()
    try:
        exec(compile(parameters, "parameters", "exec"), namespace)
        exec(compile(connect, "connect", "exec"), namespace)
    finally:  # the error paths must stop before they touch MLflow's global tracking URI
        assert mlflow.get_tracking_uri() == before


def test_notebook_stops_with_a_clear_message_for_a_missing_experiment(sweep_store, monkeypatch):
    monkeypatch.setenv("USV_RL_TRACKING_URI", sweep_store.tracking_uri)
    monkeypatch.setenv("USV_RL_EXPERIMENT", "no-such-experiment")
    with pytest.raises(LookupError, match="no MLflow experiment 'no-such-experiment'"):
        run_setup_cells({})


def test_notebook_stops_with_a_clear_message_for_a_missing_store(tmp_path, monkeypatch):
    monkeypatch.setenv("USV_RL_TRACKING_URI", f"sqlite:///{tmp_path / 'nothing' / 'mlflow.db'}")
    with pytest.raises(FileNotFoundError, match="no MLflow store at"):
        run_setup_cells({})
    assert not (tmp_path / "nothing").exists()  # MLflow did not create an empty store
