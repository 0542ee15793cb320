"""Devices (one rule: everything on the env's device), compiled and mixed-precision updates,
and collection by several processes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from conftest import REPO, TINY, run_in_process, sandbox_env, transitions
from torchrl.collectors import Collector, MultiSyncCollector

from usv_rl import compose, make_env
from usv_rl.algos import make_agent
from usv_rl.devices import machine, resolve_device
from usv_rl.env import worker_env_factories
from usv_rl.errors import UsvConfigError

NO_CUDA = pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")


def CUDA(test):  # noqa: N802  (a decorator: `pytest -m cuda` selects these)
    return pytest.mark.cuda(NO_CUDA(test))


# ----------------------------------------------------------------------------------------------
# The device setting
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("tpu", "device: 'tpu' is not one of cpu, cuda, cuda:N, mps"),
        ("cuda:x", "device: 'cuda:x' is not one of cpu, cuda, cuda:N, mps"),
        ("CPU", "device: 'CPU' is not one of"),
    ],
)
def test_an_unknown_device_is_one_line_naming_it(name, message):
    with pytest.raises(UsvConfigError, match="^" + message.replace("(", r"\(")):
        resolve_device(name)


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has CUDA")
def test_cuda_without_cuda_is_refused():
    with pytest.raises(UsvConfigError, match=r"torch.cuda.is_available\(\) is False"):
        resolve_device("cuda:0")


@pytest.mark.skipif(torch.backends.mps.is_available(), reason="this machine has MPS")
def test_mps_without_mps_is_refused():
    with pytest.raises(UsvConfigError, match=r"mps.is_available\(\) is False"):
        resolve_device("mps")


def test_the_cli_refuses_a_device_it_cannot_use_with_status_2(tmp_path, monkeypatch, capsys):
    bad = "device=cuda" if not torch.cuda.is_available() else "device=tpu"
    code = run_in_process(monkeypatch, tmp_path, "train", "budget=smoke", bad, "logger=none")
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: device: "), lines


DEVICES = ["cpu", pytest.param("cuda", marks=[pytest.mark.cuda, NO_CUDA])]


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("algo", ["ddpg", "td3", "sac", "a2c", "ppo"])
def test_networks_replay_and_collector_follow_the_env_device(algo, device):
    cfg = compose([f"algo={algo}_smoke", f"device={device}"])
    env = make_env(cfg, batch_size=cfg.algo.num_envs)
    assert env.device.type == device
    agent = make_agent(cfg.algo, env)
    assert {p.device for p in agent.loss.parameters()} == {env.device}
    assert {b.device for b in agent.policy.buffers()} <= {env.device}
    collector = agent.make_collector(env, total_frames=cfg.algo.frames_per_batch)
    assert isinstance(collector, Collector)
    batch = next(iter(collector))
    assert batch.device == env.device and tuple(batch.shape) == (cfg.algo.num_envs, 64)
    if hasattr(agent, "buffer"):
        agent.learn(batch, batch.numel())
        assert agent.buffer.storage.device == env.device
    collector.shutdown()


@CUDA
def test_a_smoke_training_runs_on_cuda(tmp_path, monkeypatch, capsys):
    args = ("budget=smoke", "algo=ddpg_smoke", "device=cuda", "logger=none", "hydra.run.dir=run")
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0
    record = json.loads((tmp_path / "run" / "eval.json").read_text())
    assert 0.0 <= record["paper"]["success_rate"] <= 1.0
    capsys.readouterr()


@CUDA
def test_the_env_benchmark_runs_its_batch_4096_row_on_cuda(tmp_path):
    out = tmp_path / "env.json"
    command = [sys.executable, "benchmarks/bench_env.py", "--device", "cuda"]
    command += ["--batches", "4096", "--out", str(out)]
    result = subprocess.run(
        command, cwd=REPO, env=sandbox_env(tmp_path), capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr[-2000:]
    rows = json.loads(out.read_text())["rows"]
    assert [row["batch"] for row in rows] == [4096, 4096]
    assert all(row["torchrl_steps_per_s"] > 0 for row in rows)


# ----------------------------------------------------------------------------------------------
# algo.compile and algo.amp: the same gradient step as eager, within a tolerance
# ----------------------------------------------------------------------------------------------


def one_ddpg_step(*overrides: str) -> tuple[dict[str, float], list[torch.Tensor], object]:
    """One DDPG gradient step from seed-0 weights on a fixed batch: its statistics, the
    parameters after it, and the step function used."""
    torch.manual_seed(0)
    small = ["algo.hidden_sizes=[16]", "algo.replay=uniform", "algo.n_steps=1"]
    cfg = compose(["algo=ddpg_smoke", *small, *overrides])
    agent = make_agent(cfg.algo, make_env(cfg, batch_size=cfg.algo.num_envs))
    stats = agent.step(transitions(64, seed=3))
    return stats, [p.detach().clone() for p in agent.loss.parameters()], agent.step


@pytest.fixture(scope="module")
def eager_step():
    return one_ddpg_step()


def test_a_compiled_ddpg_step_equals_the_eager_one():
    noisy = "algo.actor_smoothness_weight=2.0"  # draws noise inside the step: eager's draws
    stats, params, step = one_ddpg_step("algo.compile=true", noisy)
    assert hasattr(step, "_torchdynamo_orig_callable")  # torch.compile's wrapper
    assert "actor_smoothness" in stats
    eager_stats, eager_params, _ = one_ddpg_step(noisy)
    assert stats == pytest.approx(eager_stats, rel=1e-4, abs=1e-6)
    for got, want in zip(params, eager_params, strict=True):
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-6)


def test_a_mixed_precision_ddpg_step_is_the_eager_one_within_bfloat16(eager_step):
    stats, _, step = one_ddpg_step("algo.amp=true")
    eager_stats, _, _ = eager_step
    assert stats == pytest.approx(eager_stats, rel=1e-2, abs=1e-3)
    assert stats != eager_stats  # it did run in bfloat16


def test_mixed_precision_reaches_the_on_policy_step():
    runs = {}
    for amp in (False, True):
        torch.manual_seed(0)
        small = ["algo=a2c_smoke", "env=discrete5", "algo.hidden_sizes=[16]"]
        cfg = compose([*small, f"algo.amp={str(amp).lower()}"])
        env = make_env(cfg, batch_size=cfg.algo.num_envs)
        agent = make_agent(cfg.algo, env)
        collector = agent.make_collector(env, total_frames=cfg.algo.frames_per_batch)
        torch.manual_seed(1)
        batch = next(iter(collector))
        collector.shutdown()
        runs[amp] = agent.learn(batch, 10**6)
    assert runs[True]["loss_critic"] == pytest.approx(runs[False]["loss_critic"], rel=2e-2)
    assert runs[True]["loss_critic"] != runs[False]["loss_critic"]


# ----------------------------------------------------------------------------------------------
# algo.collector_workers: several processes, one [num_envs, T] batch
# ----------------------------------------------------------------------------------------------


def test_collector_workers_must_divide_the_boats():
    with pytest.raises(UsvConfigError, match="algo.collector_workers: 3 does not divide"):
        compose(["algo=ddpg_smoke", "algo.collector_workers=3"])


def test_worker_envs_start_as_one_env_of_all_the_boats():
    cfg = compose(["map=random", "map.pool_size=5", "map.resample=fixed"])
    whole = make_env(cfg, batch_size=6)
    maps_of = lambda env: [env.base_env.maps[int(i)] for i in env.reset()["map_index"]]
    parts = [factory() for factory in worker_env_factories(cfg, 6, 3)]
    assert [part.batch_size[0] for part in parts] == [2, 2, 2]
    assert [m for part in parts for m in maps_of(part)] == maps_of(whole)
    assert len({m.obstacles for m in maps_of(whole)}) == 5  # five different maps, one twice


def test_two_collector_processes_give_one_batch_and_take_new_weights():
    cfg = compose(["algo=a2c_smoke", "algo.collector_workers=2", "algo.frames_per_batch=32"])
    env = make_env(cfg, batch_size=cfg.algo.num_envs)
    agent = make_agent(cfg.algo, env)
    workers = worker_env_factories(cfg, cfg.algo.num_envs, 2)
    collector = agent.make_collector(env, total_frames=64, worker_envs=workers)
    assert isinstance(collector, MultiSyncCollector)
    try:
        batches = iter(collector)
        first = next(batches)
        assert tuple(first.shape) == (cfg.algo.num_envs, 8)
        assert float(first["loc"].abs().mean()) > 0
        with torch.no_grad():  # what an optimiser does: the weights change in place
            for p in agent.actor.parameters():
                p.zero_()
        collector.update_policy_weights_()
        second = next(batches)
        assert float(second["loc"].abs().max()) == 0.0  # the workers sampled with zero weights
    finally:
        collector.shutdown()


def test_a_run_trained_elsewhere_resumes_here_on_another_device(tmp_path, monkeypatch, capsys):
    tiny = ["algo=a2c_smoke", *TINY, "logger=none"]
    assert run_in_process(monkeypatch, tmp_path, "train", *tiny, "hydra.run.dir=first") == 0
    checkpoint = tmp_path / "first" / "checkpoint.pt"
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    state["config"]["device"] = "cuda:7"  # as a GPU machine saved it
    state["config"]["algo"]["collector_workers"] = 2
    torch.save(state, checkpoint)
    here = ("device=cpu", "algo.collector_workers=1", "budget.total_frames=1024")
    args = (f"resume={checkpoint}", *here, "logger=none", "hydra.run.dir=second")
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0, capsys.readouterr().err
    resumed = torch.load(tmp_path / "second" / "checkpoint.pt", weights_only=False)
    assert resumed["counters"]["frames"] == 1024 and resumed["config"]["device"] == "cpu"
    capsys.readouterr()


def test_machine_records_the_cpu_kernels_and_threads_torch_runs_here():
    """machine() against torch's own answers and /proc/cpuinfo read by hand."""
    record = machine()
    assert record["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()
    assert record["torch_threads"] == torch.get_num_threads()
    assert record["torch"] == torch.__version__
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists() and "model name" in cpuinfo.read_text():
        names = [line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines()
                 if line.startswith("model name")]  # fmt: skip
        assert record["cpu"] == names[0]
