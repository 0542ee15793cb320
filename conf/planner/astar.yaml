# Optimal A* on the 8-connected grid (obstacles inflated by map.clearance_cells), sailed by the
# line-of-sight follower. Schema and field notes: usv_rl/planners/sailing.py, PlannerConfig.
