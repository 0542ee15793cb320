"""The one training loop every learner shares: set up, collect and learn, finish.

Each iteration collects ``frames_per_batch`` frames from N boats, lets the agent learn from them
and logs the episodes that finished; every ``budget.eval_every`` iterations (None: the learner's
``algo.eval_every``) a greedy check on the training map may stop training
(``budget.stop_when_solved``), and so do ``budget.max_episodes`` and ``budget.max_minutes`` of
training time (summed over the sessions of a resumed run). The final evaluation sails the policy
of the best greedy check (``budget.keep_best``; the last policy competes in one more check).
An on-policy learner's restart (``algo.restart_frames``) gives its new networks the whole frame
budget again and drops the best check of the networks before.
Checkpoints are written every ``budget.checkpoint_every`` iterations, at the end, and on Ctrl-C /
SIGTERM / SIGHUP (the MLflow run is then marked KILLED). The run ends with the final greedy
evaluation (``eval.json``).

Nothing is counted twice. A checkpoint counts only iterations whose learning finished; the
metrics of the iterations since the last checkpoint go to MLflow together with the next one, so
after a crash (even ``kill -9``) the MLflow run holds exactly the work its checkpoint holds, and
a resume logs no step again. A lock on the run folder keeps a second process out of a run that
is still training.
"""

from __future__ import annotations

import copy
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import OmegaConf
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from tqdm.auto import tqdm

from usv_rl.algos import Agent, make_agent, restore_agent, select_policy
from usv_rl.algos.common import whole_batches
from usv_rl.checkpoint import CHECKPOINT_NAME, RunLock, load_checkpoint, save_checkpoint
from usv_rl.devices import machine
from usv_rl.env import make_env, worker_env_factories
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import (
    check_rank,
    check_settings,
    confirmations,
    evaluate_agent_sets,
    greedy_check,
    is_solved,
)
from usv_rl.jsonfile import write_json
from usv_rl.plots import plot_curves, save_png
from usv_rl.rewards import REWARD_TERMS
from usv_rl.saved_config import read_saved_config
from usv_rl.tracking import (
    CHECKPOINT_TAG,
    TrackingLogger,
    find_checkpoint,
    make_logger,
    run_lock_path,
    ui_command,
)

EPISODE_KEYS = (
    "episode_reward",
    "step_count",
    "path_length_m",
    "turns",
    "collisions",
    "success",
    "reached",
    "invalid_actions",
)
HISTORY_KEYS = ("episode_reward", "step_count", "success")  # per training episode, checkpointed
RECENT_EPISODES = 100  # the window of train/success_rate_100 and train/return_100
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)  # stop like Ctrl-C: checkpoint, run KILLED


@dataclass
class TrainResult:
    """What a finished training leaves: eval.json's records, the per-episode history, where."""

    eval: dict[str, dict[str, Any]]
    history: dict[str, list[float]]
    run_dir: Path
    run_id: str | None
    counters: dict[str, Any]


