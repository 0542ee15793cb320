"""The result of a tuning sweep (``usv-train -m +experiment=tune_<learner>``), best first.

    python benchmarks/bench_tuning.py outputs/multirun/<sweep folder> [--out FILE]

Reads every job folder of the sweep (config.yaml, eval.json, checkpoint.pt) and the swept keys
from the sweep's multirun.yaml; ranks the configurations by collision-free success on the
training map, then held-out success, then path ratio (lower first). Prints a table and writes
JSON (default: outputs/benchmarks/tuning_<algo>.json).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch
import yaml


def swept_keys(sweep: Path) -> list[str]:
    """The keys the sweep varied (hydra.sweeper.params and the -m command line)."""
    hydra = yaml.safe_load((sweep / "multirun.yaml").read_text())["hydra"]
    keys = list((hydra.get("sweeper") or {}).get("params") or {})
    for arg in hydra["overrides"]["task"]:
        key, _, value = arg.partition("=")
        key = key.lstrip("+")
        swept = "," in value and not value.startswith(("[", "{"))  # a list value is not a sweep
        if swept and key not in keys:
            keys.append(key)
    return keys


def value_at(config: dict, dotted: str):
    node = config
    for part in dotted.split("."):
        node = node[part]
    return node


def job_row(job: Path, keys: list[str]) -> dict:
    config = yaml.safe_load((job / "config.yaml").read_text())
    records = json.loads((job / "eval.json").read_text())
    train_set = next(name for name in records if name != "held_out")
    record, held = records[train_set], records.get("held_out", {})
    counters = torch.load(job / "checkpoint.pt", weights_only=False)["counters"]
    return {
        "job": job.name,
        "algo": config["algo"]["name"],
        "seed": config["seed"],
        **{key: value_at(config, key) for key in keys},
        "success_rate": record["success_rate"],
        "reach_rate": record["reach_rate"],
        "path_ratio": record["path_ratio"],
        "turns": record["turns"],
        "collisions": record["collisions"],
        "held_out_success_rate": held.get("success_rate"),
        "held_out_path_ratio": held.get("path_ratio"),
        "frames": counters["frames"],
        "solved_at_frames": counters.get("solved_at_frames"),
        "train_s": round(counters.get("train_s", 0.0), 1),
    }


def rank(row: dict) -> tuple:
    ratio = row["path_ratio"] if row["path_ratio"] is not None else float("inf")
    return (-row["success_rate"], -(row["held_out_success_rate"] or 0.0), ratio)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweep", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    keys = swept_keys(args.sweep)
    jobs = sorted(p.parent for p in args.sweep.glob("*/eval.json"))
    rows = sorted((job_row(job, keys) for job in jobs), key=rank)
    if not rows:
        raise SystemExit(f"error: sweep: no finished jobs (eval.json) in {str(args.sweep)!r}")

    def cell(value) -> str:
        if value is None:
            return "-"
        return f"{value:.3g}" if isinstance(value, float) else str(value)

    columns = ["job", *keys, "success_rate", "reach_rate", "path_ratio", "turns", "collisions"]
    columns += ["held_out_success_rate", "held_out_path_ratio", "frames", "train_s"]
    print(f"tuning sweep {args.sweep} ({rows[0]['algo']}, seed {rows[0]['seed']}), best first")
    print(" | ".join(columns))
    for row in rows:
        print(" | ".join(cell(row[c]) for c in columns))
    out = args.out or Path("outputs/benchmarks") / f"tuning_{rows[0]['algo']}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"sweep": str(args.sweep), "keys": keys, "rows": rows}, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
