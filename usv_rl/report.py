"""Table 4 of the paper as a report: per-run records in, tables and Figures 4-6 out.

A *run record* is what one method's seed left (``table4_run.json``; built by
:mod:`usv_rl.runs`): its eval.json records per evaluation set, its training history, its
Figure-4 paths, the maps and the exact shortest-path bounds of its sets. :func:`aggregate` turns
the records into ``table4.json``; :func:`write_tables` and :func:`write_figures` write the rest.

Statistics: mean and Student-t 95% half-width over runs (seeds); ``ci95`` is null for one run,
which is always the case for A* (deterministic, run once). A success is an episode that reached
the goal with no collision (``reach_rate`` counts arrivals after a collision too). Greedy path
length, path ratio (over each map's exact bound) and turns are means over successful episodes
only (as in eval.json), so ``n`` counts the runs with at least one success. Every method's row
also carries its held-out success rate and path ratio (``held_out_*``).
The paper reports reward and steps of training for the learners; for A*, which has no training,
its numbers are set beside our greedy reward and steps.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping, Sequence
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import EVAL_KEYS, HELD_OUT, IMAZU_PREFIX, SHIELDED
from usv_rl.jsonfile import write_json
from usv_rl.maps import map_from_dict
from usv_rl.plots import (
    flows_of,
    plot_curves,
    plot_encounter,
    plot_path_grid,
    plot_paths,
    save_png,
)


class Method(StrEnum):
    """The methods Table 4 can compare."""

    ddpg = "ddpg"
    a2c = "a2c"  # the paper's Actor-Critic
    td3 = "td3"
    sac = "sac"
    ppo = "ppo"
    astar = "astar"  # planned, then sailed by the LOS follower
    astar_vo = "astar_vo"  # ... with velocity-obstacle avoidance of target ships on top


LEARNERS = (Method.ddpg, Method.a2c, Method.td3, Method.sac, Method.ppo)
METHODS = tuple(Method)
PAPER_METHODS = (Method.ddpg, Method.a2c, Method.astar)  # the paper's Table 4: the default
LABELS = {
    "ddpg": "DDPG",
    "a2c": "A2C (Actor-Critic)",
    "td3": "TD3",
    "sac": "SAC",
    "ppo": "PPO",
    "astar": "A*",
    "astar_vo": "A* + velocity obstacles",
}
PAPER_LABELS = {"ddpg": "DDPG, paper", "a2c": "Actor-Critic, paper", "astar": "A-star, paper"}
TABLE_NAMES = ("table4.md", "table4.csv", "table4.json")

# The numeric metrics of eval.json, and the two training columns of the paper's Table 4.
STRING_KEYS = ("algorithm", "map")
TRAIN_KEYS = ("train_avg_reward", "train_avg_steps")
# Table columns (key, header); every key is a metric of table4.json holding mean / ci95 / n.
COLUMNS = (
    ("train_avg_reward", "avg reward (train)"),
    ("train_avg_steps", "avg steps (train)"),
    ("success_rate", "success (no collision)"),
    ("reach_rate", "reached"),
    ("avg_reward", "reward (greedy)"),
    ("avg_steps", "steps (greedy)"),
    ("path_length_m", "path length (m)"),
    ("path_ratio", "path / bound"),
    ("turns", "turns"),
    ("collisions", "collisions"),
    ("held_out_success_rate", "held-out success"),
    ("held_out_path_ratio", "held-out path / bound"),
)
HELD_OUT_KEYS = {"held_out_success_rate": "success_rate", "held_out_path_ratio": "path_ratio"}
# The Imazu section's columns (traffic metrics: usv_rl.evaluation.traffic_scores, docs/colreg.md)
IMAZU_COLUMNS = (
    ("success_rate", "success (no collision)"),
    ("vessel_collision_rate", "vessel collisions"),
    ("min_separation_cells", "closest approach (cells)"),
    ("domain_steps", "steps in ship domain"),
    ("colreg_apparent", "give-way: apparent"),
    ("colreg_early", "early"),
    ("colreg_starboard", "to starboard"),
    ("colreg_astern", "astern"),
    ("colreg_stand_on", "stand-on kept"),
    ("path_ratio", "path / bound"),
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


# ----------------------------------------------------------------------------------------------
# Statistics
# ----------------------------------------------------------------------------------------------


def mean_ci95(values: Sequence[float | None]) -> dict[str, float | int | None]:
    """Mean, Student-t 95% half-width and count of the non-null values (ci95 None below 2)."""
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


def train_set_label(runs: Sequence[Mapping[str, Any]]) -> str:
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
    table["lower_bound"] = {"map": train_set_label(ordered), "shortest_path_length_m": bound}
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
        for method in held:  # beside the training-map columns
            for key, held_key in HELD_OUT_KEYS.items():
                table[method][key] = generalisation[method][held_key]
    shielded = {m: group for m, group in groups.items() if SHIELDED in group[0]["eval"]}
    if shielded:  # budget.eval_shield_steps: the same held-out maps with the safety shield
        table["generalisation_shielded"] = {
            **{m: summarize_method(g, SHIELDED, training=False) for m, g in shielded.items()},
            "lower_bound": {
                "map": SHIELDED,
                "shortest_path_length_m": _lower_bound(ordered, SHIELDED),
            },
        }
    imazu_sets = sorted({name for run in ordered for name in run["eval"] if is_imazu(name)})
    if imazu_sets:
        table["imazu"] = {
            name: {
                method: summarize_method(group, name, training=False)
                for method, group in groups.items()
                if any(name in run["eval"] for run in group)
            }
            for name in imazu_sets
        }
        table["imazu_summary"] = imazu_summary(groups)
    table["notes"] = {"statistics": CI_NOTE, "methods": list(groups)}
    return table


def is_imazu(set_name: str) -> bool:
    """Whether an evaluation set is an Imazu case."""
    return set_name.startswith(IMAZU_PREFIX)


def imazu_summary(groups: Mapping[str, Sequence[Mapping[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Per method, each Imazu column as mean / ci95 / n over runs of each run's mean over the
    cases it has a value for (``n``: the runs with a value; ``cases``: the cases sailed)."""
    summary = {}
    for method, group in groups.items():
        cases = sorted({name for run in group for name in run["eval"] if is_imazu(name)})
        if not cases:
            continue
        entry: dict[str, Any] = {"algorithm": method, "cases": len(cases)}
        for key, _ in IMAZU_COLUMNS:
            per_run = []
            for run in group:
                values = [run["eval"][name].get(key) for name in cases if name in run["eval"]]
                per_run.append(mean_ci95(values)["mean"])  # over the cases with a value
            entry[key] = mean_ci95(per_run)
        summary[method] = entry
    return summary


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
        main = paper is not None  # the held-out section has no training or held-out columns
        columns = [c for c in COLUMNS if main or c[0] not in (*TRAIN_KEYS, *HELD_OUT_KEYS)]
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
    if "generalisation_shielded" in table:
        lines += [
            "",
            "## The same held-out maps, sailed with the safety shield (budget.eval_shield_steps)",
            "",
            *render(table["generalisation_shielded"], None),
        ]
    if "imazu" in table:
        lines += ["", *imazu_markdown(table)]
    return "\n".join(lines) + "\n"


