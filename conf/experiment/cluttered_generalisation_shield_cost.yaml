# @package _global_
# The shielded generalisation experiment with a cost on every step the shield corrects
# (reward.shield, as much as a collision): the learners store the policy's own command, so the
# cost teaches the policy the commands the shield had to change, and it learns to keep clear
# itself instead of leaving that to the shield (README, "Generalisation with the safety shield").
#   usv-train +experiment=cluttered_generalisation_shield_cost
#   python benchmarks/bench_shield.py <run>/checkpoint.pt   # the same agent without the shield
defaults:
  - cluttered_generalisation_shielded

reward:
  shield: -5.0
