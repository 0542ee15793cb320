"""The final evaluation sails the policy of the best greedy check: which check is kept, and that
its weights (not the last ones) are what is evaluated."""

from __future__ import annotations

import json
from types import SimpleNamespace

import pytest
import torch
from conftest import run_in_process

from usv_rl import compose, training
from usv_rl.algos import select_policy

CHECKS = [  # (frames, record): the third is the best (the target met), the last is worse
    (1000, {"success_rate": 0.50, "path_ratio": 1.40, "turns": 6.0}),
    (2000, {"success_rate": 1.00, "path_ratio": 1.25, "turns": 5.0}),
    (3000, {"success_rate": 0.95, "path_ratio": 1.08, "turns": 2.0}),
    (4000, {"success_rate": 1.00, "path_ratio": 1.15, "turns": 4.0}),
]


def fake_run(policy: torch.nn.Module) -> SimpleNamespace:
    """What :func:`training.check_greedy` reads of a run."""
    return SimpleNamespace(
        cfg=compose(),
        agent=SimpleNamespace(greedy_policy=policy),
        counters={"frames": 0, "train_s": 0.0},
        bar=SimpleNamespace(write=lambda line: None),
        log=lambda metrics, step: None,
        count_time=lambda: None,
        best=None,
        checked_at_frames=None,
    )


def test_the_best_check_is_kept_and_its_weights_are_the_ones_evaluated(monkeypatch):
    policy = torch.nn.Linear(2, 1)
    run = fake_run(policy)
    scripted = iter(CHECKS)

    def greedy_check(cfg, greedy_policy, algorithm):
        frames, record = next(scripted)
        assert frames == run.counters["frames"]
        return {**record, "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    for frames, _ in CHECKS:
        run.counters["frames"] = frames
        with torch.no_grad():
            policy.weight.fill_(frames)  # the weights at this check: its frames
        training.check_greedy(run)
    assert run.best["frames"] == 3000 and run.checked_at_frames == 4000
    assert run.counters["solved_at_frames"] == 3000
    assert float(policy.weight.detach()[0, 0]) == 4000.0  # the last weights, until selected

    assert select_policy(run.agent, run.best, keep_best=False, last_frames=4000) == 4000
    assert float(policy.weight.detach()[0, 0]) == 4000.0
    assert select_policy(run.agent, run.best, keep_best=True, last_frames=4000) == 3000
    assert torch.equal(policy.weight, torch.full((1, 2), 3000.0))


def test_the_check_cadence_is_the_learners_own_unless_the_budget_names_one():
    assert training.check_cadence(compose()) == 5  # ddpg: 5 x 1,024 frames
    assert training.check_cadence(compose(["algo=a2c"])) == 50  # 50 x 2,048 frames
    assert training.check_cadence(compose(["algo=ppo"])) == 25  # 25 x 4,096 frames
    assert training.check_cadence(compose(["algo=a2c", "budget.eval_every=3"])) == 3
    assert training.check_cadence(compose(["budget=paper"])) == 0  # never


def test_without_checks_the_last_policy_is_evaluated():
    policy = torch.nn.Linear(2, 1)
    before = policy.weight.clone()
    agent = SimpleNamespace(greedy_policy=policy)
    assert select_policy(agent, None, keep_best=True, last_frames=512) == 512
    assert torch.equal(policy.weight, before)


@pytest.mark.xdist_group("train")
def test_a_checked_run_evaluates_its_best_check_and_usv_evaluate_agrees(
    tmp_path, monkeypatch, capsys
):
    run_dir = tmp_path / "run"
    args = [
        "budget=smoke",
        "algo=ddpg_smoke",
        "env.max_steps=60",
        "budget.eval_every=2",
        "budget.eval_episodes=2",
        "logger=none",
        f"hydra.run.dir={run_dir}",
    ]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0
    out = capsys.readouterr().out
    checks = [line for line in out.splitlines() if line.startswith("greedy check at")]
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    frames = state["counters"]["frames"]
    # 8 iterations of 256 frames: checks after 2, 4, 6 and 8; the last one is not repeated
    assert (
        [int(line.split()[3]) for line in checks]
        == [512, 1024, 1536, 2048]
        == [512 * k for k in range(1, 5)]
    )
    assert frames == 2048
    best = state["best"]
    eval_json = json.loads((run_dir / "eval.json").read_text())
    assert {record["policy_at_frames"] for record in eval_json.values()} == {best["frames"]}

    again = tmp_path / "again.json"
    checkpoint = f"checkpoint={run_dir / 'checkpoint.pt'}"
    assert (
        run_in_process(monkeypatch, tmp_path, "evaluate", checkpoint, "episodes=2", f"out={again}")
        == 0
    )
    assert json.loads(again.read_text())["paper"] == eval_json["paper"]
