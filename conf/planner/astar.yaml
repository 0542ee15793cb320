# Optimal A* on the 8-connected grid (obstacles inflated by map.clearance_cells, and by
# planner.margin_cells more where the map allows it), sailed by the
# line-of-sight follower. Schema and field notes: usv_rl/planners/sailing.py, PlannerConfig.
