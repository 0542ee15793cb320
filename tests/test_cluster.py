"""A sweep on a real Ray cluster into a real MLflow tracking server, read back from the server;
and a run resumed by its id from a machine that has none of its files.

A local Ray head (``ray start --head --block``) and ``mlflow server`` run on free localhost ports
for the module; both are stopped by their process group at the end. Skipped, with the reason,
only where the ``[ray]`` extra is not installed (``make test`` installs it).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest
from conftest import TINY, sandbox_env

pytest.importorskip(
    "hydra_plugins.hydra_ray_launcher",
    reason="the [ray] extra is not installed: pip install -e '.[ray]'",
)
from mlflow import MlflowClient  # noqa: E402

pytestmark = pytest.mark.xdist_group("cluster")

BIN = Path(sys.executable).parent
EXPERIMENT = "cluster"
SEEDS = ("0", "1", "2", "3")
PARENT_TAG = "mlflow.parentRunId"


def test_the_ray_extra_leaves_the_pinned_torch_stack_as_it_is():
    from importlib.metadata import requires, version

    assert version("torch").split("+")[0] == "2.14.1"
    assert (version("torchrl"), version("tensordict")) == ("0.14.1", "0.14.3")
    assert version("cloudpickle").split(".")[0] == "2"  # the plugin's cloudpickle<3
    assert not [r for r in requires("ray") or [] if r.startswith("torch")]
    checked = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert checked.returncode == 0, checked.stdout  # joblib<1.6 resolves beside cloudpickle 2


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_for(check, what: str, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(0.5)
    raise TimeoutError(f"{what} did not come up in {timeout_s:.0f} s")


def stop(process: subprocess.Popen) -> None:
    """SIGINT to the process group (Ray's --block and MLflow shut down their children on it),
    then SIGKILL to whatever is left of it."""
    for sig, wait_s in ((signal.SIGINT, 30), (signal.SIGKILL, 10)):
        try:
            os.killpg(process.pid, sig)
        except ProcessLookupError:
            return
        try:
            process.wait(timeout=wait_s)
        except subprocess.TimeoutExpired:
            continue
    with contextlib.suppress(ProcessLookupError):  # children that outlived their leader
        os.killpg(process.pid, signal.SIGKILL)


def start(log: Path, env: dict[str, str], program: str, *args: str) -> subprocess.Popen:
    """``program`` (beside this Python) with ``args`` in a process group of its own, its output
    into ``log``."""
    with open(log, "w") as out:
        return subprocess.Popen(
            [str(BIN / program), *args],
            env=env,
            cwd=log.parent,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=2) as reply:
            return reply.status == 200
    except OSError:
        return False


def port_open(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A Ray head with 2 CPUs and an MLflow server, each in its own process group."""
    root = tmp_path_factory.mktemp("cluster")
    env = sandbox_env(root)
    # Ray's socket paths must stay under 108 characters: a short temp dir of its own
    ray_dir = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))
    mlflow_port, ray_port = free_port(), free_port()
    # Ray 2.x clusters authenticate by token: one in $HOME/.ray/auth_token for every node and
    # driver (here all share the sandbox HOME), as README "Running on a cluster" says
    token = subprocess.run(
        [str(BIN / "ray"), "get-auth-token", "--generate"], env=env, capture_output=True
    )
    assert token.returncode == 0, token.stderr.decode()[-2000:]
    server = start(
        root / "mlflow.log",
        env,
        "mlflow",
        "server",
        "--backend-store-uri",
        f"sqlite:///{root / 'server.db'}",
        "--artifacts-destination",
        str(root / "server-artifacts"),
        "--host",
        "127.0.0.1",
        "--port",
        str(mlflow_port),
        "--workers",
        "1",
    )
    head = start(
        root / "ray.log",
        env,
        "ray",
        "start",
        "--head",
        "--block",
        "--num-cpus",
        "2",
        "--port",
        str(ray_port),
        "--temp-dir",
        str(ray_dir),
        "--include-dashboard=false",
        "--disable-usage-stats",
    )
    uri = f"http://127.0.0.1:{mlflow_port}"
    try:
        wait_for(lambda: answers(f"{uri}/health"), "mlflow server")
        wait_for(lambda: port_open(ray_port), "ray head")
        yield {"root": root, "uri": uri, "ray": f"127.0.0.1:{ray_port}", "env": env}
    finally:
        stop(head)
        stop(server)
        shutil.rmtree(ray_dir, ignore_errors=True)