@dataclass
class Run:
    """One training run in progress."""

    cfg: Any
    run_dir: Path
    overrides: list[str]
    agent: Agent
    collector: Collector
    logger: TrackingLogger
    bar: tqdm
    counters: dict[str, Any]
    history: dict[str, list[float]]
    locks: list[RunLock]  # this run's folder, the folder resumed from, the MLflow run
    resumed: bool  # a resumed run logs no (metric, step) MLflow already has
    pending: list[tuple[dict[str, float], int]] = field(default_factory=list)
    started_s: float = field(default_factory=time.perf_counter)
    prior_s: float = 0.0  # training time (s) of the sessions before a resume
    recent_success: deque = field(default_factory=lambda: deque(maxlen=RECENT_EPISODES))
    recent_return: deque = field(default_factory=lambda: deque(maxlen=RECENT_EPISODES))
    last_logged: dict[str, int] = field(default_factory=dict)  # metric -> step (resumed runs)
    # the best greedy check so far: {"frames", "record", "policy" (the greedy policy's weights)}
    best: dict[str, Any] | None = None
    checked_at_frames: int | None = None  # frames of the last greedy check
    # a resume that changed what the checks sail: those budget fields (the best is sailed again)
    check_changes: list[str] = field(default_factory=list)

    def count_time(self) -> None:
        """``counters["train_s"]``: training time so far, the sessions before a resume included."""
        self.counters["train_s"] = self.prior_s + time.perf_counter() - self.started_s

    @property
    def checkpoint_path(self) -> Path:
        return self.run_dir / CHECKPOINT_NAME

    def log(self, metrics: dict[str, float], step: int) -> None:
        """Queue metrics for MLflow; they go out after the next checkpoint, which holds them
        until then."""
        if self.resumed:
            metrics = {k: v for k, v in metrics.items() if step > self._last_step(k)}
        if metrics:
            self.pending.append((metrics, step))

    def _last_step(self, key: str) -> int:
        if key not in self.last_logged:
            last = self.logger.last_step(key)
            self.last_logged[key] = -1 if last is None else last
        return self.last_logged[key]

    def write_checkpoint(self) -> Path:
        """The checkpoint: agent, counters, history, run id, config, overrides, and the metrics
        MLflow has not taken yet."""
        return save_checkpoint(
            self.checkpoint_path,
            agent=self.agent.state_dict(),
            counters=self.counters,
            history=self.history,
            run_id=self.logger.run_id,
            config=OmegaConf.to_container(self.cfg, resolve=True, enum_to_str=True),
            overrides=self.overrides,
            pending_metrics=self.pending,
            best=self.best,
        )

    def flush(self) -> None:
        """Hand the queued metrics to MLflow, oldest first, each dropped once taken."""
        while self.pending:
            metrics, step = self.pending[0]
            self.logger.log_metrics(metrics, step=step)
            self.pending.pop(0)

    def save(self) -> Path:
        """Write the checkpoint, then the metrics it holds to MLflow, then the checkpoint
        itself (so ``resume=<run id>`` finds it from any machine that sees the store)."""
        path = self.write_checkpoint()
        self.flush()
        self.logger.log_artifact(path)
        return path

    def release(self, status: str) -> None:
        """End the MLflow run with ``status`` and let go of the locks."""
        try:
            self.logger.end(status)
        finally:
            for lock in self.locks:
                lock.release()


