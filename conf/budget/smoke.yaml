# A run of well under a minute, for tests and for checking an install (with algo=<learner>_smoke:
# ddpg_smoke, a2c_smoke, td3_smoke, sac_smoke, ppo_smoke).
name: smoke
total_frames: 2048
checkpoint_every: 1
eval_episodes: 2
eval_maps: 2
eval_every: 0
stop_when_solved: false
