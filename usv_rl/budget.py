"""How long to train and how to evaluate (``conf/budget/*.yaml``); the defaults are
``budget=default``: what reaches the learning target fastest on a 2-core CPU (see README)."""

from __future__ import annotations

from dataclasses import dataclass

from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged


@dataclass
class BudgetConfig:
    """Training length, checkpoint cadence, greedy checks and the final greedy evaluation."""

    name: str = "default"
    # env frames over all boats, at most, counted from the last restart (algo.restart_frames)
    # if any; None: the learner's own algo.total_frames (the frames an off-policy learner needs
    # are not an on-policy one's)
    total_frames: int | None = ranged(None, ge=1)
    max_episodes: int | None = ranged(None, ge=1)  # also stop after this many episodes (paper)
    max_minutes: float | None = ranged(15.0, gt=0)  # also stop after this much training time
    checkpoint_every: int = ranged(25, ge=1)  # iterations
    eval_episodes: int = ranged(20, ge=1)  # greedy episodes on the training map, start jittered
    eval_maps: int = ranged(20, ge=0)  # held-out random maps, one greedy episode each (0: skip)
    eval_map_seed: int = ranged(10_000, ge=0, le=2**32 - 1)  # seed of the held-out maps
    # > 0: the held-out maps are sailed again with the safety shield of this horizon
    # (env.shield_steps; the set held_out_shielded); 0: not
    eval_shield_steps: int = ranged(0, ge=0)
    # Imazu cases (1-22) to evaluate on as well, each on open water with eval_episodes
    # jittered starts: the set imazu_NN
    eval_imazu_cases: list[int] = ranged(factory=list, ge=1, le=22)
    # iterations between greedy checks (0: never); None: the learner's own algo.eval_every (a
    # check costs what ~100k on-policy frames do, and what ~1k off-policy ones do)
    eval_every: int | None = ranged(None, ge=0)
    check_seed_offset: int = ranged(100_000, ge=0)  # checks draw their starts from seed + this
    # greedy checks on this many validation maps instead (random maps of map.random drawn from
    # check_map_seed, one episode each from the map's start, never trained or tested on), so
    # that the kept policy is picked on maps it never saw; 0: the training map(s), jittered
    check_maps: int = ranged(0, ge=0)
    check_map_seed: int = ranged(30_000, ge=0, le=2**32 - 1)  # confirmations: seeds from it
    # the greedy checks' safety shield (env.shield_steps of the checks; 0: the policy alone);
    # None: as the run trains. A run trained with the shield and checked without it picks its
    # kept policy by how it sails alone, so an early one the shield carries no longer ranks first.
    check_shield_steps: int | None = ranged(None, ge=0)
    # a check that meets the target counts (and may stop training) only when the same policy
    # meets it again this many times, each time on starts no check has drawn (seed +
    # check_seed_offset + 1, + 2, ...): every check sails the same starts, so over dozens of
    # checks one policy can meet the target on them by luck
    confirm_checks: int = ranged(1, ge=0)
    # stop at the first greedy check that meets the target (confirmed, as above):
    stop_when_solved: bool = True
    # ... at least this success rate (reached the goal with no collision in the episode),
    solved_success_rate: float = ranged(0.95, ge=0, le=1)
    solved_path_ratio: float = ranged(1.10, ge=1)  # ... mean path / each map's exact bound,
    solved_max_turns: float = ranged(3.0, ge=0)  # ... and at most this many turns (paper: 3)
    # the final evaluation sails the policy of the best greedy check (check_rank: target met,
    # success, excess of path ratio and turns over their targets), as SB3's EvalCallback keeps
    # its best model; false: the last policy
    keep_best: bool = True
    eval_start_jitter_cells: float = ranged(1.0, ge=0)
    eval_start_heading_jitter_deg: float = ranged(10.0, ge=0, le=180)
    # torch threads per job; 0 leaves the default. One thread is much faster here: with two
    # threads on two shared cores, OpenMP barriers made a 256x256 MLP update 20x slower.
    threads: int = ranged(1, ge=0)

    def __post_init__(self) -> None:
        check_fields(self, "budget")
        if self.check_maps and self.eval_maps and self.check_map_seed == self.eval_map_seed:
            raise UsvConfigError(
                f"budget.check_map_seed: {self.check_map_seed} is budget.eval_map_seed; the"
                " validation maps that pick the policy must not be the held-out maps that test it"
            )
