"""Hydra multiruns (basic and joblib launchers) log one MLflow parent run with one child per job."""

from __future__ import annotations

import pytest
from mlflow import MlflowClient

# Its tests share slow fixtures: one pytest-xdist worker runs them all.
pytestmark = pytest.mark.xdist_group("sweeps")

PARENT_TAG = "mlflow.parentRunId"  # MLflow's own nesting tag, read by its UI


def runs_of(store) -> list:
    client = MlflowClient(tracking_uri=store.tracking_uri)
    experiment = client.get_experiment_by_name(store.experiment)
    assert experiment is not None
    return client.search_runs([experiment.experiment_id], max_results=100)


def test_the_store_holds_one_parent_per_sweep_and_nothing_else(sweep_store):
    runs = runs_of(sweep_store)
    parents = [run for run in runs if PARENT_TAG not in run.data.tags]
    children = [run for run in runs if PARENT_TAG in run.data.tags]
    assert len(parents) == len(sweep_store.sweeps)
    assert len(children) == sum(len(sweep.seeds) for sweep in sweep_store.sweeps.values())
    parent_ids = {run.info.run_id for run in parents}
    assert {run.data.tags[PARENT_TAG] for run in children} == parent_ids
    assert all("algorithm" not in run.data.tags for run in parents)  # parents train nothing


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_sweep_nests_every_finished_seed_run_under_one_parent(sweep_store, launcher):
    sweep = sweep_store.sweeps[launcher]
    runs = runs_of(sweep_store)
    children = [run for run in runs if run.data.tags.get("algorithm") == sweep.algorithm]
    assert len(children) == len(sweep.seeds)
    (parent_id,) = {run.data.tags[PARENT_TAG] for run in children}
    (parent,) = [run for run in runs if run.info.run_id == parent_id]
    assert parent.info.status == "FINISHED"
    assert PARENT_TAG not in parent.data.tags
    assert [run.info.status for run in children] == ["FINISHED"] * len(sweep.seeds)
    assert sorted(run.data.tags["seed"] for run in children) == list(sweep.seeds)
    assert sorted(run.data.params["seed"] for run in children) == list(sweep.seeds)
    for run in children:
        assert run.data.params["algo.name"] == sweep.algorithm
        assert run.data.metrics["frames"] == 512.0
        assert 0.0 <= run.data.metrics["eval/held_out/success_rate"] <= 1.0
        assert "train/episode_reward" in run.data.metrics  # 32-step episodes finished
    assert "database is locked" not in sweep.stderr  # joblib: four jobs, one SQLite file


@pytest.mark.parametrize("launcher", ["basic", "joblib"])
def test_sweep_dir_has_one_job_folder_per_seed(sweep_store, launcher):
    sweep = sweep_store.sweeps[launcher]
    multirun = (sweep.sweep_dir / "multirun.yaml").read_text()
    assert ("JoblibLauncher" in multirun) == (launcher == "joblib")
    for job in range(len(sweep.seeds)):
        assert (sweep.sweep_dir / str(job) / "eval.json").is_file()
        assert (sweep.sweep_dir / str(job) / "checkpoint.pt").is_file()
