"""``usv-evaluate``: the greedy evaluation of a checkpoint on any map, as eval.json records.

    usv-evaluate checkpoint=outputs/runs/<dir>/checkpoint.pt map=cluttered episodes=20 out=e.json

The agent runs with the config it was trained with (saved in the checkpoint); every override
given here (``map=``, ``env.max_steps=``, ...) is applied on top of it, but for ``algo``: the
checkpoint's agent is what is evaluated: the policy of its best greedy check, as in training's
own final evaluation (``budget.keep_best=false``: its last policy).
"""

from __future__ import annotations

from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from usv_rl.algos import make_agent, restore_evaluated_policy
from usv_rl.checkpoint import load_checkpoint
from usv_rl.config import hydra_app, with_overrides
from usv_rl.env import make_env
from usv_rl.errors import UsvConfigError
from usv_rl.evaluation import evaluate_agent_sets
from usv_rl.jsonfile import write_json
from usv_rl.training import record_line


@hydra_app("evaluate")
def cli(cfg: DictConfig) -> None:
    """Load the checkpoint, run ``episodes`` greedy episodes per evaluation set, write JSON."""
    overrides = list(HydraConfig.get().overrides.task)
    for arg in overrides:
        key = arg.split("=", 1)[0].lstrip("+~")
        if key.split(".")[0] == "algo":
            raise UsvConfigError(f"{key}: the checkpoint's own agent is evaluated; drop {arg!r}")
    out = Path(cfg.out) if cfg.out else Path(cfg.checkpoint).with_name("eval_checkpoint.json")
    if out.is_dir():
        raise UsvConfigError(f"out: {str(out)!r} is a folder; give a file, e.g. {out / 'e.json'}")
    state = load_checkpoint(cfg.checkpoint)
    trained = with_overrides(state["config"], overrides, "evaluate")
    counts = {"eval_episodes": cfg.episodes, "eval_maps": cfg.episodes}
    trained = OmegaConf.merge(trained, {"budget": counts, "logger": {"backend": "none"}})
    agent = make_agent(trained.algo, make_env(trained, batch_size=trained.algo.num_envs))
    policy_frames = restore_evaluated_policy(agent, state, cfg.checkpoint, trained.budget.keep_best)
    records = evaluate_agent_sets(trained, agent, out.parent)
    for record in records.values():
        record["policy_at_frames"] = policy_frames
    write_json(records, out)
    print(f"wrote {out}")
    for name, record in records.items():
        print(f"{name}: {record_line(record)}, collisions {record['collisions']:.2f}")


if __name__ == "__main__":
    cli()
