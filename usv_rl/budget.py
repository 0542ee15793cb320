"""How long to train and how to evaluate afterwards (``conf/budget/*.yaml``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class BudgetConfig:
    """Training length, checkpoint cadence and the final greedy evaluation."""

    name: str = "default"
    total_frames: int = 60_000  # env frames over all boats
    max_episodes: int | None = None  # also stop after this many finished episodes (paper: 2000)
    checkpoint_every: int = 25  # iterations
    eval_episodes: int = 20  # greedy episodes on the training map, start jittered
    eval_maps: int = 20  # held-out random maps, one greedy episode each (0: skip)
    eval_map_seed: int = 10_000  # seed of the held-out maps; training pools use map.seed
    eval_every: int = 0  # iterations between greedy checks on the training map (0: never)
    check_seed_offset: int = 100_000  # checks draw their jittered starts from seed + this
    stop_when_solved: bool = False  # stop at the first greedy check that meets the target:
    solved_success_rate: float = 0.95  # ... at least this success rate,
    solved_path_ratio: float = 1.10  # ... mean path within this factor of the shortest path,
    solved_max_turns: float = 3.0  # ... and at most this many turns (the paper's DDPG: 3)
    eval_start_jitter_cells: float = 1.0
    eval_start_heading_jitter_deg: float = 10.0
    # torch threads per job; 0 leaves the default. One thread is much faster here: with two
    # threads on two shared cores, OpenMP barriers made a 256x256 MLP update 20x slower.
    threads: int = 1