def train(cfg: Any, run_dir: str | Path, overrides: Sequence[str] = ()) -> TrainResult:
    """Train ``cfg.algo`` on ``cfg.map``, writing into ``run_dir``; ``overrides`` are the Hydra
    overrides ``cfg`` was composed with (kept in the checkpoint for ``usv-evaluate``)."""
    run = set_up(cfg, Path(run_dir), list(overrides))
    budget, counters = cfg.budget, run.counters
    eval_every = check_cadence(cfg)
    previous: dict[int, Any] = {}
    status = "FINISHED"
    try:
        previous = {sig: signal.signal(sig, raise_keyboard_interrupt) for sig in STOP_SIGNALS}
        if run.best is not None and run.check_changes and eval_every:
            recheck_best(run)
            run.count_time()
        tick = time.perf_counter()
        batches = run.collector if counters["frames"] < frames_target(cfg, counters) else ()
        for batch in batches:
            frames = counters["frames"] + batch.numel()
            losses = run.agent.learn(batch, frames)
            run.collector.update_policy_weights_()  # collector processes: the new weights
            counters["iteration"] += 1  # counted once its learning has finished
            counters["frames"] = frames
            if losses.get("restarts", 0) > counters.get("restarts", 0):  # algo.restart_frames
                record_restart(run, int(losses["restarts"]))
            finished = record_episodes(run, batch)
            elapsed, tick = time.perf_counter() - tick, time.perf_counter()
            log_iteration(run, batch, losses, finished, elapsed)
            check_due = eval_every and counters["iteration"] % eval_every == 0
            solved = check_due and check_greedy(run)
            run.count_time()
            if solved and budget.stop_when_solved:
                break
            if counters["iteration"] % budget.checkpoint_every == 0:
                run.save()
            if budget.max_episodes and counters["episodes"] >= budget.max_episodes:
                break
            if budget.max_minutes and counters["train_s"] >= 60.0 * budget.max_minutes:
                break
            if counters["frames"] >= frames_target(cfg, counters):
                break
        run.collector.shutdown()
        if budget.keep_best and eval_every and run.checked_at_frames != counters["frames"]:
            check_greedy(run)  # the last policy competes with the checked ones
            run.count_time()
        run.save()
        return finish(run)
    except (KeyboardInterrupt, Exception) as err:
        if not stopped_by_interrupt(err):
            status = "FAILED"
            run.write_checkpoint()  # MLflow may be what failed: no flush
            raise
        status = "KILLED"
        for sig in STOP_SIGNALS:  # a second signal (the process group's, then usv-table4's own)
            signal.signal(sig, signal.SIG_IGN)  # must not cut the checkpoint short
        run.count_time()
        path = run.write_checkpoint()
        try:
            run.flush()
            run.logger.log_artifact(path)
        except Exception as err:  # MLflow gone: the checkpoint keeps the metrics for a resume
            print(f"MLflow did not take the last metrics ({err}); the checkpoint holds them")
        run.bar.close()
        print(f"interrupted: checkpoint saved to {path}; resume={path}", file=sys.stderr)
        raise SystemExit(130) from None
    finally:
        run.bar.close()
        run.collector.shutdown(raise_on_error=False)  # collector processes too, on any exit
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        run.release(status)


def set_up(cfg: Any, run_dir: Path, overrides: list[str]) -> Run:
    """Seeds, locks, env, agent (restored when ``cfg.resume``), MLflow run, config.yaml,
    collector. Whatever fails on the way releases what was taken."""
    budget = cfg.budget
    if budget.threads:
        torch.set_num_threads(budget.threads)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    run_dir = run_dir.resolve()
    overrides = [arg for arg in overrides if not arg.startswith("resume=")]
    locks: list[RunLock] = []
    logger = None
    try:
        state = claim(cfg, run_dir, locks)
        staggered = cfg.algo.staggered_start
        env = make_env(cfg, batch_size=cfg.algo.num_envs, seed=cfg.seed, staggered_start=staggered)
        agent = make_agent(cfg.algo, env)
        counters: dict[str, Any] = {"iteration": 0, "frames": 0, "episodes": 0, "train_s": 0.0}
        history: dict[str, list[float]] = {key: [] for key in HISTORY_KEYS}
        best = None
        if state is not None:
            restore_agent(agent, state["agent"], cfg.resume)
            counters.update(state["counters"])
            history = state["history"]
            torch.set_rng_state(state["torch_rng"])
            best = state.get("best")

        tags = {
            "algorithm": cfg.algo.name,
            "map": cfg.map.name or str(cfg.map.source),
            "seed": str(cfg.seed),
            "reward": cfg.reward.name,
            "dynamics": str(cfg.env.dynamics),
        }
        logger = make_logger(cfg.logger, run_id=state["run_id"] if state else None, tags=tags)
        if state is None:
            lock = run_lock_path(cfg.logger, logger.run_id)
            if lock is not None:  # so that resume=<this run> waits until it ends
                locks.append(RunLock(lock))
                locks[-1].acquire("resume", f"MLflow run {logger.run_id}")
            logger.log_hparams(OmegaConf.to_container(cfg, resolve=True, enum_to_str=True))
        else:  # MLflow params are immutable: the run keeps its first config, the resume a tag
            logger.set_tags({"usv_rl.resumed_with": " ".join(overrides) or "(no overrides)"})
        config_path = run_dir / "config.yaml"
        config_path.write_text(OmegaConf.to_yaml(cfg, resolve=True))
        logger.log_artifact(config_path)
        logger.log_artifact(write_json(machine(), run_dir / "machine.json"))

        target = frames_target(cfg, counters)
        # restarts move the end (frames_target): such a run's collector is endless, the loop ends it
        restartable = getattr(cfg.algo, "restart_frames", None) is not None
        workers = cfg.algo.collector_workers
        worker_envs = None
        if workers > 1:
            worker_envs = worker_env_factories(
                cfg, cfg.algo.num_envs, workers, seed=cfg.seed, staggered_start=staggered
            )
        collector = agent.make_collector(
            env,
            total_frames=-1 if restartable else max(target - counters["frames"], 0),
            warmup=state is None,
            worker_envs=worker_envs,
        )
        logger.set_tags({CHECKPOINT_TAG: str(run_dir / CHECKPOINT_NAME)})  # resume=<run id>
        bar = tqdm(total=target, initial=counters["frames"], unit="frame", smoothing=0.1)
    except BaseException:
        if logger is not None:
            logger.end("FAILED")
        for lock in locks:
            lock.release()
        raise
    run = Run(
        cfg, run_dir, overrides, agent, collector, logger, bar, counters, history, locks,
        resumed=state is not None, prior_s=float(counters.get("train_s", 0.0)), best=best,
        check_changes=changed_check_fields(state["config"], cfg) if state else [],
    )  # fmt: skip
    for metrics, step in (state or {}).get("pending_metrics", []):
        run.log(metrics, step)  # what the checkpoint held for MLflow, less what MLflow has
    return run