def imazu_markdown(table: Mapping[str, Any]) -> list[str]:
    """The Imazu section: all cases per method, then every case."""
    header = "| " + " | ".join(title for _, title in IMAZU_COLUMNS) + " |"
    rule = "|---" * (len(IMAZU_COLUMNS) + 2) + "|"
    lines = [
        "## Traffic: the 22 Imazu cases (open water, target ships on collision courses)",
        "",
        "Per method, mean and 95% half-width over runs of each run's mean over the cases; the"
        " COLREG scores are pass rates over the encounters each applies to (docs/colreg.md).",
        "",
        "| method | cases " + header,
        rule,
    ]
    for method, entry in table["imazu_summary"].items():
        cells = [_cell(entry.get(key)) for key, _ in IMAZU_COLUMNS]
        lines.append(
            f"| {LABELS.get(method, method)} | {entry['cases']} | " + " | ".join(cells) + " |"
        )
    lines += ["", "| case | method | runs " + header, rule + "---|"]
    for name, entries in table["imazu"].items():
        for method, entry in entries.items():
            cells = [_cell(entry.get(key)) for key, _ in IMAZU_COLUMNS]
            label = LABELS.get(method, method)
            lines.append(f"| {name} | {label} | {entry['runs']} | " + " | ".join(cells) + " |")
    return lines


def table_rows(table: Mapping[str, Any]) -> list[dict[str, Any]]:
    """table4.csv rows: section, source, method, runs, then ``<metric>_mean`` / ``_ci95`` of
    every column (the Imazu columns too, where the table has them)."""
    keys = [key for key, _ in COLUMNS]
    if "imazu" in table:
        keys += [key for key, _ in IMAZU_COLUMNS if key not in keys]
    sections = [(name, source, method, runs, metrics)
                for name, section, paper in (("train_map", table, table["paper"]),
                                             (HELD_OUT, table.get("generalisation"), None),
                                             (SHIELDED, table.get("generalisation_shielded"), None))
                if section is not None
                for source, method, runs, metrics in _section_rows(section, paper)]  # fmt: skip
    for name, entries in table.get("imazu", {}).items():
        sections += [(name, "ours", m, e["runs"], e) for m, e in entries.items()]
    rows = []
    for name, source, method, runs, metrics in sections:
        row: dict[str, Any] = {"section": name, "source": source, "method": method, "runs": runs}
        for key in keys:
            value = metrics.get(key)
            if isinstance(value, Mapping):
                row[f"{key}_mean"], row[f"{key}_ci95"] = value["mean"], value["ci95"]
            else:
                row[f"{key}_mean"], row[f"{key}_ci95"] = value, None
        rows.append(row)
    return rows


