"""``usv-evaluate``: greedy evaluation of a checkpoint on any map, writing ``eval.json`` records.

    usv-evaluate checkpoint=outputs/runs/<dir>/checkpoint.pt map=cluttered episodes=20 out=e.json

``checkpoint=``, ``episodes=`` and ``out=`` belong to this command; every other argument is a
Hydra override applied on top of the overrides the checkpoint was trained with.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from usv_rl.errors import UsvConfigError, run_cli, split_app_args

APP_KEYS = ("checkpoint", "episodes", "out")


def parse_args(argv: list[str]) -> tuple[dict[str, str], list[str]]:
    """Split ``key=value`` arguments into this app's options and Hydra overrides."""
    options, overrides = split_app_args(argv, APP_KEYS)
    if "checkpoint" not in options:
        raise UsvConfigError(
            "checkpoint: required, e.g. checkpoint=outputs/runs/<dir>/checkpoint.pt"
        )
    return options, overrides


def merged_overrides(trained: list[str], given: list[str]) -> list[str]:
    """The training overrides, minus those whose key the user overrides again, then the user's."""
    given_keys = {arg.split("=", 1)[0].lstrip("+~") for arg in given}
    kept = [arg for arg in trained if arg.split("=", 1)[0].lstrip("+~") not in given_keys]
    return kept + list(given)


def evaluate_checkpoint(
    checkpoint: str | Path, overrides: list[str] = (), episodes: int = 20, out: str | None = None
) -> dict[str, Any]:
    """Load a checkpoint, run ``episodes`` greedy episodes per evaluation set, write the JSON."""
    from usv_rl import compose, make_env
    from usv_rl.algos import make_agent
    from usv_rl.checkpoint import load_checkpoint
    from usv_rl.evaluation import evaluate_agent_sets, write_json

    state = load_checkpoint(checkpoint)
    cfg = compose(merged_overrides(list(state.get("overrides", [])), list(overrides)))
    cfg = OmegaConf.merge(
        cfg,
        {
            "budget": {"eval_episodes": episodes, "eval_maps": episodes},
            "logger": {"backend": "none"},
        },
    )
    env = make_env(cfg, batch_size=cfg.algo.num_envs)
    agent = make_agent(cfg.algo, env)
    agent.load_state_dict(state["agent"])
    out_path = Path(out) if out else Path(checkpoint).with_name("eval_checkpoint.json")
    records = evaluate_agent_sets(cfg, agent, out_path.parent)
    write_json(records, out_path)
    print(f"wrote {out_path}")
    for name, record in records.items():
        print(f"{name}: success {record['success_rate']:.2f}, path {record['path_length_m']} m")
    return records


@run_cli
def cli(argv: list[str] | None = None) -> None:
    """Console script ``usv-evaluate``."""
    options, overrides = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        episodes = int(options.get("episodes", 20))
    except ValueError:
        raise UsvConfigError(f"episodes: {options['episodes']!r} is not an integer") from None
    if episodes < 1:
        raise UsvConfigError(f"episodes: {episodes} must be at least 1")
    evaluate_checkpoint(options["checkpoint"], overrides, episodes, options.get("out"))


if __name__ == "__main__":
    cli()
