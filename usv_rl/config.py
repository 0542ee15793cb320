"""The config: each app's schema, composition from ``conf/``, and the apps' one error rule.

The group schemas live beside the code they configure (``map_config.MapConfig``,
``env.EnvConfig``, ``algos.ddpg.DDPGConfig``, ...) and hold every default; a YAML option in
``conf/<group>/`` states only what makes it that option. This module adds the top-level schema of
each app, registers them all in Hydra's ConfigStore, and composes. :func:`hydra_app` makes a task
function a console script whose user errors, composition errors included, print one line and exit
with status 2.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import logging
import os
import secrets
import shutil
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import hydra
import yaml
from hydra.core.config_store import ConfigStore
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from hydra.initialize import get_gh_backup, restore_gh_from_backup
from omegaconf import MISSING, DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from usv_rl.algos import ALGORITHMS
from usv_rl.budget import BudgetConfig
from usv_rl.checkpoint import LOCK_NAME, RunLock, load_checkpoint
from usv_rl.devices import resolve_device
from usv_rl.env import Dynamics, EnvConfig
from usv_rl.errors import UsvConfigError
from usv_rl.fields import as_schema, check_fields, ranged, user_error
from usv_rl.map_config import MapConfig, MapSource
from usv_rl.planners.sailing import PlannerConfig
from usv_rl.report import PAPER_METHODS, Method
from usv_rl.rewards import RewardConfig
from usv_rl.saved_config import read_saved_config
from usv_rl.tracking import LoggerConfig, find_checkpoint
from usv_rl.traffic import TrafficConfig

CONF_DIR = Path(__file__).resolve().parent / "conf"  # a link to the checkout's conf/
# what a resume may change: how long, how logged, and where and how it runs
RESUME_SAFE = ("budget", "logger", "device", "algo.collector_workers", "algo.compile", "algo.amp")


@dataclass
class Config:
    """What ``usv-train`` composes (``conf/config.yaml``); every app starts from it."""

    map: MapConfig = MISSING
    env: EnvConfig = MISSING
    reward: RewardConfig = MISSING
    logger: LoggerConfig = MISSING
    algo: Any = MISSING  # DDPGConfig, A2CConfig, ...: the algo option's own schema
    budget: BudgetConfig = MISSING
    traffic: TrafficConfig = MISSING  # target ships: none, imazu, random
    seed: int = ranged(0, ge=0, le=2**32 - 1)
    device: str = "cpu"  # cpu, cuda, cuda:N or mps: env, collector, replay and networks
    resume: str | None = None  # checkpoint file, run folder or MLflow run id to continue

    def __post_init__(self) -> None:
        check_fields(self, "")
        resolve_device(self.device)
        # a schema built on its own (Table4Config()) has no groups yet: MISSING, a string
        pool = getattr(self.map, "source", None) == MapSource.random
        seed = getattr(self.budget, "check_map_seed", None)
        if pool and getattr(self.budget, "check_maps", 0) and seed == self.map.seed:
            raise UsvConfigError(
                f"budget.check_map_seed: {seed} is map.seed; the validation maps that"
                " pick the policy must not be the maps it trains on"
            )
        dynamics = getattr(self.env, "dynamics", Dynamics.kinematic)
        for name in ("eval_shield_steps", "check_shield_steps"):
            shield = getattr(self.budget, name, 0)
            if shield and dynamics != Dynamics.kinematic:
                raise UsvConfigError(
                    f"budget.{name}: {shield} needs env.dynamics=kinematic (the shield's"
                    f" lookahead moves by the paper's step), got {Dynamics(dynamics).value}"
                )


@dataclass
class EvaluateConfig(Config):
    """``usv-evaluate`` (``conf/evaluate.yaml``): a checkpoint scored on any map."""

    checkpoint: str = MISSING  # checkpoint file written by usv-train
    episodes: int = ranged(20, ge=1)  # greedy episodes on the map, and held-out maps
    out: str | None = None  # eval.json path; None: eval_checkpoint.json beside the checkpoint


@dataclass
class PlanConfig(Config):
    """``usv-plan`` (``conf/plan.yaml``): plan, sail and score a reference planner."""

    planner: PlannerConfig = MISSING
    episodes: int = ranged(1, ge=1)  # random maps to plan on (map=random only)
    out: str | None = None  # JSON record; None: outputs/plan/<map>_<planner>.json
    picture: str | None = None  # PNG; None: beside the JSON record


@dataclass
class Table4Config(Config):
    """``usv-table4`` (``conf/table4.yaml``): which methods and seeds Table 4 compares."""

    planner: PlannerConfig = MISSING
    methods: list[Method] = field(default_factory=lambda: list(PAPER_METHODS))
    # added to methods when there are target ships (traffic, or budget.eval_imazu_cases)
    traffic_methods: list[Method] = field(default_factory=lambda: [Method.astar_vo])
    seeds: list[int] = ranged(factory=lambda: [0, 1, 2, 3, 4], ge=0, le=2**32 - 1)
    smooth: int = ranged(25, ge=1)  # moving-average window (episodes) of Figure 5's curves
    # runs at once, each in its own process with budget.threads torch threads (2 cores here: 2
    # one-thread jobs nearly double the throughput, two-thread ones wait on each other)
    workers: int = ranged(2, ge=1)
    algo_options: dict[Method, str] = field(default_factory=dict)  # method -> algo option
    out_dir: str = "outputs/table4/${now:%Y-%m-%d_%H-%M-%S}_${usv_rl.suffix:}"  # = hydra.run.dir
    from_sweep: str | None = None  # aggregate a folder or MLflow experiment instead of running

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.methods or len(set(self.methods)) != len(self.methods):
            methods = [str(m) for m in self.methods]
            raise UsvConfigError(f"methods: {methods} must be distinct, at least one")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds):
            raise UsvConfigError(f"seeds: {list(self.seeds)} must be distinct, at least one")


SCHEMAS = {
    "config_schema": Config,
    "evaluate_schema": EvaluateConfig,
    "plan_schema": PlanConfig,
    "table4_schema": Table4Config,
}
# The algo node is typed by its option (the top-level schemas type every other group's node).
ALGO_SCHEMAS = {f"{name}_schema": schema for name, (schema, _) in ALGORITHMS.items()}


def register_configs() -> None:
    """Register every schema in Hydra's ConfigStore, and the ``usv_rl.suffix`` resolver that
    makes run folders unique (idempotent)."""
    # Six random hex digits, drawn once per composed config (sweep jobs share their sweep's).
    OmegaConf.register_new_resolver(
        "usv_rl.suffix", lambda: secrets.token_hex(3), use_cache=True, replace=True
    )
    store = ConfigStore.instance()
    for name, node in SCHEMAS.items():
        store.store(name=name, node=node)
    for name, node in ALGO_SCHEMAS.items():
        store.store(group="algo", name=name, node=node)


def compose(
    overrides: Sequence[str] = (), config_name: str = "config", *, validate: bool = True
) -> DictConfig:
    """The config an app sees, composed from ``conf/`` with Hydra overrides; with ``validate``
    every schema's checks have run. Any error is one :class:`UsvConfigError` line."""
    register_configs()
    before = get_gh_backup()  # a running Hydra app (ours or not) keeps its own state
    GlobalHydra.instance().clear()
    try:
        with hydra.initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = hydra.compose(config_name=config_name, overrides=list(overrides))
        if validate:
            OmegaConf.to_object(cfg)
    except (HydraException, OmegaConfBaseException) as err:
        raise user_error(err) from None
    finally:
        restore_gh_from_backup(before)
    return cfg


