# @package _global_
# The turn-step alternative to the default's turn-start cost: no cost per turn start, a cost of 2
# on every turning step (|dpsi| >= the 10-degree turn threshold) instead. Steering below the
# threshold stays free, so the agent learns to bend its path in gentle arcs (see docs/results/log.md: it buys
# few turns but mostly a western route just over the path target).
#   usv-train +experiment=few_turns
reward:
  turn: -2.0
  turn_start: 0.0
