"""``usv-train``: the one training loop every algorithm shares, as a Hydra app tracked in MLflow.

    usv-train                                   # the paper's DDPG on the paper map
    usv-train algo=a2c map=random               # config-only variants
    usv-train -m seed=0,1,2 algo.actor_lr=1e-3,3e-4 hydra/launcher=joblib
    usv-train resume=outputs/runs/<dir>/checkpoint.pt   # or resume=<mlflow run id>

Each iteration: collect ``frames_per_batch`` frames from N boats, let the agent learn from them,
log metrics of the episodes that finished. Checkpoints every ``budget.checkpoint_every``
iterations, at the end, and on Ctrl-C / SIGTERM (the MLflow run is then marked KILLED).
"""

from __future__ import annotations

import signal
import sys
import time
from collections import deque
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from usv_rl.algos import make_agent, whole_batches
from usv_rl.checkpoint import CHECKPOINT_TAG, find_checkpoint, load_checkpoint, save_checkpoint
from usv_rl.config import CONF_DIR, register_configs
from usv_rl.errors import check_overrides, exit_on_user_error, run_cli
from usv_rl.evaluation import (
    evaluate_agent_sets,
    greedy_check,
    is_solved,
    shortest_length_m,
)
from usv_rl.rewards import REWARD_TERMS
from usv_rl.tracking import git_commit, make_logger

EPISODE_KEYS = ("episode_reward", "step_count", "path_length_m", "turns", "collisions", "success")


def episode_metrics(batch) -> dict[str, list[float]]:
    """Values at the last step of every episode that finished in this batch."""
    done = batch["next", "done"].squeeze(-1)
    if not bool(done.any()):
        return {key: [] for key in EPISODE_KEYS}
    return {key: batch["next", key][done].reshape(-1).float().tolist() for key in EPISODE_KEYS}


def reward_term_means(batch) -> dict[str, float]:
    """Mean of each reward term over all frames of the batch."""
    terms = batch["next", "reward_terms"]
    return {f"reward_term/{term}": float(terms[term].float().mean()) for term in REWARD_TERMS}


def _raise_keyboard_interrupt(signum, frame):  # SIGTERM -> same path as Ctrl-C
    raise KeyboardInterrupt(f"signal {signum}")


def greedy_line(record: dict[str, Any], frames: int) -> str:
    """One line for a greedy check: success rate, mean path length and turns."""
    path, turns = record["path_length_m"], record["turns"]
    path_text = "-" if path is None else f"{path:.0f} m"
    turns_text = "-" if turns is None else f"{turns:.1f}"
    return (
        f"greedy check at {frames} frames: success {record['success_rate']:.2f}, "
        f"path {path_text}, turns {turns_text}"
    )