def with_overrides(saved: Mapping[str, Any], overrides: Sequence[str], config_name: str) -> Any:
    """A saved (resolved) run config, with command-line overrides applied as Hydra would apply
    them: a group override (``map=cluttered``) replaces that node, an experiment sets what its
    file sets, a value override sets that value; an app's own options are left out. Checked
    against the schemas, as a composed config is."""
    cfg, _ = _apply(read_saved_config(saved), overrides, config_name)
    return cfg


def _apply(
    saved: DictConfig, overrides: Sequence[str], config_name: str
) -> tuple[DictConfig, list[tuple[str, str]]]:
    """``with_overrides`` on a saved config already read back (left as it is), and (override,
    dotted key) of every key each override set."""
    cfg = copy.deepcopy(saved)
    try:
        parsed = OverridesParser.create().parse_overrides(list(overrides))
    except HydraException as err:
        raise user_error(err) from None
    for o in parsed:
        if o.is_delete():
            raise UsvConfigError(f"{o.key_or_group}: {o.input_line!r} cannot delete a setting")
    composed = OmegaConf.to_container(compose(overrides, config_name, validate=False))
    groups = [o for o in parsed if (CONF_DIR / o.key_or_group).is_dir()]
    touched = [(o.input_line, key) for o in groups for key in _group_keys(o)]  # groups first,
    touched += [(o.input_line, o.key_or_group) for o in parsed if o not in groups]  # as Hydra
    for _, key in touched:
        if key.split(".")[0] in cfg:  # the value as written: interpolations resolve in cfg
            OmegaConf.update(cfg, key, _raw(composed, key), merge=False)
    known = {f.name for f in dataclasses.fields(Config)}
    try:
        checked = OmegaConf.merge(
            OmegaConf.structured(Config), {k: v for k, v in cfg.items() if k in known}
        )
        OmegaConf.to_object(checked)
    except OmegaConfBaseException as err:
        raise user_error(err) from None
    as_schema(checked.algo, ALGORITHMS[checked.algo.name][0], "algo")
    return checked, touched


def _raw(container: Mapping[str, Any], dotted: str) -> Any:
    """The unresolved value at a dotted key of a plain container."""
    for key in dotted.split("."):
        container = container[key]
    return container