def frames_target(cfg: Any, counters: dict[str, Any]) -> int:
    """The frames the run ends at: ``budget.total_frames`` (else ``algo.total_frames``) in
    whole batches, counted from the last restart (``algo.restart_frames``), if any."""
    frames = cfg.budget.total_frames or cfg.algo.total_frames
    budget = whole_batches(frames, cfg.algo.frames_per_batch)
    return budget + counters.get("restarted_at_frames", 0)


def record_restart(run: Run, restarts: int) -> None:
    """The agent drew new networks in this iteration: count it, give them a whole frame
    budget, let their checks alone pick the kept policy, and say so."""
    counters, frames = run.counters, run.counters["frames"]
    counters["restarts"] = restarts
    counters["restarted_at_frames"] = frames
    run.best, run.checked_at_frames = None, None
    run.bar.total = frames_target(run.cfg, counters)
    run.bar.write(
        f"restart at {frames} frames: no training episode reached the goal in the last"
        f" {run.cfg.algo.restart_frames} frames; new networks, for up to"
        f" {run.bar.total - frames} more frames"
    )


def changed_check_fields(saved: dict[str, Any], cfg: Any) -> list[str]:
    """The budget fields whose change since the saved config changes what a greedy check sails
    (:func:`check_settings`; a field older than the checkpoint counts at its schema default, as
    :func:`usv_rl.saved_config.read_saved_config` reads it)."""
    before = read_saved_config({"budget": saved.get("budget", {})}).budget
    old = check_settings(before, cfg.env.shield_steps)
    new = check_settings(cfg.budget, cfg.env.shield_steps)
    return [name for name in new if name in old and old[name] != new[name]]


