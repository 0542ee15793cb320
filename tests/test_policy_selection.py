"""The final evaluation sails the policy of the best greedy check: which check is kept, and that
its weights (not the last ones) are what is evaluated."""

from __future__ import annotations

import copy
import json
from types import SimpleNamespace

import pytest
import torch
from conftest import run_in_process

from usv_rl import compose, evaluation, training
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

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        if draw:  # the confirmation of the third check: met as well
            return {**CHECKS[2][1], "path_length_m": 1.0}
        frames, record = next(scripted)
        assert frames == run.counters["frames"]
        return {**record, "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)  # the confirmations'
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


LUCKY = {"success_rate": 1.00, "path_ratio": 1.05, "turns": 1.0}  # meets the target
UNLUCKY = {"success_rate": 0.90, "path_ratio": 1.12, "turns": 4.0}  # misses it


@pytest.mark.parametrize("confirm_checks", [0, 1, 2])
def test_a_check_that_meets_the_target_counts_only_once_new_starts_confirm_it(
    monkeypatch, confirm_checks
):
    """The check starts are met at 1000 and 2000 frames; at 1000 the first confirmation misses,
    at 2000 every confirmation meets it. Each draw is one the run has not sailed."""
    policy = torch.nn.Linear(2, 1)
    run = fake_run(policy)
    run.cfg = compose([f"budget.confirm_checks={confirm_checks}"])
    draws = []

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        if draw:
            draws.append(draw)
            met = run.counters["frames"] == 2000
            return {**(LUCKY if met else UNLUCKY), "path_length_m": 1.0}
        return {**LUCKY, "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)  # the confirmations'
    run.counters["frames"] = 1000
    first = training.check_greedy(run)
    run.counters["frames"] = 2000
    second = training.check_greedy(run)
    if confirm_checks == 0:  # the first check that meets the target stops training
        assert (first, second) == (True, False) and draws == []
        assert run.counters["solved_at_frames"] == 1000 and run.best["frames"] == 1000
    else:  # at 1000 one confirmation (it missed), at 2000 all of them
        assert (first, second) == (False, True)
        assert draws == list(range(1, confirm_checks + 2))
        assert run.counters["confirmation_draws"] == confirm_checks + 1
        assert run.counters["solved_at_frames"] == 2000 and run.best["frames"] == 2000


def test_a_policy_whose_confirmation_misses_ranks_by_that_confirmation(monkeypatch):
    """Met on the check starts, missed on new ones: it ranks below a check that was truly
    better (success 0.95) though its own check starts read 1.00."""
    policy = torch.nn.Linear(2, 1)
    run = fake_run(policy)
    better = {"success_rate": 0.95, "path_ratio": 1.20, "turns": 3.0, "path_length_m": 1.0}

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        if draw:
            return {**UNLUCKY, "path_length_m": 1.0}
        return better if run.counters["frames"] == 1000 else {**LUCKY, "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)  # the confirmations'
    for frames in (1000, 2000):
        run.counters["frames"] = frames
        assert training.check_greedy(run) is False
    assert run.best["frames"] == 1000 and "solved_at_frames" not in run.counters


def test_without_stopping_a_later_lucky_check_does_not_replace_a_confirmed_one(monkeypatch):
    """stop_when_solved=false: confirmed at 1000 (success 0.95); at 2000 the check starts read
    1.00 but new starts miss, so the policy of 1000 stays the best."""
    policy = torch.nn.Linear(2, 1)
    run = fake_run(policy)
    run.cfg = compose(["budget.stop_when_solved=false"])
    confirmed = {"success_rate": 0.95, "path_ratio": 1.05, "turns": 1.0, "path_length_m": 1.0}

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        if run.counters["frames"] == 1000:
            return confirmed
        return {**(UNLUCKY if draw else LUCKY), "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)
    run.counters["frames"] = 1000
    assert training.check_greedy(run) is True
    run.counters["frames"] = 2000
    assert training.check_greedy(run) is False
    assert run.best["frames"] == 1000 and run.counters["solved_at_frames"] == 1000
    assert run.counters["confirmation_draws"] == 2  # the lucky check was sailed on new starts


def test_a_resumed_run_confirms_on_draws_it_has_not_sailed(monkeypatch):
    """The draws sailed so far are a checkpointed counter, so a resume with another
    budget.confirm_checks never sails one of them again."""
    policy = torch.nn.Linear(2, 1)
    run = fake_run(policy)
    run.cfg = compose(["budget.confirm_checks=1"])
    run.counters["confirmation_draws"] = 4  # e.g. two rounds at confirm_checks=2 before
    draws = []

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        draws.append(draw)
        return {**LUCKY, "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)
    run.counters["frames"] = 1000
    assert training.check_greedy(run) is True
    assert draws == [0, 5] and run.counters["confirmation_draws"] == 5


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


@pytest.mark.xdist_group("train")
def test_a_run_with_validation_checks_sails_them_and_keeps_their_best(
    tmp_path, monkeypatch, capsys
):
    # budget.check_maps through the real CLI: every check (and confirmation) is on validation
    # maps, and the policy kept is the best of those checks.
    sailed = []
    check = evaluation.greedy_check

    def recording(cfg, policy, algorithm, draw=0):
        record = check(cfg, policy, algorithm, draw)
        sailed.append((record["map"], record["episodes"], draw))
        return record

    monkeypatch.setattr(training, "greedy_check", recording)
    run_dir = tmp_path / "run"
    args = [
        "budget=smoke",
        "algo=ddpg_smoke",
        "map=random",
        "map.pool_size=2",
        "env.max_steps=60",
        "budget.eval_every=4",
        "budget.check_maps=3",
        "logger=none",
        f"hydra.run.dir={run_dir}",
    ]
    assert run_in_process(monkeypatch, tmp_path, "train", *args) == 0
    assert [s[:2] for s in sailed] == [("validation", 3), ("validation", 3)]
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    assert state["best"]["record"]["map"] == "validation"
    assert state["best"]["frames"] in (1024, 2048)
    checks = [line for line in capsys.readouterr().out.splitlines() if "greedy check at" in line]
    assert len(checks) == 2


def test_a_resume_names_the_check_fields_it_changes():
    """Only what a check sails counts; a field the checkpoint's config lacks (older than it)
    counts at its schema default."""
    changed = training.changed_check_fields
    assert changed({"budget": {}}, compose()) == []
    shielded = ["env.shield_steps=5", "budget.check_shield_steps=0", "budget.eval_episodes=5"]
    assert set(changed({"budget": {"eval_episodes": 20}}, compose(shielded))) == {
        "eval_episodes",
        "check_shield_steps",
    }
    # the checks of a shielded run sail with its shield whether check_shield_steps is unset or 5
    assert (
        changed({"budget": {}}, compose(["env.shield_steps=5", "budget.check_shield_steps=5"]))
        == []
    )
    # validation maps have no jittered starts; the training map's checks no map seed
    on_maps = {"budget": {"check_maps": 50, "eval_episodes": 20}}
    assert changed(on_maps, compose(["budget.check_maps=50", "budget.eval_episodes=5"])) == []
    assert changed({"budget": {}}, compose(["budget.check_map_seed=31000"])) == []
    assert changed({"budget": {}}, compose(["budget.check_maps=50"])) == ["check_maps"]
    # how a record ranks is read afresh at every comparison
    assert changed({"budget": {}}, compose(["budget.solved_max_turns=5"])) == []


MISS = {"success_rate": 0.90, "path_ratio": 1.05, "turns": 1.0}  # misses the target


def resumed_run(policy: torch.nn.Module) -> SimpleNamespace:
    """A resumed run whose best check (its policy: weights 3000) ranks by a confirmation that
    missed, and whose agent holds its last weights (4000)."""
    run = fake_run(policy)
    with torch.no_grad():
        policy.weight.fill_(3000.0)
    run.best = {"frames": 3000, "record": MISS, "policy": copy.deepcopy(policy.state_dict())}
    with torch.no_grad():
        policy.weight.fill_(4000.0)
    run.check_changes = ["check_shield_steps"]
    run.counters["frames"] = 4000
    return run


def test_the_best_check_is_sailed_again_by_the_new_checks_and_confirmed(monkeypatch):
    """Its policy, not the agent's last one, sails the new check; where that meets the target it
    is confirmed on new starts as any check is, and a confirmation that misses is its rank."""
    policy = torch.nn.Linear(2, 1)
    run = resumed_run(policy)
    sailed, lines = [], []
    run.bar = SimpleNamespace(write=lines.append)
    miss = {**MISS, "success_rate": 0.80, "path_length_m": 1.0}

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        sailed.append((draw, float(greedy_policy.weight.detach()[0, 0])))
        return {**LUCKY, "path_length_m": 1.0} if draw == 0 else miss

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)
    training.recheck_best(run)
    assert sailed == [(0, 3000.0), (1, 3000.0)]  # the best's weights, then its confirmation
    assert float(policy.weight.detach()[0, 0]) == 4000.0  # the agent keeps its last weights
    assert run.best["record"] is miss and run.best["frames"] == 3000
    assert lines[0].startswith("resume: budget.check_shield_steps changed; the best check so far")


def test_a_check_that_ties_an_unconfirmed_best_is_confirmed_before_it_stops_the_run(
    monkeypatch,
):
    """A best sailed again after a resume can meet the target unconfirmed; a later check that
    meets it too ranks equal, and is confirmed all the same before it may stop training."""
    policy = torch.nn.Linear(2, 1)
    run = resumed_run(policy)
    run.best["record"] = {**LUCKY, "path_length_m": 1.0}  # met, unconfirmed, no solved_at

    def greedy_check(cfg, greedy_policy, algorithm, draw=0):
        return {**LUCKY, "path_length_m": 1.0} if draw == 0 else {**MISS, "path_length_m": 1.0}

    monkeypatch.setattr(training, "greedy_check", greedy_check)
    monkeypatch.setattr(evaluation, "greedy_check", greedy_check)
    assert training.check_greedy(run) is False
    assert run.counters["confirmation_draws"] == 1 and "solved_at_frames" not in run.counters


@pytest.mark.xdist_group("train")
def test_a_resume_that_unshields_the_checks_sails_the_best_check_again(
    tmp_path, monkeypatch, capsys
):
    # through the real CLI: a run checked with the shield it trains with, resumed with checks
    # of the policy alone, sails its best check again without the shield; a resume that
    # changes no check field does not
    run_dir = tmp_path / "run"
    common = ["env.max_steps=60", "budget.eval_every=2", "budget.eval_episodes=2", "logger=none"]
    args = ["budget=smoke", "algo=ddpg_smoke", "env.shield_steps=5", *common]
    assert run_in_process(monkeypatch, tmp_path, "train", *args, f"hydra.run.dir={run_dir}") == 0
    assert "shield steered" in capsys.readouterr().out  # its checks sailed with the shield
    checkpoint = f"resume={run_dir / 'checkpoint.pt'}"
    resumed = [checkpoint, "budget.total_frames=2560", f"hydra.run.dir={tmp_path / 'again'}"]
    assert run_in_process(monkeypatch, tmp_path, "train", *resumed) == 0
    assert not any(line.startswith("resume:") for line in capsys.readouterr().out.splitlines())
    unshielded = [
        f"resume={tmp_path / 'again' / 'checkpoint.pt'}",
        "budget.total_frames=3072",
        "budget.check_shield_steps=0",
        f"hydra.run.dir={tmp_path / 'third'}",
    ]
    assert run_in_process(monkeypatch, tmp_path, "train", *unshielded) == 0
    lines = capsys.readouterr().out.splitlines()
    (line,) = [line for line in lines if line.startswith("resume:")]
    assert line.startswith("resume: budget.check_shield_steps changed; the best check so far (")
    assert "shield steered" not in line
    checks = [line for line in lines if line.startswith("greedy check at")]
    assert checks and not any("shield steered" in line for line in checks)
    state = torch.load(tmp_path / "third" / "checkpoint.pt", weights_only=False)
    assert "shield_interventions" not in state["best"]["record"]  # kept as sailed again
