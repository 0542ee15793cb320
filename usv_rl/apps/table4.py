"""``usv-table4``: the paper's Table 4 and Figures 4-6, DDPG vs A2C vs A*, from one command.

    usv-table4                                     # 5 seeds per learner + A* on the paper map
    usv-table4 preset=quick out_dir=DIR            # a few minutes: CI and smoke checks
    usv-table4 map=random                          # learners trained on random maps
    usv-table4 methods=[ddpg,astar] seeds=[0,1,2]
    usv-table4 from_sweep=outputs/multirun/<date>  # aggregate `usv-train -m` job folders
    usv-table4 from_sweep=usv-rl                   # ... or the runs of an MLflow experiment
    usv-table4 +experiment=imazu                   # trained in traffic, scored on 22 Imazu cases

Every override but the table's own keys applies to every method. Each run writes
``table4_run.json`` into ``<out_dir>/<method>/seed<k>/`` and the tables are rewritten after it,
so a crash, Ctrl-C, SIGTERM or SIGHUP keeps what was done (and stops the running trainings, each
with its checkpoint) and a rerun of the same config reuses it; a seed
folder of an unfinished run or another config is moved aside (``seed<k>.replaced-<time>``).
"""

from __future__ import annotations

import copy
import multiprocessing
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from usv_rl.config import compose, hydra_app
from usv_rl.errors import UsvConfigError
from usv_rl.jsonfile import write_json
from usv_rl.map_config import map_from_config
from usv_rl.report import (
    LEARNERS,
    aggregate,
    table_markdown,
    table_metrics,
    write_figures,
    write_tables,
)
from usv_rl.runs import (
    RUN_FILE,
    astar_run,
    dir_runs,
    fill_paths,
    learner_run,
    mlflow_runs,
    reusable,
)
from usv_rl.tracking import make_logger, nested_under
from usv_rl.training import STOP_SIGNALS, raise_keyboard_interrupt


@hydra_app("table4")
def cli(cfg: DictConfig) -> None:
    """Run every method and seed (or read a sweep), then write the tables and figures."""
    user = list(HydraConfig.get().overrides.task)
    for arg in user:
        key = arg.split("=", 1)[0].lstrip("+~")
        if key in ("algo", "seed"):
            raise UsvConfigError(
                f"{key}: chosen by usv-table4; use methods=[ddpg,a2c,astar] and"
                " seeds=[0,1,2,3,4] instead"
            )
    out_dir = Path(HydraConfig.get().runtime.output_dir)
    if cfg.from_sweep:
        runs = sweep_runs(cfg)
        tags = {"algorithm": "table4", "from_sweep": cfg.from_sweep}
        with make_logger(cfg.logger, tags=tags) as logger:
            finish(runs, out_dir, cfg.smooth, logger)
        return
    map_from_config(cfg.map)  # unreachable goal, bad file...: fails here, before any training
    jobs = planned_jobs(cfg, user, out_dir)
    tags = {"algorithm": "table4", "map": cfg.map.name or str(cfg.map.source)}
    with make_logger(cfg.logger, tags=tags) as logger:
        logger.log_hparams({"methods": [str(m) for m in cfg.methods], "seeds": list(cfg.seeds)})
        previous = {}
        try:
            # SIGTERM (a cluster's time limit, kill) and SIGHUP stop the table as Ctrl-C does, so
            # that its trainings stop too; a signal ignored already (nohup's SIGHUP) stays so
            for sig in STOP_SIGNALS:
                if signal.getsignal(sig) is not signal.SIG_IGN:
                    previous[sig] = signal.signal(sig, raise_keyboard_interrupt)
            with nested_under(logger.run_id):  # the trainings become child runs of this one
                runs = run_jobs(jobs, cfg.workers, out_dir)
        except KeyboardInterrupt:
            print(f"interrupted: finished runs and their table are in {out_dir}", file=sys.stderr)
            raise SystemExit(130) from None
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        finish(runs, out_dir, cfg.smooth, logger)


