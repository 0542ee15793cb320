# Random maps: each env pre-generates map.pool_size solvable maps from map.seed; every reset draws
# one of them (map.resample=fixed keeps the first). Drawing parameters: map.random
# (usv_rl/map_config.py, RandomMapParams).
source: random
name: random
resample: per_episode
