# Optimal A* on the 8-connected grid (obstacles inflated by map.clearance_cells), sailed by the
# line-of-sight follower. Schema and field notes: usv_rl/planners/sailing.py, PlannerConfig.
# 3 cells more clearance where the map allows it (the follower cuts corners and drifts).
margin_cells: 3.0
