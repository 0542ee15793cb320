# @package _global_
# The generalisation experiment with the safety shield of 5 steps in training and in every
# evaluation (env.shield_steps; the horizon picked on validation maps): the agent learns with
# the shield steering it off obstacles and leaves that to it, so it is one system with it
# (docs/results/log.md, "Generalisation with the safety shield"). Its held-out maps are already shielded.
#   usv-train +experiment=cluttered_generalisation_shielded
#   python benchmarks/bench_shield.py <run>/checkpoint.pt   # the same agent without the shield
defaults:
  - cluttered_generalisation

env:
  shield_steps: 5

budget:
  eval_shield_steps: 0  # held_out is sailed with the shield already
