"""Reference planners: optimal grid A*, any-angle Theta*, exact visibility-graph shortest path;
the line-of-sight follower that sails their plans (``follower``) and the planning-and-sailing
run scored like the learners (``sailing``)."""

from usv_rl.planners.grid import astar, theta_star
from usv_rl.planners.visibility import path_length, shortest_path, shortest_path_length_m

__all__ = ["astar", "path_length", "shortest_path", "shortest_path_length_m", "theta_star"]