def train(cfg: DictConfig) -> dict[str, Any]:
    """Train ``cfg.algo`` on ``cfg.map``.

    Returns ``eval`` (the eval.json records), ``history`` (per training episode: reward, steps,
    success), ``run_dir``, ``run_id`` and ``counters``. Outside Hydra, ``cfg.run_dir`` names the
    output folder.
    """
    from usv_rl import make_env

    budget = cfg.budget
    if budget.threads:
        torch.set_num_threads(budget.threads)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    run_dir = Path(
        hydra.core.hydra_config.HydraConfig.get().runtime.output_dir
        if hydra.core.hydra_config.HydraConfig.initialized()
        else cfg.run_dir or "outputs/runs/manual"
    ).resolve()
    run_dir.mkdir(parents=True, exist_ok=True)

    overrides = (
        list(hydra.core.hydra_config.HydraConfig.get().overrides.task)
        if hydra.core.hydra_config.HydraConfig.initialized()
        else []
    )
    overrides = [arg for arg in overrides if not arg.startswith("resume=")]
    resume = find_checkpoint(cfg.resume, cfg.logger) if cfg.get("resume") else None
    state = load_checkpoint(resume) if resume else None

    env = make_env(cfg, batch_size=cfg.algo.num_envs, seed=cfg.seed)
    agent = make_agent(cfg.algo, env)
    counters = {"iteration": 0, "frames": 0, "episodes": 0}
    history: dict[str, list[float]] = {"episode_reward": [], "step_count": [], "success": []}
    if state is not None:
        agent.load_state_dict(state["agent"])
        counters.update(state["counters"])
        history = state["history"]
        torch.set_rng_state(state["torch_rng"])

    tags = {
        "algorithm": cfg.algo.name,
        "map": cfg.map.name or cfg.map.source,
        "seed": str(cfg.seed),
        "reward": cfg.reward.name,
        "dynamics": cfg.env.dynamics,
    }
    commit = git_commit()
    if commit:
        tags["mlflow.source.git.commit"] = commit
    logger = make_logger(cfg.logger, run_id=state["run_id"] if state else None, tags=tags)
    if state is None:
        logger.log_hparams(OmegaConf.to_container(cfg, resolve=True))
    else:  # MLflow params are immutable: the run keeps its first config, the resume is a tag
        logger.set_tags({"usv_rl.resumed_with": " ".join(overrides) or "(no overrides)"})
    config_path = run_dir / "config.yaml"
    config_path.write_text(OmegaConf.to_yaml(cfg, resolve=True))
    logger.log_artifact(config_path)

    total_frames = whole_batches(budget.total_frames, cfg.algo.frames_per_batch)
    remaining = max(total_frames - counters["frames"], 0)
    collector = agent.make_collector(
        env,
        total_frames=remaining,
        warmup=state is None,
    )
    checkpoint_path = run_dir / "checkpoint.pt"
    logger.set_tags({CHECKPOINT_TAG: str(checkpoint_path)})  # resume=<run id> finds it here

    def checkpoint() -> Path:
        return save_checkpoint(
            checkpoint_path,
            agent=agent.state_dict(),
            counters=counters,
            history=history,
            run_id=logger.run_id,
            config=OmegaConf.to_container(cfg, resolve=True),
            overrides=overrides,
        )

    recent_success: deque[float] = deque(maxlen=100)
    recent_return: deque[float] = deque(maxlen=100)
    previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    bar = tqdm(total=total_frames, initial=counters["frames"], unit="frame", smoothing=0.1)
    status = "FINISHED"
    shortest_m = shortest_length_m(cfg) if budget.eval_every else None
    start_time = time.perf_counter()
    try:
        tick = time.perf_counter()
        for batch in collector:
            frames = batch.numel()
            counters["iteration"] += 1
            counters["frames"] += frames
            losses = agent.learn(batch, counters["frames"])
            finished = episode_metrics(batch)
            counters["episodes"] += len(finished["episode_reward"])
            for key in history:
                history[key].extend(finished[key])
            recent_success.extend(finished["success"])
            recent_return.extend(finished["episode_reward"])
            elapsed = time.perf_counter() - tick
            tick = time.perf_counter()

            metrics = {**losses, **reward_term_means(batch), "frames": counters["frames"]}
            metrics["fps"] = frames / max(elapsed, 1e-9)
            metrics["episodes"] = counters["episodes"]
            for key, values in finished.items():
                if values:
                    metrics[f"train/{key}"] = float(np.mean(values))
            if recent_success:
                metrics["train/success_rate_100"] = float(np.mean(recent_success))
                metrics["train/return_100"] = float(np.mean(recent_return))
            if logger.should_log(counters["iteration"]):
                logger.log_metrics(metrics, step=counters["frames"])
            bar.update(frames)
            bar.set_postfix(
                episodes=counters["episodes"],
                success=f"{np.mean(recent_success) if recent_success else 0:.2f}",
                ret=f"{np.mean(recent_return) if recent_return else 0:.1f}",
            )
            if budget.eval_every and counters["iteration"] % budget.eval_every == 0:
                record = greedy_check(cfg, agent.greedy_policy, cfg.algo.name)
                bar.write(greedy_line(record, counters["frames"]))
                logger.log_metrics(
                    {f"greedy/{k}": v for k, v in record.items() if isinstance(v, int | float)},
                    step=counters["frames"],
                )
                if "solved_at_frames" not in counters and is_solved(record, budget, shortest_m):
                    counters["solved_at_frames"] = counters["frames"]
                    counters["solved_at_s"] = round(time.perf_counter() - start_time, 1)
                    logger.log_metrics(
                        {"solved_at_frames": counters["frames"]}, step=counters["frames"]
                    )
                    if budget.stop_when_solved:
                        break
            if counters["iteration"] % budget.checkpoint_every == 0:
                checkpoint()
            if budget.max_episodes and counters["episodes"] >= budget.max_episodes:
                break
        collector.shutdown()
        checkpoint()
        records = evaluate_agent_sets(cfg, agent, run_dir)
        from usv_rl.evaluation import write_json
        from usv_rl.plots import plot_curves, save_png

        eval_path = write_json(records, run_dir / "eval.json")
        rewards = save_png(
            plot_curves(
                {cfg.algo.name: [history["episode_reward"]]},
                xlabel="training episode",
                ylabel="episode reward",
                title="Reward per training episode",
                smooth=25,
            ),
            run_dir / "reward_curve.png",
        )
        steps = save_png(
            plot_curves(
                {cfg.algo.name: [np.cumsum(history["step_count"])]},
                xlabel="training episode",
                ylabel="cumulative env steps",
                title="Cumulative steps over training episodes",
            ),
            run_dir / "cumulative_steps.png",
        )
        for path in (checkpoint_path, eval_path, rewards, steps, run_dir / "trajectories.png"):
            if path.exists():
                logger.log_artifact(path)
        final = {
            f"eval/{name}/{key}": value
            for name, record in records.items()
            for key, value in record.items()
            if isinstance(value, int | float) and value is not None
        }
        logger.log_metrics(final, step=counters["frames"])
        return {
            "eval": records,
            "history": history,
            "run_dir": str(run_dir),
            "run_id": logger.run_id,
            "counters": dict(counters),
        }
    except KeyboardInterrupt:
        status = "KILLED"
        path = checkpoint()
        logger.log_artifact(path)
        bar.close()
        print(f"interrupted: checkpoint saved to {path}; resume={path}", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception:
        status = "FAILED"
        checkpoint()
        raise
    finally:
        bar.close()
        signal.signal(signal.SIGTERM, previous)
        logger.end(status)


register_configs()


@hydra.main(config_path=str(CONF_DIR), config_name="config", version_base="1.3")
@exit_on_user_error
def main(cfg: DictConfig) -> None:
    """Hydra entry point."""
    train(cfg)


@run_cli
def cli() -> None:
    """Console script ``usv-train``: bad overrides fail before Hydra starts, with exit status 2."""
    check_overrides(sys.argv[1:])
    main()


if __name__ == "__main__":
    cli()