def train(cluster, *args: str, timeout_s: float = 600) -> subprocess.CompletedProcess:
    """usv-train with ``args`` (flags first) and the tiny A2C budget, into the server."""
    command = [
        sys.executable,
        "-m",
        "usv_rl.apps.train",
        *[arg for arg in args if arg.startswith("-")],
        "algo=a2c_smoke",
        *TINY,
        f"logger.tracking_uri={cluster['uri']}",
        f"logger.experiment={EXPERIMENT}",
        *[arg for arg in args if not arg.startswith("-")],
    ]
    return subprocess.run(
        command,
        cwd=cluster["root"],
        env=cluster["env"],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@pytest.fixture(scope="module")
def ray_sweep(cluster):
    """Four seeds through hydra/launcher=ray into the server."""
    sweep_dir = cluster["root"] / "sweep"
    result = train(
        cluster,
        "-m",
        f"seed={','.join(SEEDS)}",
        "hydra/launcher=ray",
        f"hydra.launcher.ray.init.address={cluster['ray']}",
        f"hydra.sweep.dir={sweep_dir}",
    )
    assert result.returncode == 0, result.stderr[-4000:]
    client = MlflowClient(tracking_uri=cluster["uri"])
    experiment = client.get_experiment_by_name(EXPERIMENT)
    runs = client.search_runs([experiment.experiment_id], max_results=100)
    return {"dir": sweep_dir, "runs": runs, "client": client, "stderr": result.stderr}


def test_a_ray_sweep_lands_four_finished_children_under_one_parent_on_the_server(ray_sweep):
    runs, client = ray_sweep["runs"], ray_sweep["client"]
    assert "RayLauncher" in (ray_sweep["dir"] / "multirun.yaml").read_text()
    parents = [run for run in runs if PARENT_TAG not in run.data.tags]
    children = [run for run in runs if PARENT_TAG in run.data.tags]
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    assert len(children) == len(SEEDS)  # none lost
    assert {run.data.tags[PARENT_TAG] for run in children} == {parents[0].info.run_id}
    assert sorted(run.data.tags["seed"] for run in children) == list(SEEDS)
    for run in children:
        assert run.info.status == "FINISHED"
        assert run.data.metrics["frames"] == 512.0
        assert 0.0 <= run.data.metrics["eval/held_out/success_rate"] <= 1.0
        names = {artifact.path for artifact in client.list_artifacts(run.info.run_id)}
        assert {"eval.json", "checkpoint.pt", "reward_curve.png"} <= names
        folder = client.download_artifacts(run.info.run_id, "eval.json", tempfile.mkdtemp())
        record = json.loads(Path(folder).read_text())
        assert record["paper"]["success_rate"] == run.data.metrics["eval/paper/success_rate"]


def test_resume_by_run_id_fetches_the_checkpoint_from_the_artifact_store(cluster, ray_sweep):
    run = [r for r in ray_sweep["runs"] if r.data.tags.get("seed") == "0"][0]
    shutil.rmtree(ray_sweep["dir"] / "0")  # another machine: none of the run's files
    resumed_dir = cluster["root"] / "resumed"
    result = train(
        cluster,
        f"resume={run.info.run_id}",
        "budget.total_frames=1024",
        f"hydra.run.dir={resumed_dir}",
    )
    assert result.returncode == 0, result.stderr[-4000:]
    again = ray_sweep["client"].get_run(run.info.run_id)
    assert again.info.status == "FINISHED"
    assert again.data.metrics["frames"] == 1024.0  # continued from 512 frames
    history = ray_sweep["client"].get_metric_history(run.info.run_id, "frames")
    assert sorted(m.step for m in history) == sorted({m.step for m in history})  # none twice
