# @package _global_
# The shielded generalisation experiment with a cost on every step the shield corrects
# (reward.shield): the learners store the policy's own command, so the cost teaches the policy
# the commands the shield had to change, and it learns to keep clear itself instead of leaving
# that to the shield. -20 was picked on the 50 validation maps among 0, -5 and -20, for the
# policy's collision-free rate without the shield (docs/results/log.md, "A cost on the shield's corrections").
# The greedy checks sail the policy alone (budget.check_shield_steps=0), so the run picks its
# kept policy by how it sails without the shield and no early one the shield carries ranks first
# (5 seeds, validation maps: 0.95 +- 0.03 collision-free without the shield, against 0.94 +- 0.11
# with checks shielded, where one seed kept its 25,600-frame policy).
#   usv-train +experiment=cluttered_generalisation_shield_cost
#   python benchmarks/bench_shield.py <run>/checkpoint.pt   # the same agent without the shield
defaults:
  - cluttered_generalisation_shielded

reward:
  shield: -20.0

budget:
  check_shield_steps: 0