def recheck_best(run: Run) -> None:
    """After a resume that changed what the checks sail, the best check's policy sailed again
    by the new checks (and confirmed, as any check, where it meets the target), so that the
    checks after the resume rank against a record of the same kind; the agent keeps its last
    weights."""
    best, budget = run.best, run.cfg.budget
    last = copy.deepcopy(run.agent.greedy_policy.state_dict())
    try:
        run.agent.greedy_policy.load_state_dict(best["policy"])
        record = greedy_check(run.cfg, run.agent.greedy_policy, run.cfg.algo.name)
        fields = ", ".join(f"budget.{name}" for name in run.check_changes)
        run.bar.write(
            f"resume: {fields} changed; the best check so far ({best['frames']} frames),"
            f" again: {record_line(record)}"
        )
        if is_solved(record, budget):
            record, _ = confirm(run, record)
        run.best = {**best, "record": record}
    finally:
        run.agent.greedy_policy.load_state_dict(last)


def check_cadence(cfg: Any) -> int:
    """Iterations between greedy checks: ``budget.eval_every``, else the learner's own."""
    if cfg.budget.eval_every is not None:
        return cfg.budget.eval_every
    return cfg.algo.eval_every


def claim(cfg: Any, run_dir: Path, locks: list[RunLock]) -> dict[str, Any] | None:
    """Lock this run's folder and, for a resume, the MLflow run and (where it can be written)
    the folder resumed from; the checkpoint to resume (None for a new run). A folder that
    holds another run's checkpoint is refused."""
    locks.append(RunLock.of_folder(run_dir))
    locks[-1].acquire("hydra.run.dir")
    state, source = None, None
    if cfg.resume:
        source = find_checkpoint(cfg.resume, cfg.logger).resolve()
        state = load_checkpoint(source)
        if source.parent != run_dir and os.access(source.parent, os.W_OK):
            locks.append(RunLock.of_folder(source.parent))
            locks[-1].acquire("resume")
        run_lock = run_lock_path(cfg.logger, state["run_id"])
        if run_lock is not None:  # the same run resumed from another folder
            locks.append(RunLock(run_lock))
            locks[-1].acquire("resume", f"MLflow run {state['run_id']}")
    here = run_dir / CHECKPOINT_NAME
    if here.is_file() and here != source:
        other = load_checkpoint(here).get("run_id")
        if state is None or other != state["run_id"]:
            whose = f"MLflow run {other}" if other else "not logged to MLflow"
            raise UsvConfigError(
                f"hydra.run.dir: {str(run_dir)!r} holds another run's checkpoint ({whose}); train"
                f" in another folder, or resume={here}"
            )
    return state


def episode_metrics(batch: TensorDictBase) -> dict[str, list[float]]:
    """Values at the last step of every episode that finished in this batch."""
    done = batch["next", "done"].squeeze(-1)
    if not bool(done.any()):
        return {key: [] for key in EPISODE_KEYS}
    return {key: batch["next", key][done].reshape(-1).float().tolist() for key in EPISODE_KEYS}


def record_episodes(run: Run, batch: TensorDictBase) -> dict[str, list[float]]:
    """Count and keep the episodes that finished in the batch; returns their metrics."""
    finished = episode_metrics(batch)
    run.counters["episodes"] += len(finished["episode_reward"])
    for key in run.history:
        run.history[key].extend(finished[key])
    run.recent_success.extend(finished["success"])
    run.recent_return.extend(finished["episode_reward"])
    return finished


def log_iteration(
    run: Run,
    batch: TensorDictBase,
    losses: dict[str, float],
    finished: dict[str, list[float]],
    elapsed_s: float,
) -> None:
    """Metrics of one iteration to MLflow (every ``logger.log_every``) and the progress bar."""
    frames = run.counters["frames"]
    terms = batch["next", "reward_terms"]
    means = torch.stack([terms[term].float().mean() for term in REWARD_TERMS]).tolist()
    metrics = {
        **losses,
        **{f"reward_term/{term}": mean for term, mean in zip(REWARD_TERMS, means, strict=True)},
        "frames": frames,
        "fps": batch.numel() / max(elapsed_s, 1e-9),
        "episodes": run.counters["episodes"],
    }
    for key, values in finished.items():
        if values:
            metrics[f"train/{key}"] = float(np.mean(values))
    if run.recent_success:
        metrics["train/success_rate_100"] = float(np.mean(run.recent_success))
        metrics["train/return_100"] = float(np.mean(run.recent_return))
    if run.logger.should_log(run.counters["iteration"]):
        run.log(metrics, frames)
    run.bar.update(batch.numel())
    run.bar.set_postfix(
        episodes=run.counters["episodes"],
        success=f"{np.mean(run.recent_success) if run.recent_success else 0:.2f}",
        ret=f"{np.mean(run.recent_return) if run.recent_return else 0:.1f}",
    )