def _group_keys(override: Any) -> list[str]:
    """The dotted keys a group override sets: its node, or for a ``_global_`` option (an
    experiment) the groups it overrides and the values it sets."""
    group, option = override.key_or_group, str(override.value())
    text = (CONF_DIR / group / f"{option}.yaml").read_text()
    if not text.startswith("# @package _global_"):
        return [group.replace("/", ".")]
    body = yaml.safe_load(text) or {}
    keys = []
    for entry in body.pop("defaults", []):  # `- override /env: fossen3dof`
        if isinstance(entry, dict):
            keys += [key.split()[-1].lstrip("/").replace("/", ".") for key in entry]
    return keys + list(_leaves(body))


def resume_config(cfg: DictConfig, overrides: Sequence[str]) -> tuple[DictConfig, list[str]]:
    """The config to resume ``cfg.resume`` with: the checkpoint's own, with the given overrides
    on top where they are safe to change (``RESUME_SAFE``: how long, how logged, where). An override
    that would change the problem or the network (map, reward, env, algo, seed) is refused;
    one that repeats the checkpoint's own value is fine."""
    given = [arg for arg in overrides if arg.split("=", 1)[0].lstrip("+~") != "resume"]
    path = find_checkpoint(cfg.resume, cfg.logger)
    before = read_saved_config(load_checkpoint(path)["config"])
    resumed, touched = _apply(before, given, "config")
    for arg, key in touched:
        if any(key == safe or key.startswith(safe + ".") for safe in RESUME_SAFE):
            continue
        if OmegaConf.select(resumed, key) != OmegaConf.select(before, key):
            raise UsvConfigError(
                f"{key}: {arg!r} would change the run being resumed; its map, reward, env, algo"
                f" and seed are the checkpoint's (only {', '.join(RESUME_SAFE)} may change)"
            )
    resumed.resume = str(path)
    return resumed, given


def _leaves(node: Any, prefix: str = "") -> dict[str, Any]:
    """Dotted keys of every non-mapping value of a nested dict (lists are values)."""
    if not isinstance(node, Mapping):
        return {prefix: node}
    found: dict[str, Any] = {}
    for key, value in node.items():
        found.update(_leaves(value, f"{prefix}{key}" if not prefix else f"{prefix}.{key}"))
    return found


def _remove_if_unused(run_dir: Path) -> None:
    """Delete a run folder Hydra made for this run (it holds ``.hydra/``) when it holds nothing
    else but bookkeeping (empty logs, the run lock), so that a run refused for a user error
    leaves no folder behind; a folder without ``.hydra/`` is the user's and is kept."""
    if not (run_dir / ".hydra").is_dir() or run_dir.resolve() == Path.cwd().resolve():
        return
    if RunLock.of_folder(run_dir).held_elsewhere():  # another run's folder, in use
        return
    for path in run_dir.rglob("*"):
        if path.is_symlink():
            return
        if not path.is_file():
            continue
        bookkeeping = ".hydra" in path.relative_to(run_dir).parts or path.name == LOCK_NAME
        if not (bookkeeping or (path.suffix == ".log" and path.stat().st_size == 0)):
            return
    shutil.rmtree(run_dir)


def exit_with(err: UsvConfigError) -> None:
    """Print the one line of a user error and exit with status 2."""
    print(f"error: {err}", file=sys.stderr)
    sys.exit(2)


def hydra_app(config_name: str) -> Callable[[Callable[[DictConfig], Any]], Callable[[], None]]:
    """Make ``task(cfg)`` a console script: a Hydra app over ``conf/<config_name>.yaml`` (so
    ``--help``, ``--cfg job``, ``-m`` and ``hydra.*`` overrides work) whose user errors, bad
    overrides and schema checks included, print one line and exit with status 2."""

    def decorate(task: Callable[[DictConfig], Any]) -> Callable[[], None]:
        @functools.wraps(task)
        def job(cfg: DictConfig) -> Any:
            try:
                try:
                    OmegaConf.to_object(cfg)  # every schema's checks, before any work
                except OmegaConfBaseException as err:
                    raise user_error(err) from None
                return task(cfg)
            except UsvConfigError as err:
                _remove_if_unused(Path(HydraConfig.get().runtime.output_dir))
                exit_with(err)

        main = hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base="1.3")
        app = main(job)

        def cli() -> None:
            register_configs()
            # The console shows progress and results: no INFO lines from torchrl or MLflow.
            logging.getLogger("torchrl").setLevel(logging.WARNING)
            os.environ.setdefault("MLFLOW_LOGGING_LEVEL", "WARNING")
            previous = os.environ.get("HYDRA_FULL_ERROR")
            os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra raises composition errors, not prints
            try:
                app()
            except (HydraException, OmegaConfBaseException) as err:
                exit_with(user_error(err))
            except UsvConfigError as err:
                exit_with(err)
            finally:
                if previous is None:
                    os.environ.pop("HYDRA_FULL_ERROR", None)
                else:
                    os.environ["HYDRA_FULL_ERROR"] = previous

        cli.__doc__ = task.__doc__
        return cli

    return decorate
