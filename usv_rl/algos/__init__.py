"""Learners: one module of builders each (``ddpg``, ``td3``, ``sac``, ``a2c``, ``ppo``; what
they share in ``replay``, on-policy pieces in ``a2c``, ``common``), and the agent the loop drives.

:func:`make_agent` returns an :class:`Agent`, whatever the algorithm: the training loop
(:mod:`usv_rl.training`) and the evaluation need nothing else from a learner.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol

from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.collectors import Collector
from torchrl.envs import EnvBase

from usv_rl.algos.a2c import A2CAgent, A2CConfig
from usv_rl.algos.ddpg import DDPGAgent, DDPGConfig
from usv_rl.algos.ppo import PPOAgent, PPOConfig
from usv_rl.algos.sac import SACAgent, SACConfig
from usv_rl.algos.td3 import TD3Agent, TD3Config
from usv_rl.errors import UsvConfigError
from usv_rl.fields import as_schema

# algo.name -> (schema, agent)
ALGORITHMS: dict[str, tuple[type, type]] = {
    "ddpg": (DDPGConfig, DDPGAgent),
    "a2c": (A2CConfig, A2CAgent),
    "td3": (TD3Config, TD3Agent),
    "sac": (SACConfig, SACAgent),
    "ppo": (PPOConfig, PPOAgent),
}


class Agent(Protocol):
    """What the training loop and the evaluation need from a learner."""

    @property
    def policy(self) -> TensorDictModuleBase:
        """The exploring policy the collector runs."""

    @property
    def greedy_policy(self) -> TensorDictModuleBase:
        """The deterministic policy the evaluation runs."""

    def make_collector(
        self,
        env: EnvBase,
        *,
        total_frames: int,
        warmup: bool = True,
        worker_envs: Sequence[Callable[[], EnvBase]] | None = None,
    ) -> Collector:
        """The collector of ``total_frames`` frames; ``warmup=False`` skips random frames;
        ``worker_envs``: one env factory per process when ``algo.collector_workers`` > 1."""

    def learn(self, batch: TensorDictBase, frames: int) -> dict[str, float]:
        """Learn from a collected ``[num_envs, T]`` batch; ``frames`` collected so far."""

    def state_dict(self) -> dict[str, Any]:
        """Everything a checkpoint needs to continue."""

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict`."""


def restore_agent(agent: Agent, state: Mapping[str, Any], source: str | Path) -> None:
    """Load a checkpoint's agent state; one that does not fit (another algorithm, other network
    or observation sizes) is one UsvConfigError line naming the checkpoint."""
    try:
        agent.load_state_dict(state)
    except (RuntimeError, KeyError, ValueError) as err:
        detail = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise UsvConfigError(
            f"checkpoint: {str(source)!r} holds an agent that does not fit this config ({detail})"
        ) from None


def select_policy(
    agent: Agent, best: Mapping[str, Any] | None, keep_best: bool, last_frames: int
) -> int:
    """Give the agent's greedy policy the weights of the best greedy check (a checkpoint's
    ``best``) when ``keep_best`` and a check was made; the frames the chosen policy had seen."""
    if not keep_best or best is None:
        return last_frames
    agent.greedy_policy.load_state_dict(best["policy"])
    return int(best["frames"])


def restore_evaluated_policy(
    agent: Agent, state: Mapping[str, Any], source: str | Path, keep_best: bool
) -> int:
    """A checkpoint's agent with the policy training's own final evaluation sailed (the best
    check's when ``keep_best``); the frames that policy had seen."""
    restore_agent(agent, state["agent"], source)
    return select_policy(agent, state.get("best"), keep_best, state["counters"]["frames"])


def make_agent(cfg_algo: Any, env: EnvBase) -> Agent:
    """The agent named by ``cfg_algo.name`` (a config node or its schema), built for ``env``."""
    name = cfg_algo.name
    if name not in ALGORITHMS:
        raise UsvConfigError(f"algo.name: {name!r} is not one of {', '.join(ALGORITHMS)}")
    schema, agent = ALGORITHMS[name]
    return agent(as_schema(cfg_algo, schema, "algo"), env)