def check_greedy(run: Run) -> bool:
    """A greedy check (the training map, or validation maps with ``budget.check_maps``): logged,
    printed, kept as ``run.best`` when it ranks above the best so far (one that meets the target
    only once new starts or maps confirm it); True when it meets the target, confirmed, for the
    first time."""
    frames, budget = run.counters["frames"], run.cfg.budget
    record = greedy_check(run.cfg, run.agent.greedy_policy, run.cfg.algo.name)
    run.checked_at_frames = frames
    run.bar.write(greedy_line(record, frames))
    run.log(numbers(record, "greedy/"), frames)
    solved = is_solved(record, budget)
    # confirmed where it would be the best, or would stop a run no confirmed check has solved
    # (a best sailed again after a resume can meet the target unconfirmed, and ties rank equal)
    if solved and (ranks_above_best(run, record) or "solved_at_frames" not in run.counters):
        record, solved = confirm(run, record)  # it ranks by a confirmation that misses
    if ranks_above_best(run, record):
        policy = copy.deepcopy(run.agent.greedy_policy.state_dict())
        run.best = {"frames": frames, "record": record, "policy": policy}
    if not solved or "solved_at_frames" in run.counters:
        return False
    run.counters["solved_at_frames"] = frames
    run.count_time()
    run.counters["solved_at_s"] = round(run.counters["train_s"], 1)
    run.log({"solved_at_frames": frames}, frames)
    return True


def ranks_above_best(run: Run, record: dict[str, Any]) -> bool:
    """Whether a check's record ranks above the best check so far (:func:`check_rank`)."""
    budget = run.cfg.budget
    return run.best is None or check_rank(record, budget) > check_rank(run.best["record"], budget)


def numbers(record: dict[str, Any], prefix: str) -> dict[str, float]:
    """The numeric fields of an eval record, as metrics named ``prefix + field``."""
    return {f"{prefix}{k}": v for k, v in record.items() if isinstance(v, int | float)}


def confirm(run: Run, record: dict[str, Any]) -> tuple[dict[str, Any], bool]:
    """Sail the policy that met the target on new starts (:func:`confirmations`); returns the
    first record that misses the target and False, or ``record`` and True."""
    frames, draws_done = run.counters["frames"], run.counters.get("confirmation_draws", 0)
    records = confirmations(run.cfg, run.agent.greedy_policy, run.cfg.algo.name, draws_done)
    run.counters["confirmation_draws"] = draws_done + len(records)
    for confirmation in records:
        where = "maps" if run.cfg.budget.check_maps else "starts"
        run.bar.write(f"  confirmation on new {where}: {record_line(confirmation)}")
        run.log(numbers(confirmation, "confirmation/"), frames)
    confirmed = is_solved(records[-1], run.cfg.budget) if records else True
    run.log({"greedy/confirmed": float(confirmed)}, frames)
    return (record, True) if confirmed else (records[-1], False)


def greedy_line(record: dict[str, Any], frames: int) -> str:
    """One line for a greedy check: success rate, mean path length and turns."""
    return f"greedy check at {frames} frames: {record_line(record)}"


