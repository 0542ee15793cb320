"""``usv-table4``: the paper's Table 4 and Figures 4-6, DDPG vs A2C vs A*, from one command.

    usv-table4                                     # 5 seeds per learner + A* on the paper map
    usv-table4 preset=quick out_dir=DIR            # about two minutes: CI and smoke checks
    usv-table4 map=random                          # learners trained on random maps; every
                                                   # method also scored on held-out maps
    usv-table4 methods=[ddpg,astar] seeds=[0,1,2]
    usv-table4 from_sweep=outputs/multirun/<date>  # aggregate `usv-train -m` job folders
    usv-table4 from_sweep=usv-rl                   # ... or the runs of an MLflow experiment

``out_dir=``, ``preset=`` (quick | full) and ``from_sweep=`` belong to this command; ``methods=``
and ``seeds=`` are short for ``table4.methods=`` / ``table4.seeds=``. Every other argument is a
Hydra override applied to every method on top of ``+experiment=table4``.

Each learner seed is trained in-process by :func:`usv_rl.train.train` in
``<out_dir>/<method>/seed<k>/``; A* is planned and sailed by :func:`usv_rl.plan.plan_and_sail`
in the same env. Every finished run writes ``table4_run.json`` into its folder and the tables are
rewritten at once, so a crash or Ctrl-C keeps what was done, a rerun with the same config reuses
it, and ``from_sweep=<out_dir>`` re-derives the table from those files.

Statistics: mean and Student-t 95% half-width over runs (seeds); ``ci95`` is null for one run,
which is always the case for A* (deterministic, run once). Greedy path length and turns are means
over successful episodes only (as in eval.json), so ``n`` counts the runs that reached the goal.
The paper reports reward and steps of training for the learners; for A*, which has no training,
its numbers are set beside our greedy reward and steps.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from usv_rl.errors import UsvConfigError, run_cli

LEARNERS = ("ddpg", "a2c")
PLANNERS = ("astar",)
METHODS = LEARNERS + PLANNERS
LABELS = {"ddpg": "DDPG", "a2c": "A2C (Actor-Critic)", "astar": "A*"}
PAPER_LABELS = {"ddpg": "DDPG, paper", "a2c": "Actor-Critic, paper", "astar": "A-star, paper"}
HELD_OUT = "held_out"
RUN_FILE = "table4_run.json"
TABLE_NAMES = ("table4.md", "table4.csv", "table4.json")
APP_KEYS = ("out_dir", "preset", "from_sweep")
ALIASES = {"methods": "table4.methods", "seeds": "table4.seeds"}
DEFAULT_OUT_ROOT = Path("outputs") / "table4"

# The numeric metrics of eval.json, and the two training columns of the paper's Table 4.
STRING_KEYS = ("algorithm", "map")
TRAIN_KEYS = ("train_avg_reward", "train_avg_steps")
# Table columns (key, header); every key is a metric of table4.json holding mean / ci95 / n.
COLUMNS = (
    ("train_avg_reward", "avg reward (train)"),
    ("train_avg_steps", "avg steps (train)"),
    ("success_rate", "success rate"),
    ("avg_reward", "reward (greedy)"),
    ("avg_steps", "steps (greedy)"),
    ("path_length_m", "path length (m)"),
    ("turns", "turns"),
    ("collisions", "collisions"),
)
# The paper's Table 4 (section 4), under the column each number belongs to here.
PAPER_TABLE4 = {
    "ddpg": {
        "train_avg_reward": 170.65,
        "train_avg_steps": 366.42,
        "path_length_m": 2315.76,
        "turns": 3,
    },
    "a2c": {
        "train_avg_reward": 163.70,
        "train_avg_steps": 432.78,
        "path_length_m": 2513.41,
        "turns": 19,
    },
    "astar": {"avg_reward": 105.63, "avg_steps": 537.51, "path_length_m": 2607.93, "turns": 6},
}
CI_NOTE = (
    "mean and Student-t 95% half-width (ci95) over runs; ci95 null for a single run (A* is"
    " deterministic and runs once); n: runs with a value (path length and turns need a success)"
)


@dataclass
class Table4Config:
    """Which methods and seeds a Table-4 run compares (Hydra node ``table4``)."""

    methods: list[str] = field(default_factory=lambda: ["ddpg", "a2c", "astar"])
    seeds: list[int] = field(default_factory=lambda: [0, 1, 2, 3, 4])
    smooth: int = 25  # moving-average window (episodes) of the smoothed Figure-5 curves
    astar_clearance: float | None = None  # planner clearance in cells; None: map.clearance_cells


@dataclass(frozen=True)
class Preset:
    """Overrides for every method (``common``) and per method, applied before the user's."""

    common: tuple[str, ...] = ()
    per_method: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


