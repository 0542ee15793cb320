# Random encounters: 1 to n_ships target ships per boat, each head-on, overtaken by us, crossing
# from starboard or crossing from port, placed so that unmanoeuvred it would pass at dcpa_cells
# after tcpa_steps (ranges: traffic.random, usv_rl/traffic.py). With map.resample=per_episode
# every reset draws a new encounter, as it draws a new map; with fixed, each boat keeps its own.
mode: random