def record_line(record: dict[str, Any]) -> str:
    """Success (collision-free) and reach rates, mean path length and ratio, turns of an
    eval.json record (and with traffic its vessel-collision rate and closest approach; with the
    safety shield the steps it steered an episode)."""
    path, ratio, turns = record["path_length_m"], record.get("path_ratio"), record["turns"]
    path_text = "-" if path is None else f"{path:.0f} m"
    if path is not None and ratio is not None:
        path_text += f" (x{ratio:.3f} the bound)"
    turns_text = "-" if turns is None else f"{turns:.1f}"
    line = (
        f"success {record['success_rate']:.2f} (reached {record.get('reach_rate', 0):.2f}),"
        f" path {path_text}, turns {turns_text}"
    )
    if "vessel_collision_rate" in record:  # with target ships
        line += f", vessel collisions {record['vessel_collision_rate']:.2f}"
        if record["min_separation_cells"] is not None:  # None: no ship in any episode
            line += f", closest approach {record['min_separation_cells']:.1f} cells"
    if "shield_interventions" in record:  # env.shield_steps
        line += f", shield steered {record['shield_interventions']:.2f} steps an episode"
    return line


def finish(run: Run) -> TrainResult:
    """The final greedy evaluation (eval.json), learning curves, artifacts and eval metrics."""
    cfg, run_dir, history = run.cfg, run.run_dir, run.history
    last = copy.deepcopy(run.agent.greedy_policy.state_dict())  # the actor the loss trains
    policy_frames = select_policy(run.agent, run.best, cfg.budget.keep_best, run.counters["frames"])
    try:
        records = evaluate_agent_sets(cfg, run.agent, run_dir)
    finally:  # a checkpoint written after this (Ctrl-C, a crash) holds the last policy
        run.agent.greedy_policy.load_state_dict(last)
    for record in records.values():
        record["policy_at_frames"] = policy_frames
    eval_path = write_json(records, run_dir / "eval.json")
    name = cfg.algo.name
    rewards = plot_curves(
        {name: [history["episode_reward"]]},
        xlabel="training episode",
        ylabel="episode reward",
        title="Reward per training episode",
        smooth=25,
    )
    steps = plot_curves(
        {name: [np.cumsum(history["step_count"])]},
        xlabel="training episode",
        ylabel="cumulative env steps",
        title="Cumulative steps over training episodes",
    )
    pictures = [
        save_png(rewards, run_dir / "reward_curve.png"),
        save_png(steps, run_dir / "cumulative_steps.png"),
    ]
    for path in (eval_path, *pictures, *run_dir.glob("trajectories*.png")):  # run.save: the
        run.logger.log_artifact(path)  # checkpoint
    final = {
        name: value
        for set_name, record in records.items()
        for name, value in numbers(record, f"eval/{set_name}/").items()
    }
    run.log(final, run.counters["frames"])
    run.flush()
    return TrainResult(records, history, run_dir, run.logger.run_id, dict(run.counters))


def summary(result: TrainResult, cfg_logger: Any) -> str:
    """The lines a finished run prints: where it wrote, what eval.json says, how to look."""
    lines = [f"run directory: {result.run_dir}"]
    for set_name, record in result.eval.items():
        lines.append(
            f"  {set_name} ({record['episodes']} episodes): {record_line(record)}, collisions"
            f" {record['collisions']:.2f}"
        )
    if result.run_id is not None:
        lines.append(f"MLflow run {result.run_id}: {ui_command(cfg_logger)}")
    return "\n".join(lines)


def stopped_by_interrupt(err: BaseException) -> bool:
    """Whether ``err`` is a KeyboardInterrupt or was raised while one was handled: tensordict
    0.14.3's ``to_module`` turns one raised inside it into a RuntimeError on its way out (2 of 14
    SIGTERMs sent to a DDPG training here), and that is still a stop, not a failure."""
    seen: BaseException | None = err
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__context__
    return False


def raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    """A handler for :data:`STOP_SIGNALS`: SIGTERM and SIGHUP take the Ctrl-C path."""
    raise KeyboardInterrupt(f"signal {signum}")
