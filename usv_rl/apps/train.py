"""``usv-train``: train a learner on a map, tracked in MLflow.

usv-train                                   # the paper's DDPG on the paper map
usv-train algo=a2c map=random               # config-only variants
usv-train -m seed=0,1,2 algo.actor_lr=1e-3,3e-4 hydra/launcher=joblib
usv-train resume=outputs/runs/<dir>/checkpoint.pt   # or resume=<mlflow run id>
"""

from __future__ import annotations

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from usv_rl.config import hydra_app, resume_config
from usv_rl.training import summary, train


@hydra_app("config")
def cli(cfg: DictConfig) -> None:
    """Train in Hydra's run folder (a resume: with the checkpoint's config), then print where
    the run went and how it did."""
    hydra_cfg = HydraConfig.get()
    overrides = list(hydra_cfg.overrides.task)
    if cfg.resume:
        cfg, overrides = resume_config(cfg, overrides)
    result = train(cfg, hydra_cfg.runtime.output_dir, overrides)
    print(summary(result, cfg.logger))


if __name__ == "__main__":
    cli()
