"""Reference planners: optimal grid A*, any-angle Theta*, exact visibility-graph shortest path."""

from usv_rl.planners.follower import FollowerConfig, LOSFollower, follower_config
from usv_rl.planners.grid import astar, theta_star
from usv_rl.planners.visibility import path_length, shortest_path

__all__ = [
    "FollowerConfig",
    "LOSFollower",
    "astar",
    "follower_config",
    "path_length",
    "shortest_path",
    "theta_star",
]
