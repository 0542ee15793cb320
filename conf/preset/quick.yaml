# @package _global_
# A few-minute Table 4 for CI and checking an install: the smoke budget and the smoke sizes of
# each learner, 2 seeds, 2 held-out maps.
defaults:
  - override /budget: smoke
seeds: [0, 1]
algo_options:
  ddpg: ddpg_smoke
  a2c: a2c_smoke
  td3: td3_smoke
  sac: sac_smoke
  ppo: ppo_smoke