def run_jobs(jobs: list[tuple[Any, ...]], workers: int, out_dir: Path) -> list[dict[str, Any]]:
    """Every job, ``workers`` at a time (1: in this process), in the order planned; the tables
    are rewritten after each run that ends, so a partial table is always on disk."""
    runs: list[dict[str, Any]] = []
    started = time.perf_counter()
    at_once = "one after another" if workers == 1 else f"{workers} at a time"
    print(f"table4: {len(jobs)} runs, {at_once}, into {out_dir}", file=sys.stderr)

    def finished(run: dict[str, Any]) -> None:  # the tables rewritten, then a progress line
        runs.append(run)
        write_tables(aggregate(runs), out_dir)
        minutes = (time.perf_counter() - started) / 60
        print(
            f"table4: {len(runs)} of {len(jobs)} runs finished ({run['method']} seed"
            f" {run['seed']}; {minutes:.1f} min in); the table so far: {out_dir / 'table4.md'}",
            file=sys.stderr,
        )

    if workers == 1:
        for job in jobs:
            finished(one_run(*job))
        return runs
    context = multiprocessing.get_context("spawn")  # no torch / OpenMP state forked
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init)
    pending: set[Future] = set()
    try:
        pending = {pool.submit(one_run, *job) for job in jobs}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                finished(future.result())  # a failed run stops the table, as at workers=1
    except BaseException:  # Ctrl-C, SIGTERM, SIGHUP or a failed run: the trainings stop
        for future in pending:
            future.cancel()
        for process in list(getattr(pool, "_processes", {}).values()):
            if process.is_alive():
                process.terminate()  # SIGTERM: train() checkpoints and marks its run KILLED
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return runs


def _worker_init() -> None:
    """A worker ignores Ctrl-C (the terminal sends it to every process): the parent, which
    sees it too, stops the running trainings with SIGTERM."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class _Stop:
    """Set in a process once one of its runs was stopped by a signal: the pool has already
    handed each worker its next run, which then ends at once instead of training."""

    requested = False


def planned_jobs(cfg: DictConfig, user: list[str], out_dir: Path) -> list[tuple[Any, ...]]:
    """(method, config, run folder, overrides) of every run, all composed and checked first."""
    jobs = []
    traffic = cfg.traffic.mode != "none" or bool(cfg.budget.eval_imazu_cases)
    methods = list(cfg.methods) + [
        m for m in (cfg.traffic_methods if traffic else []) if m not in cfg.methods
    ]
    for method in methods:
        algo = [f"algo={cfg.algo_options.get(method, method)}"] if method in LEARNERS else []
        method_cfg = compose([*algo, *user, f"out_dir={out_dir}"], "table4")
        seeds = cfg.seeds if method in LEARNERS else cfg.seeds[:1]
        for seed in seeds:
            job = copy.deepcopy(method_cfg)
            job.seed = int(seed)
            jobs.append((method, job, out_dir / str(method) / f"seed{seed}", [*algo, *user]))
    return jobs


def one_run(method: str, job: DictConfig, run_dir: Path, overrides: list[str]) -> dict[str, Any]:
    """A method's seed: reused from an earlier run of the same config, or run now."""
    if _Stop.requested:
        raise SystemExit(130)
    try:
        return _one_run(method, job, run_dir, overrides)
    except (KeyboardInterrupt, SystemExit):  # train() stopped by Ctrl-C, SIGTERM or SIGHUP
        _Stop.requested = True
        raise


def _one_run(method: str, job: DictConfig, run_dir: Path, overrides: list[str]) -> dict[str, Any]:
    """:func:`one_run` itself."""
    run = reusable(run_dir, job)
    if run is not None:
        print(f"table4: reusing {run_dir / RUN_FILE}", file=sys.stderr)
        fill_paths([run])  # a run of an older table may lack the grid's paths
        return run
    if run_dir.exists():  # an interrupted seed, or one of another config: kept beside
        aside = run_dir.with_name(f"{run_dir.name}.replaced-{time.strftime('%Y%m%d-%H%M%S')}")
        run_dir.rename(aside)
        print(f"table4: {run_dir} was not this config's finished run; moved to {aside}")
    print(f"table4: {method} seed {job.seed} in {run_dir}", file=sys.stderr)
    if job.budget.threads:  # a worker process starts with torch's default
        torch.set_num_threads(job.budget.threads)
    if method in LEARNERS:
        run = learner_run(job, run_dir, [*overrides, f"seed={job.seed}"])
    else:
        run = astar_run(job, method)
    write_json(run, run_dir / RUN_FILE)
    return run


def sweep_runs(cfg: DictConfig) -> list[dict[str, Any]]:
    """The runs of a folder (a table's out_dir, a Hydra multirun) or an MLflow experiment."""
    root = Path(cfg.from_sweep)
    if root.is_file():
        raise UsvConfigError(
            f"from_sweep: {cfg.from_sweep!r} is a file, not a folder or an experiment"
        )
    runs = dir_runs(root) if root.is_dir() else mlflow_runs(cfg.from_sweep, cfg.logger)
    fill_paths(runs)
    return runs


def finish(runs: list[dict[str, Any]], out_dir: Path, smooth: int, logger: Any) -> None:
    """Aggregate, write tables and figures, log them, print the table."""
    table = aggregate(runs)
    files = write_tables(table, out_dir) + write_figures(runs, out_dir, smooth)
    logger.log_metrics(table_metrics(table))
    for path in files:
        logger.log_artifact(path)
    print(table_markdown(table))
    print(f"wrote {', '.join(str(path) for path in files)}")


if __name__ == "__main__":
    cli()