# quick: the smoke budget with small batches and two seeds (about two minutes on 2 CPU cores).
PRESETS = {
    "full": Preset(),
    "quick": Preset(
        common=("budget=smoke", "budget.eval_maps=2", "table4.seeds=[0,1]"),
        per_method={
            "ddpg": (
                "algo.num_envs=4",
                "algo.frames_per_batch=256",
                "algo.init_random_frames=512",
                "algo.batch_size=64",
                "algo.buffer_size=8192",
                "algo.utd_ratio=0.05",
            ),
            "a2c": ("algo.num_envs=4", "algo.frames_per_batch=256"),
        },
    ),
}


# ----------------------------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------------------------


def mean_ci95(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """Mean, Student-t 95% half-width and count of the non-null values (ci95 None below 2)."""
    import numpy as np
    from scipy import stats

    kept = [float(v) for v in values if v is not None and not math.isnan(float(v))]
    n = len(kept)
    if n == 0:
        return {"mean": None, "ci95": None, "n": 0}
    mean = float(np.mean(kept))
    if n == 1:
        return {"mean": mean, "ci95": None, "n": 1}
    half = float(stats.t.ppf(0.975, n - 1) * np.std(kept, ddof=1) / math.sqrt(n))
    return {"mean": mean, "ci95": half, "n": n}


def training_summary(history: Mapping[str, Sequence[float]]) -> dict[str, float | int | None]:
    """The paper's training columns: mean reward and mean length of all training episodes."""
    rewards = list(history.get("episode_reward", []))
    steps = list(history.get("step_count", []))
    return {
        "train_avg_reward": float(sum(rewards) / len(rewards)) if rewards else None,
        "train_avg_steps": float(sum(steps) / len(steps)) if steps else None,
        "train_episodes": len(rewards),
    }


# ----------------------------------------------------------------------------------------------
# Aggregation: per-run records -> table4.json, .md, .csv
# ----------------------------------------------------------------------------------------------


def _method_order(method: str) -> tuple[int, str]:
    return (METHODS.index(method) if method in METHODS else len(METHODS), method)


def group_runs(runs: Sequence[Mapping[str, Any]]) -> dict[str, list[Mapping[str, Any]]]:
    """Runs grouped by method (DDPG, A2C, A*, then others), each group sorted by seed."""
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for run in runs:
        groups.setdefault(run["method"], []).append(run)
    return {
        method: sorted(groups[method], key=lambda r: r["seed"])
        for method in sorted(groups, key=_method_order)
    }


def _numeric_keys(records: Sequence[Mapping[str, Any]]) -> list[str]:
    """Numeric record keys: eval.json's first, then any extras (A*: planning time...)."""
    from usv_rl.evaluation import EVAL_KEYS

    keys = [key for key in EVAL_KEYS if key not in STRING_KEYS]
    extras = {
        key
        for record in records
        for key, value in record.items()
        if key not in EVAL_KEYS and isinstance(value, int | float) and not isinstance(value, bool)
    }
    return keys + sorted(extras)


def summarize_method(
    group: Sequence[Mapping[str, Any]], set_name: str, *, training: bool = True
) -> dict[str, Any]:
    """One method's entry: every metric of the set's records as mean / ci95 / n over runs, and
    (``training``) the paper's two training columns."""
    records = [run["eval"][set_name] for run in group if set_name in run["eval"]]
    entry: dict[str, Any] = {
        "algorithm": group[0]["method"],
        "map": set_name,
        "seeds": [run["seed"] for run in group if set_name in run["eval"]],
        "runs": len(records),
    }
    for key in _numeric_keys(records):
        entry[key] = mean_ci95([record.get(key) for record in records])
    for key in TRAIN_KEYS if training else ():
        entry[key] = mean_ci95(
            [run["training"].get(key) for run in group if set_name in run["eval"]]
        )
    return entry


def _lower_bound(runs: Sequence[Mapping[str, Any]], set_name: str) -> float | None:
    """The shortest-path lower bound (m) of a set, from the first run that has one."""
    for run in runs:
        value = run.get("lower_bound_m", {}).get(set_name)
        if value is not None:
            return value
    return None


def train_set_name(runs: Sequence[Mapping[str, Any]]) -> str:
    """Name of the training-map evaluation set (the one that is not held out)."""
    names = sorted({run["train_set"] for run in runs})
    return names[0] if len(names) == 1 else "+".join(names)


def aggregate(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """table4.json: one entry per method for the training map(s), the lower bound, the paper's
    numbers, and the held-out maps under ``generalisation``."""
    if not runs:
        raise UsvConfigError("table4: no runs to aggregate")
    groups = group_runs(runs)
    ordered = [run for group in groups.values() for run in group]
    table: dict[str, Any] = {}
    for method, group in groups.items():
        table[method] = summarize_method(group, group[0]["train_set"])
    # exact: visibility-graph shortest path of a point boat at the map's clearance
    bound = _lower_bound(ordered, ordered[0]["train_set"])
    table["lower_bound"] = {"map": train_set_name(ordered), "shortest_path_length_m": bound}
    table["paper"] = {method: dict(values) for method, values in PAPER_TABLE4.items()}
    held = {method: group for method, group in groups.items() if HELD_OUT in group[0]["eval"]}
    if held:
        generalisation: dict[str, Any] = {
            method: summarize_method(group, HELD_OUT, training=False)
            for method, group in held.items()
        }
        generalisation["lower_bound"] = {
            "map": HELD_OUT,
            "shortest_path_length_m": _lower_bound(ordered, HELD_OUT),
        }
        table["generalisation"] = generalisation
    table["notes"] = {"statistics": CI_NOTE, "methods": list(groups)}
    return table


def _cell(metric: Mapping[str, Any] | float | int | None) -> str:
    """``mean ± ci95`` with two decimals; ``n/a`` when there is no value."""
    if metric is None:
        return ""
    if isinstance(metric, int):
        return str(metric)
    if not isinstance(metric, Mapping):
        return f"{float(metric):.2f}"
    if metric["mean"] is None:
        return "n/a"
    if metric["ci95"] is None:
        return f"{metric['mean']:.2f}"
    return f"{metric['mean']:.2f} ± {metric['ci95']:.2f}"


def _section_rows(
    section: Mapping[str, Any], with_paper: Mapping[str, Any] | None
) -> list[tuple[str, str, str, Mapping[str, Any]]]:
    """(source, method, runs, metrics) rows: ours, the paper's beside each, the lower bound."""
    rows = []
    for method, entry in section.items():
        if not isinstance(entry, Mapping) or "algorithm" not in entry:
            continue
        rows.append(("ours", method, str(entry["runs"]), entry))
        if with_paper is not None and method in with_paper:
            rows.append(("paper", method, "", with_paper[method]))
    bound = section["lower_bound"]["shortest_path_length_m"]
    rows.append(("lower_bound", "shortest", "", {"path_length_m": bound}))
    return rows


def _label(source: str, method: str) -> str:
    if source == "paper":
        return PAPER_LABELS.get(method, f"{method}, paper")
    if source == "lower_bound":
        return "shortest path (lower bound)"
    return LABELS.get(method, method)


def table_markdown(table: Mapping[str, Any]) -> str:
    """table4.md: the main table beside the paper's numbers, and the held-out section."""

    def render(section: Mapping[str, Any], paper: Mapping[str, Any] | None) -> list[str]:
        columns = [c for c in COLUMNS if paper is not None or c[0] not in TRAIN_KEYS]
        lines = [
            "| method | runs | " + " | ".join(title for _, title in columns) + " |",
            "|" + "---|" * (len(columns) + 2),
        ]
        for source, method, runs, metrics in _section_rows(section, paper):
            cells = [_cell(metrics.get(key)) for key, _ in columns]
            lines.append(f"| {_label(source, method)} | {runs} | " + " | ".join(cells) + " |")
        return lines

    lines = [
        "# Table 4: running results of each algorithm",
        "",
        f"Training map: {table['lower_bound']['map']}. Greedy columns: the final evaluation"
        " (eval.json); training columns: all training episodes. The paper's rows are for the"
        " paper's map.",
        f"Statistics: {table['notes']['statistics']}.",
        "",
        *render(table, table["paper"]),
    ]
    if "generalisation" in table:
        lines += [
            "",
            "## Generalisation: held-out random maps, never seen in training",
            "",
            *render(table["generalisation"], None),
        ]
    return "\n".join(lines) + "\n"


def table_rows(table: Mapping[str, Any]) -> list[dict[str, Any]]:
    """table4.csv rows: section, source, method, runs, then ``<metric>_mean`` / ``_ci95``."""
    sections = [("train_map", table, table["paper"])]
    if "generalisation" in table:
        sections.append((HELD_OUT, table["generalisation"], None))
    rows = []
    for name, section, paper in sections:
        for source, method, runs, metrics in _section_rows(section, paper):
            row: dict[str, Any] = {"section": name, "source": source, "method": method}
            row["runs"] = runs
            for key, _ in COLUMNS:
                value = metrics.get(key)
                if isinstance(value, Mapping):
                    row[f"{key}_mean"], row[f"{key}_ci95"] = value["mean"], value["ci95"]
                else:
                    row[f"{key}_mean"], row[f"{key}_ci95"] = value, None
            rows.append(row)
    return rows


def write_tables(table: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """Write table4.md, table4.csv and table4.json into ``out_dir``."""
    from usv_rl.evaluation import write_json

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md_path, csv_path, json_path = (out_dir / name for name in TABLE_NAMES)
    md_path.write_text(table_markdown(table))
    rows = table_rows(table)
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    write_json(dict(table), json_path)
    return [md_path, csv_path, json_path]


# ----------------------------------------------------------------------------------------------
# Figures 4-6
# ----------------------------------------------------------------------------------------------


def _figure_run(group: Sequence[dict[str, Any]], set_name: str) -> dict[str, Any] | None:
    """The run whose greedy path Figure 4 shows: the lowest seed that reached the goal."""
    having = [run for run in group if set_name in run["eval"]]
    for run in having:
        if (run["eval"][set_name].get("success_rate") or 0) > 0:
            return run
    return having[0] if having else None


def write_figures(runs: Sequence[dict[str, Any]], out_dir: str | Path, smooth: int) -> list[Path]:
    """Figure 4 (paths on the training map, and on the first held-out map), 5 (reward per
    training episode) and 6 (cumulative env steps), as PNGs in ``out_dir``."""
    import numpy as np

    from usv_rl.maps import map_from_dict
    from usv_rl.plots import plot_curves, plot_paths, save_png

    out_dir = Path(out_dir)
    groups = group_runs(runs)
    written = []
    first = next(iter(groups.values()))[0]
    figure_sets = {first["train_set"]: "figure4_paths.png"}
    if HELD_OUT in first["eval"]:
        figure_sets[HELD_OUT] = "figure4_paths_held_out.png"
    for set_name, file_name in figure_sets.items():
        paths, the_map = {}, None
        for method, group in groups.items():
            run = _figure_run(group, set_name)
            if run is None or set_name not in run["maps"]:
                continue
            path = run_path(run, set_name)
            the_map = the_map or run["maps"][set_name]
            if path is not None and run["maps"][set_name] == the_map:
                paths[method] = np.asarray(path)
        if the_map is not None:
            m = map_from_dict(the_map, where=f"{set_name} map")
            fig = plot_paths(m, paths, title=f"Figure 4: paths on {m.name or set_name}")
            written.append(save_png(fig, out_dir / file_name))
    histories = {
        method: [run["history"] for run in group]
        for method, group in groups.items()
        if any(run["history"]["episode_reward"] for run in group)
    }
    if not histories:
        return written
    fig5 = plot_curves(
        {method: [h["episode_reward"] for h in hs] for method, hs in histories.items()},
        xlabel="training episode",
        ylabel="episode reward",
        title="Figure 5: reward per training episode (mean over seeds, band: min-max)",
        smooth=smooth,
    )
    written.append(save_png(fig5, out_dir / "figure5_rewards.png"))
    fig6 = plot_curves(
        {method: [np.cumsum(h["step_count"]) for h in hs] for method, hs in histories.items()},
        xlabel="training episode",
        ylabel="cumulative env steps",
        title="Figure 6: cumulative env steps over training episodes",
    )
    written.append(save_png(fig6, out_dir / "figure6_cumulative_steps.png"))
    return written


# ----------------------------------------------------------------------------------------------
# Running the methods
# ----------------------------------------------------------------------------------------------


def parse_args(argv: Sequence[str]) -> tuple[dict[str, str], list[str]]:
    """Split ``key=value`` arguments into this app's options and Hydra overrides."""
    options, overrides = {}, []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if key in APP_KEYS and sep:
            options[key] = value
        elif key in ALIASES and sep:
            overrides.append(f"{ALIASES[key]}={value}")
        elif key.lstrip("+~") in ("algo", "seed") and sep:
            raise UsvConfigError(
                f"{key}: {value!r} is chosen by usv-table4; use methods=[ddpg,a2c,astar] and"
                " seeds=[0,1,2,3,4] instead"
            )
        else:
            overrides.append(arg)
    preset = options.get("preset", "full")
    if preset not in PRESETS:
        raise UsvConfigError(f"preset: {preset!r} is not one of {', '.join(PRESETS)}")
    return options, overrides


def compose_config(overrides: Sequence[str]) -> Any:
    """``usv_rl.compose`` whose Hydra errors become one-line :class:`UsvConfigError`."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from usv_rl import compose
    from usv_rl.errors import check_overrides

    try:
        return compose(list(overrides))
    except (HydraException, OmegaConfBaseException):
        check_overrides(list(overrides))  # raises the one-line error
        raise


def method_overrides(method: str | None, preset: str, user: Sequence[str]) -> list[str]:
    """The composition of one method: experiment, preset, then the user's overrides."""
    chosen = PRESETS[preset]
    algo = [f"algo={method}"] if method in LEARNERS else []
    per_method = list(chosen.per_method.get(method, ())) if method else []
    return ["+experiment=table4", *algo, *chosen.common, *per_method, *user]


def validate_table4(cfg: Any) -> None:
    """Check methods, seeds and the map (reachable goal) before anything runs."""
    from usv_rl.maps import map_from_config

    options = cfg.table4
    if not options.methods:
        raise UsvConfigError("table4.methods: [] needs at least one of " + ", ".join(METHODS))
    for i, method in enumerate(options.methods):
        if method not in METHODS:
            raise UsvConfigError(
                f"table4.methods[{i}]: {method!r} is not one of {', '.join(METHODS)}"
            )
    if len(set(options.methods)) != len(options.methods):
        raise UsvConfigError(f"table4.methods: {list(options.methods)} lists a method twice")
    if not options.seeds or len(set(options.seeds)) != len(options.seeds):
        raise UsvConfigError(f"table4.seeds: {list(options.seeds)} must be distinct, at least one")
    if options.smooth < 1:
        raise UsvConfigError(f"table4.smooth: {options.smooth} must be >= 1")
    map_from_config(cfg.map)  # unreachable goal, bad file...: fails here, before any training


def plain(value: Any) -> Any:
    """JSON-ready builtins: numpy scalars and arrays unwrapped, tuples as lists, NaN as None."""
    if isinstance(value, Mapping):
        return {str(key): plain(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    if hasattr(value, "tolist"):  # numpy / torch scalars and arrays
        return plain(value.tolist())
    if isinstance(value, float) and math.isnan(value):
        return None
    return value


def _container(cfg: Any) -> Any:
    from omegaconf import OmegaConf

    return plain(OmegaConf.to_container(cfg, resolve=True))


def structured_config(saved: Mapping[str, Any]) -> Any:
    """A saved (resolved, plain) config merged onto the schema-checked composed one."""
    from omegaconf import OmegaConf

    from usv_rl import compose

    algo = (saved.get("algo") or {}).get("name", "ddpg")
    body = {key: value for key, value in saved.items() if key != "table4"}
    return OmegaConf.merge(compose([f"algo={algo}"]), body)


_SET_INFO: dict[str, tuple[dict[str, Any], dict[str, float | None]]] = {}


def set_info(cfg: Any) -> tuple[dict[str, Any], dict[str, float | None]]:
    """Per evaluation set of ``cfg``: its first map (a dict), and the shortest-path lower bound
    (m): the exact shortest length averaged over the set's episodes (cached per map config)."""
    from usv_rl.evaluation import evaluation_sets
    from usv_rl.planners import path_length, shortest_path

    key = json.dumps([_container(cfg.map), _container(cfg.budget)], sort_keys=True)
    if key in _SET_INFO:
        return _SET_INFO[key]
    clearance = float(cfg.map.clearance_cells)
    first_maps, bounds = {}, {}
    for name, (maps, _) in evaluation_sets(cfg).items():
        first_maps[name] = maps[0].to_dict()
        lengths: dict[int, float] = {}  # the training set repeats its pool's maps
        try:
            for m in maps:
                if id(m) not in lengths:
                    lengths[id(m)] = path_length(shortest_path(m, clearance)) * m.cell_size_m
        except UsvConfigError:
            bounds[name] = None
            continue
        bounds[name] = float(sum(lengths[id(m)] for m in maps) / len(maps))
    _SET_INFO[key] = (first_maps, bounds)
    return first_maps, bounds


def _figure_cfg(cfg: Any) -> Any:
    """``cfg`` without start jitter, on a fixed map: the Figure-4 rollouts."""
    from omegaconf import OmegaConf

    still = {"start_jitter_cells": 0.0, "start_heading_jitter_deg": 0.0}
    return OmegaConf.merge(cfg, {"env": still, "map": {"resample": "fixed"}})


def greedy_paths(cfg: Any, agent_state: Mapping[str, Any]) -> dict[str, list[list[float]]]:
    """The trained agent's greedy path (cells) on the first map of every evaluation set."""
    from usv_rl import make_env
    from usv_rl.algos import make_agent
    from usv_rl.evaluation import run_episodes
    from usv_rl.maps import map_from_dict

    first_maps = {name: map_from_dict(data) for name, data in set_info(cfg)[0].items()}
    some_map = list(first_maps.values())[:1]  # the agent's env needs no whole random pool
    agent = make_agent(cfg.algo, make_env(cfg, cfg.algo.num_envs, seed=cfg.seed, maps=some_map))
    agent.load_state_dict(agent_state)
    still = _figure_cfg(cfg)
    paths = {}
    for name, m in first_maps.items():
        env = make_env(still, batch_size=1, maps=[m], seed=cfg.seed)
        paths[name] = run_episodes(env, agent.greedy_policy)["trajectories"][0].tolist()
    return paths


def run_path(run: dict[str, Any], set_name: str) -> list[list[float]] | None:
    """A run's Figure-4 path on a set: stored, or rolled out from its checkpoint."""
    if set_name in run["paths"]:
        return run["paths"][set_name]
    checkpoint = run.get("checkpoint")
    if not checkpoint or not Path(checkpoint).is_file() or run.get("config") is None:
        return None
    from usv_rl.checkpoint import load_checkpoint

    agent_state = load_checkpoint(checkpoint)["agent"]
    run["paths"].update(greedy_paths(structured_config(run["config"]), agent_state))
    return run["paths"].get(set_name)


def _history(history: Mapping[str, Sequence[float]] | None) -> dict[str, list[float]]:
    history = history or {}
    return {key: list(history.get(key, [])) for key in ("episode_reward", "step_count")}


def make_run(
    method: str,
    seed: int,
    records: Mapping[str, Mapping[str, Any]],
    *,
    cfg: Any = None,
    history: Mapping[str, Sequence[float]] | None = None,
    paths: Mapping[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The per-run record (``table4_run.json``) the table and the figures are built from.

    ``records`` are eval.json's (set name -> record); ``cfg`` (the run's config, when known)
    gives the maps of Figure 4 and the shortest-path lower bounds.
    """
    history = _history(history)
    maps, bounds = set_info(cfg) if cfg is not None else ({}, {})
    run = {
        "method": method,
        "seed": int(seed),
        "train_set": next((name for name in records if name != HELD_OUT), next(iter(records))),
        "eval": {name: {**record, "map": name} for name, record in records.items()},
        "training": training_summary(history) if method in LEARNERS else {},
        "history": history,
        "paths": dict(paths or {}),
        "maps": maps,
        "lower_bound_m": bounds,
        "config": _container(cfg) if cfg is not None else None,
        **extra,
    }
    return plain(run)


def learner_run(cfg: Any) -> dict[str, Any]:
    """Train one learner seed in ``cfg.run_dir`` and build its run record."""
    from usv_rl.checkpoint import load_checkpoint
    from usv_rl.train import train

    out = train(cfg)
    state = load_checkpoint(Path(out["run_dir"]) / "checkpoint.pt")
    return make_run(
        cfg.algo.name,
        cfg.seed,
        out["eval"],
        cfg=cfg,
        history=out["history"],
        paths=greedy_paths(cfg, state["agent"]),
        run_id=out["run_id"],
    )


def astar_run(cfg: Any) -> dict[str, Any]:
    """Plan A* on every evaluation set's maps and sail it with the LOS follower."""
    from usv_rl.evaluation import evaluation_sets
    from usv_rl.maps import map_from_dict
    from usv_rl.plan import plan_and_sail

    clearance = cfg.table4.astar_clearance
    still = _figure_cfg(cfg)
    first_maps = set_info(cfg)[0]
    records, paths = {}, {}
    for name, (maps, set_cfg) in evaluation_sets(cfg).items():
        record, _, _ = plan_and_sail(set_cfg, planner="astar", clearance=clearance, maps=maps)
        records[name] = {**record, "algorithm": "astar"}
        one = [map_from_dict(first_maps[name])]
        _, per_boat, _ = plan_and_sail(still, planner="astar", clearance=clearance, maps=one)
        paths[name] = per_boat["trajectories"][0]
    return make_run("astar", cfg.seed, records, cfg=cfg, paths=paths)


def _identity(config: Any) -> Any:
    """What decides a run's result: its config less the table-4 bookkeeping (seeds list...)."""
    if not isinstance(config, Mapping):
        return config
    table4 = dict(config.get("table4") or {})
    for key in ("methods", "seeds", "smooth"):
        table4.pop(key, None)
    return {**config, "table4": table4}


def _reusable(run_dir: Path, cfg: Any) -> dict[str, Any] | None:
    """A finished run of this very config in ``run_dir``, if there is one."""
    path = run_dir / RUN_FILE
    if not path.is_file():
        return None
    try:
        run = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    return run if _identity(run.get("config")) == _identity(_container(cfg)) else None


def planned_runs(
    user: Sequence[str], preset: str, out_dir: Path
) -> tuple[Any, list[tuple[str, Any]]]:
    """The base config and one (method, config) per run, all composed and checked up front."""
    base = compose_config(method_overrides(None, preset, user))
    validate_table4(base)
    jobs = []
    for method in base.table4.methods:
        cfg = compose_config(method_overrides(method, preset, user))
        seeds = cfg.table4.seeds if method in LEARNERS else cfg.table4.seeds[:1]
        for seed in seeds:
            job = copy.deepcopy(cfg)
            job.seed = int(seed)
            job.run_dir = str((out_dir / method / f"seed{seed}").resolve())
            jobs.append((method, job))
    return base, jobs


def _log_results(logger: Any, table: Mapping[str, Any], files: Sequence[Path]) -> None:
    """Table files and figures as artifacts, each method's means as metrics."""
    metrics = {}
    for section, prefix in ((table, "table4"), (table.get("generalisation", {}), HELD_OUT)):
        for method, entry in section.items():
            if isinstance(entry, Mapping) and "algorithm" in entry:
                for key, value in entry.items():
                    if isinstance(value, Mapping) and value.get("mean") is not None:
                        metrics[f"{prefix}/{method}/{key}"] = value["mean"]
    logger.log_metrics(metrics)
    for path in files:
        logger.log_artifact(path)


def _default_out_dir(label: str) -> Path:
    return DEFAULT_OUT_ROOT / f"{label}{time.strftime('%Y-%m-%d_%H-%M-%S')}"


def finish(
    runs: Sequence[dict[str, Any]], out_dir: Path, smooth: int, logger: Any
) -> dict[str, Any]:
    """Aggregate, write tables and figures, log them, print the table."""
    table = aggregate(runs)
    files = write_tables(table, out_dir)
    files += write_figures(runs, out_dir, smooth)
    _log_results(logger, table, files)
    print(table_markdown(table))
    print(f"wrote {', '.join(str(path) for path in files)}")
    return table


def run_table4(
    overrides: Sequence[str] = (), preset: str = "full", out_dir: str | Path | None = None
) -> dict[str, Any]:
    """Run every method and seed, writing per-run files, the tables and the figures."""
    from usv_rl.evaluation import write_json
    from usv_rl.tracking import PARENT_RUN_ENV, make_logger

    out_dir = Path(out_dir) if out_dir else _default_out_dir("")
    base, jobs = planned_runs(overrides, preset, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tags = {"algorithm": "table4", "map": base.map.name or base.map.source, "preset": preset}
    runs: list[dict[str, Any]] = []
    previous_parent = os.environ.get(PARENT_RUN_ENV)
    with make_logger(base.logger, tags=tags) as logger:
        logger.log_hparams({"table4": _container(base.table4), "preset": preset})
        if logger.run_id:  # the trainings become child runs of this one
            os.environ[PARENT_RUN_ENV] = logger.run_id
        try:
            for method, cfg in jobs:
                run_dir = Path(cfg.run_dir)
                run = _reusable(run_dir, cfg)
                if run is None:
                    print(f"table4: {method} seed {cfg.seed} in {run_dir}", file=sys.stderr)
                    run = learner_run(cfg) if method in LEARNERS else astar_run(cfg)
                    write_json(run, run_dir / RUN_FILE)
                else:
                    print(f"table4: reusing {run_dir / RUN_FILE}", file=sys.stderr)
                runs.append(run)
                write_tables(aggregate(runs), out_dir)  # a partial table after every run
        except KeyboardInterrupt:
            print(f"interrupted: finished runs and their table are in {out_dir}", file=sys.stderr)
            raise SystemExit(130) from None
        finally:
            if previous_parent is None:
                os.environ.pop(PARENT_RUN_ENV, None)
            else:
                os.environ[PARENT_RUN_ENV] = previous_parent
        return finish(runs, out_dir, base.table4.smooth, logger)


# ----------------------------------------------------------------------------------------------
# from_sweep: table4 folders, Hydra multirun job folders, MLflow experiments
# ----------------------------------------------------------------------------------------------


def job_folder_run(job: Path) -> dict[str, Any]:
    """A run record from a ``usv-train`` job folder (config.yaml, eval.json, checkpoint.pt)."""
    from omegaconf import OmegaConf

    from usv_rl.checkpoint import CHECKPOINT_NAME, load_checkpoint

    cfg = structured_config(OmegaConf.to_container(OmegaConf.load(job / "config.yaml")))
    records = json.loads((job / "eval.json").read_text())
    checkpoint = job / CHECKPOINT_NAME
    state = load_checkpoint(checkpoint) if checkpoint.is_file() else {}
    return make_run(
        cfg.algo.name,
        cfg.seed,
        records,
        cfg=cfg,
        history=state.get("history"),
        checkpoint=str(checkpoint) if state else None,
    )


def dir_runs(root: Path) -> list[dict[str, Any]]:
    """Every run under ``root``: ``table4_run.json`` files, and job folders without one."""
    run_files = sorted(root.rglob(RUN_FILE))
    runs = [json.loads(path.read_text()) for path in run_files]
    covered = {path.parent for path in run_files}
    for eval_path in sorted(root.rglob("eval.json")):
        job = eval_path.parent
        if job not in covered and (job / "config.yaml").is_file():
            runs.append(job_folder_run(job))
    if not runs:
        raise UsvConfigError(
            f"from_sweep: no runs in {str(root)!r} (looked for {RUN_FILE}, and eval.json beside"
            " config.yaml)"
        )
    return runs


def _eval_records(metrics: Mapping[str, float], algorithm: str) -> dict[str, dict[str, Any]]:
    """eval.json records from MLflow metrics ``eval/<set>/<key>``."""
    records: dict[str, dict[str, Any]] = {}
    for key, value in metrics.items():
        parts = key.split("/")
        if len(parts) >= 3 and parts[0] == "eval":
            set_name = "/".join(parts[1:-1])
            records.setdefault(set_name, {"algorithm": algorithm, "map": set_name})
            records[set_name][parts[-1]] = value
    return records


def _run_checkpoint(client: Any, mlrun: Any) -> dict[str, Any]:
    """The run's checkpoint: the file its tag names, else its ``checkpoint.pt`` artifact."""
    import tempfile

    from mlflow.exceptions import MlflowException

    from usv_rl.checkpoint import CHECKPOINT_NAME, CHECKPOINT_TAG, load_checkpoint

    path = mlrun.data.tags.get(CHECKPOINT_TAG)
    if not path or not Path(path).is_file():
        try:
            folder = tempfile.mkdtemp(prefix="usv-table4-")
            path = client.download_artifacts(mlrun.info.run_id, CHECKPOINT_NAME, folder)
        except (MlflowException, OSError):
            return {}
    state = load_checkpoint(path)
    return {**state, "path": str(path)}


def mlflow_runs(name: str, cfg_logger: Any) -> list[dict[str, Any]]:
    """Run records of the finished runs of MLflow experiment ``name`` that carry an
    ``algorithm`` tag and ``eval/<set>/<key>`` metrics; history and config from checkpoints."""
    from usv_rl.tracking import resolve_tracking_uri

    uri = resolve_tracking_uri(cfg_logger)
    missing = f"from_sweep: {name!r} is neither a folder nor an MLflow experiment in {uri}"
    if uri.startswith("sqlite:///") and not Path(uri.removeprefix("sqlite:///")).is_file():
        raise UsvConfigError(missing)
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    experiment = client.get_experiment_by_name(name)
    if experiment is None:
        raise UsvConfigError(missing)
    found, token = [], None
    while True:
        page = client.search_runs(
            [experiment.experiment_id],
            filter_string="attributes.status = 'FINISHED'",
            page_token=token,
        )
        found.extend(page)
        token = page.token
        if not token:
            break
    runs = []
    for mlrun in found:
        algorithm = mlrun.data.tags.get("algorithm")
        records = _eval_records(mlrun.data.metrics, algorithm or "")
        if algorithm in (None, "table4") or not records:
            continue
        state = _run_checkpoint(client, mlrun)
        config = state.get("config")
        runs.append(
            make_run(
                algorithm,
                int(mlrun.data.tags.get("seed", 0)),
                records,
                cfg=structured_config(config) if config else None,
                history=state.get("history"),
                checkpoint=state.get("path"),
                run_id=mlrun.info.run_id,
            )
        )
    if not runs:
        raise UsvConfigError(
            f"from_sweep: MLflow experiment {name!r} has no finished runs with eval metrics"
        )
    return runs


def table4_from_sweep(
    source: str, overrides: Sequence[str] = (), out_dir: str | Path | None = None
) -> dict[str, Any]:
    """Aggregate a folder (a table4 out_dir, a Hydra multirun) or an MLflow experiment."""
    from usv_rl.tracking import make_logger

    root = Path(source)
    if root.is_file():
        raise UsvConfigError(f"from_sweep: {source!r} is a file, not a folder or an experiment")
    runs = dir_runs(root) if root.is_dir() else None
    cfg = compose_config(method_overrides(None, "full", overrides))
    if runs is not None:
        out_dir = Path(out_dir) if out_dir else root
    else:
        runs = mlflow_runs(source, cfg.logger)
        out_dir = Path(out_dir) if out_dir else _default_out_dir(f"{source}-")
    with make_logger(cfg.logger, tags={"algorithm": "table4", "from_sweep": source}) as logger:
        return finish(runs, out_dir, cfg.table4.smooth, logger)


@run_cli
def cli(argv: Sequence[str] | None = None) -> None:
    """Console script ``usv-table4``."""
    options, overrides = parse_args(sys.argv[1:] if argv is None else argv)
    if "from_sweep" in options:
        table4_from_sweep(options["from_sweep"], overrides, options.get("out_dir"))
    else:
        run_table4(overrides, options.get("preset", "full"), options.get("out_dir"))


if __name__ == "__main__":
    cli()