def write_tables(table: Mapping[str, Any], out_dir: str | Path) -> list[Path]:
    """Write table4.md, table4.csv and table4.json into ``out_dir``."""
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
    """The run whose greedy path Figure 4 shows: the lowest seed with a success."""
    having = [run for run in group if set_name in run["eval"]]
    for run in having:
        if (run["eval"][set_name].get("success_rate") or 0) > 0:
            return run
    return having[0] if having else None


def write_figures(runs: Sequence[dict[str, Any]], out_dir: str | Path, smooth: int) -> list[Path]:
    """Figure 4 (paths on the training map, on the first held-out map and, as a grid, on each
    map of every set of several maps), 5 (reward per training episode) and 6 (cumulative env
    steps), as PNGs in ``out_dir``. Figure 4 shows the paths the runs carry (``run["paths"]``,
    ``run["grid_paths"]``)."""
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
            path = run["paths"].get(set_name)
            the_map = the_map or run["maps"][set_name]
            if path is not None and run["maps"][set_name] == the_map:
                paths[method] = np.asarray(path)
        if the_map is not None:
            m = map_from_dict(the_map, where=f"{set_name} map")
            fig = plot_paths(
                m,
                paths,
                title=f"Figure 4: paths on {m.name or set_name}",
                flows=flows_of((first.get("config") or {}).get("env")),
            )
            written.append(save_png(fig, out_dir / file_name))
    written += grid_figures(groups, first, out_dir)
    written += imazu_figures(groups, first, out_dir)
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


def grid_figures(
    groups: Mapping[str, Sequence[dict[str, Any]]], first: Mapping[str, Any], out_dir: Path
) -> list[Path]:
    """Figure 4 on every map of each set of several maps (``figure4_paths_<set>_maps.png``):
    one panel a map, each method's path from its Figure-4 run."""
    written = []
    for set_name, map_dicts in (first.get("grid_maps") or {}).items():
        per_map: list[dict[str, np.ndarray]] = [{} for _ in map_dicts]
        for method, group in groups.items():
            run = _figure_run(group, set_name)
            grid = (run or {}).get("grid_paths", {}).get(set_name)
            if grid is None or run.get("grid_maps", {}).get(set_name) != map_dicts:
                continue
            for drawn, path in zip(per_map, grid, strict=True):
                drawn[method] = np.asarray(path)
        if not any(per_map):
            continue
        maps = [map_from_dict(d, where=f"{set_name} map {i}") for i, d in enumerate(map_dicts)]
        fig = plot_path_grid(
            maps,
            per_map,
            [f"map {i}" for i in range(len(maps))],
            suptitle=f"Figure 4 on the {set_name.replace('_', '-')} maps",
            flows=flows_of((first.get("config") or {}).get("env")),
            max_panels=len(maps),
        )
        written.append(save_png(fig, out_dir / f"figure4_paths_{set_name}_maps.png"))
    return written


def imazu_figures(
    groups: Mapping[str, Sequence[dict[str, Any]]], first: Mapping[str, Any], out_dir: Path
) -> list[Path]:
    """One picture per Imazu case (``imazu/imazu_NN.png``): every method's own track (its
    Figure-4 run), the target ships' tracks and each closest approach marked."""
    written = []
    for set_name in sorted(name for name in first["eval"] if is_imazu(name)):
        tracks, the_map = {}, None
        for method, group in groups.items():
            run = _figure_run(group, set_name)
            ships = (run or {}).get("ship_tracks", {}).get(set_name)
            if run is None or ships is None or set_name not in run["paths"]:
                continue
            the_map = the_map or run["maps"][set_name]
            tracks[LABELS.get(method, method)] = (
                np.asarray(run["paths"][set_name]),
                np.asarray(ships["position"]),
                np.asarray(ships["mask"], dtype=bool),
            )
        if tracks:
            m = map_from_dict(the_map, where=f"{set_name} map")
            fig = plot_encounter(m, tracks, title=f"Imazu case {int(set_name[-2:])}")
            written.append(save_png(fig, out_dir / "imazu" / f"{set_name}.png"))
    return written


# ----------------------------------------------------------------------------------------------


def table_metrics(table: Mapping[str, Any]) -> dict[str, float]:
    """Each method's means as flat metrics: ``table4/<method>/<key>``, ``held_out/...`` and
    (with the shield) ``held_out_shielded/...``."""
    metrics = {}
    sections = (
        (table, "table4"),
        (table.get("generalisation", {}), HELD_OUT),
        (table.get("generalisation_shielded", {}), SHIELDED),
    )
    for section, prefix in sections:
        for method, entry in section.items():
            if isinstance(entry, Mapping) and "algorithm" in entry:
                for key, value in entry.items():
                    if key in HELD_OUT_KEYS:  # the held_out section has them
                        continue
                    if isinstance(value, Mapping) and value.get("mean") is not None:
                        metrics[f"{prefix}/{method}/{key}"] = value["mean"]
    for method, entry in table.get("imazu_summary", {}).items():
        for key, _ in IMAZU_COLUMNS:
            if entry[key]["mean"] is not None:
                metrics[f"imazu/{method}/{key}"] = entry[key]["mean"]
    return metrics
