# @package _global_
# Generalisation: train on random cluttered maps, a new one from the pool of 256 at every episode,
# and evaluate on 50 held-out random maps drawn from another seed (never seen in training).
# A touch ends the episode (env.collision=terminate): it costs the -5 and the goal reward too,
# where under the paper's block the boat sailed on (docs/results/log.md, "Generalisation: a touch ends the episode"). The observation is
# the paper's 19-D: with the default's turn sign the boat bought fewer turns with longer paths
# (docs/results/log.md, "The turn sign in the default observation"). The held-out maps are sailed twice: as
# the agent steers (held_out), and with the safety shield of 5 steps (held_out_shielded; the
# horizon picked on validation maps, docs/results/log.md, "Generalisation with the safety shield").
#   usv-train +experiment=cluttered_generalisation
defaults:
  - paper_observation
  - override /map: random

env:
  collision: terminate

budget:
  stop_when_solved: false  # train the whole budget, judged on the held-out maps
  eval_maps: 50
  eval_shield_steps: 5
