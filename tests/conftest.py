"""Shared fixtures: one tiny MLflow-tracked Hydra sweep per launcher, in one store, per session.

`make test` runs the suite on two pytest-xdist workers; the files whose tests share a slow
fixture mark themselves with one `xdist_group`, so one worker builds it once. Each worker (and
each process a test starts) uses one torch thread: two processes on two cores with two OpenMP
threads each wait on each other.
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch

if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)

REPO = Path(__file__).resolve().parent.parent
EXPERIMENT = "usv-rl"
# seeds per launcher: the joblib sweep runs its four jobs at once, all into one SQLite store
SEEDS = {"basic": ("0", "1"), "joblib": ("0", "1", "2", "3")}
# The smoke algo options (4 boats x 64 steps a batch) for two iterations, with 32-step episodes
# so that every iteration finishes some; DDPG learns from the second one on.
TINY = [
    "budget=smoke",
    "budget.total_frames=512",
    "budget.eval_episodes=1",
    "budget.eval_maps=1",
    "budget.checkpoint_every=100",
    "env.max_steps=32",
]
TINY_DDPG = ["algo.init_random_frames=256"]


@dataclass(frozen=True)
class Sweep:
    """One finished ``usv-train -m`` sweep: its launcher, algorithm, seeds, Hydra sweep dir
    and what it printed on stderr."""

    launcher: str
    algorithm: str
    seeds: tuple[str, ...]
    sweep_dir: Path
    stderr: str


@dataclass(frozen=True)
class SweepStore:
    """The MLflow store both sweeps logged into."""

    root: Path
    tracking_uri: str
    experiment: str
    sweeps: dict[str, Sweep]  # by launcher: basic, joblib


def sandbox_env(root: Path) -> dict[str, str]:
    """Subprocess env: repo importable, offline MLflow, HOME and caches under ``root``."""
    env = dict(os.environ)
    env.pop("USV_RL_PARENT_RUN_ID", None)
    env["PYTHONPATH"] = str(REPO)
    env["MLFLOW_DISABLE_TELEMETRY"] = "true"
    env["DO_NOT_TRACK"] = "true"
    env["HOME"] = str(root / "home")
    env["MPLCONFIGDIR"] = str(root / "mplconfig")  # font cache built once, not per process
    env["MPLBACKEND"] = "Agg"
    env["OMP_NUM_THREADS"] = "1"
    return env


def run_in_process(monkeypatch: pytest.MonkeyPatch, cwd: Path, app: str, *args: str) -> int:
    """Run an app's console script (``usv_rl.apps.<app>``) with ``args`` in this process, in
    ``cwd``, as its entry point runs it; its exit status (0 when it returns)."""
    import importlib
    import sys

    monkeypatch.chdir(cwd)
    monkeypatch.setattr(sys, "argv", [f"usv-{app}", *args])
    try:
        importlib.import_module(f"usv_rl.apps.{app}").cli()
    except SystemExit as done:
        return int(done.code or 0)
    return 0


def run_sweep(root: Path, launcher: str, algorithm: str) -> Sweep:
    """``python -m usv_rl.apps.train -m seed=...`` with a tiny budget into the store."""
    sweep_dir, seeds = root / f"sweep-{launcher}", SEEDS[launcher]
    args = [
        sys.executable,
        "-m",
        "usv_rl.apps.train",
        "-m",
        f"seed={','.join(seeds)}",
        f"algo={algorithm}_smoke",
        *TINY,
        *(TINY_DDPG if algorithm == "ddpg" else []),
        f"logger.store_dir={root / 'store'}",
        f"logger.experiment={EXPERIMENT}",
        f"hydra.sweep.dir={sweep_dir}",
    ]
    if launcher == "joblib":
        args += ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={len(seeds)}"]
    result = subprocess.run(
        args, cwd=root, env=sandbox_env(root), capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, f"{launcher} sweep failed:\n{result.stderr[-4000:]}"
    return Sweep(launcher, algorithm, seeds, sweep_dir, result.stderr)


@pytest.fixture(scope="session")
def sweep_store(tmp_path_factory: pytest.TempPathFactory) -> SweepStore:
    """DDPG seeds 0,1 with the basic launcher, then A2C seeds 0-3 with joblib (4 jobs at
    once), one store."""
    root = tmp_path_factory.mktemp("sweeps")
    sweeps = {
        "basic": run_sweep(root, "basic", "ddpg"),
        "joblib": run_sweep(root, "joblib", "a2c"),
    }
    uri = f"sqlite:///{root / 'store' / 'mlflow.db'}"
    return SweepStore(root=root, tracking_uri=uri, experiment=EXPERIMENT, sweeps=sweeps)


# ----------------------------------------------------------------------------------------------
# Off-policy learners' hand checks (DDPG, TD3, SAC)
# ----------------------------------------------------------------------------------------------

OBS_DIM, ACT_DIM = 20, 2  # the default observation: the paper's 19-D and the turn sign
# A tiny off-policy config: small nets, 2 boats, short batches, a small one-step uniform buffer.
SMALL_OFF_POLICY = dict(
    hidden_sizes=[16, 16],
    num_envs=2,
    frames_per_batch=16,
    init_random_frames=16,
    buffer_size=200,
    batch_size=8,
    n_steps=1,
    replay="uniform",
)


def transitions(b: int, seed: int = 0, terminated_rows: tuple[int, ...] = (1, 4)):
    """``b`` random one-step transitions with the keys the buffer keeps; actions in (-0.9, 0.9)."""
    import torch
    from tensordict import TensorDict

    g = torch.Generator().manual_seed(seed)
    terminated = torch.zeros(b, 1, dtype=torch.bool)
    terminated[list(terminated_rows)] = True
    return TensorDict(
        {
            "observation": torch.randn(b, OBS_DIM, generator=g),
            "action": torch.rand(b, ACT_DIM, generator=g) * 1.8 - 0.9,
            ("next", "observation"): torch.randn(b, OBS_DIM, generator=g),
            ("next", "reward"): torch.randn(b, 1, generator=g),
            ("next", "terminated"): terminated,
            ("next", "truncated"): torch.zeros_like(terminated),
            ("next", "done"): terminated.clone(),
        },
        [b],
    )


def twin_q_values(critic, stacked_params, obs, action):
    """Q_i(s, a) [2, B], each of the two stacked critic parameter sets loaded into a copy."""
    import copy

    import torch
    from tensordict import TensorDict

    out = []
    for i in range(2):
        net = copy.deepcopy(critic)
        stacked_params[i].to_module(net)
        with torch.no_grad():
            td = TensorDict({"observation": obs, "action": action}, [obs.shape[0]])
            out.append(net(td)["state_action_value"].squeeze(-1))
    return torch.stack(out)


def policy_kl_by_hand(before, after, batch) -> float:
    """KL(before || after) of two stochastic actors on a batch's observations, in closed form
    from their loc and scale outputs: log(s1 / s0) + (s0^2 + (m0 - m1)^2) / (2 s1^2) - 1/2,
    summed over the action dimensions and averaged over the states."""
    from tensordict import TensorDict

    obs = TensorDict({"observation": batch["observation"]}, batch.shape)
    with torch.no_grad():
        old, new = before.module[0](obs.clone()), after.module[0](obs.clone())
    kl = (
        torch.log(new["scale"] / old["scale"])
        + (old["scale"] ** 2 + (old["loc"] - new["loc"]) ** 2) / (2 * new["scale"] ** 2)
        - 0.5
    )
    return float(kl.sum(-1).mean())
