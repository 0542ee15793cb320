"""One env step of N boats as pure functions of tensors: move, collide, reach, reward, sense.

The TorchRL env (:mod:`usv_rl.env`) keeps the state and calls these; they know nothing of specs
or TensorDicts, so they can be tested, and ``torch.compile``d (``env.compiled_step``), alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch

from usv_rl.dynamics import KinematicParams, kinematic_step, wrap_angle
from usv_rl.geometry import (
    beam_lines,
    beam_ranges,
    clearance_from_sides,
    move_collides,
    segment_point_distance,
)
from usv_rl.rewards import (
    DistanceMeasure,
    RewardConfig,
    YawReference,
    reward_sum,
    reward_terms,
)
from usv_rl.routes import route_and_first_node, route_distance
from usv_rl.traffic import step_distances


def make_step_functions(
    *,
    reward_cfg: RewardConfig,
    kinematic_params: KinematicParams,
    block_on_collision: bool,
    turn_threshold_deg: float,
    goal_radius_cells: float,
    n_rays: int,
    rays_per_beam: int,
    max_range_cells: float,
    size_cells: Sequence[int],
    cell_size_m: float,
    ship_radius_cells: float = 0.0,
) -> tuple[Callable, Callable, Callable]:
    """The pure-tensor parts of a step, as closures over the settings.

    ``block_on_collision``: a colliding move is undone (the paper); else the episode ends.
    Hitting a target ship (a disc of ``ship_radius_cells``) always ends the episode.

    ``outcome`` takes a move already made (the 3-DOF model) and finds collision, goal, reward
    terms, turns, the updated episode counters and the new heading's ray lines;
    ``kinematic_outcome`` makes the paper's kinematic move first, then does the same. With
    target ships (their positions before and after the step ``ship0``, ``ship1`` [N, S, 2] and
    ``ship_mask`` [N, S]), both also find each ship's least distance during the step
    (``separation`` [N, S], inf for padding) and whether the boat hit one (``ship_hit``).
    With ``route`` (each boat's map's route nodes and costs [N, V, 2], [N, V],
    :func:`usv_rl.routes.route_tables`) the reward follows the shortest route where its config
    says so. ``distance_measure=shortest_route``: the distance term measures the shortest route
    to the goal instead of the straight line: the straight line where the step's start has no
    route (walled off), no progress on a colliding step (under terminate the boat may end inside
    or beyond an obstacle). ``yaw_reference=route``: the yaw angle is to the route's first node
    from the boat's new position, to the goal where that has no route. ``shield_override`` [N]
    (bool, where the safety shield changed the steering; None without it) is what the reward's
    ``shield`` term charges. ``sense``
    casts the rays (``rays_per_beam`` per beam, each beam the least of its rays) from the final
    positions (the eager blocked kernel, or compiled with a fallback to it). Positions come as
    separate x and y rows [N] (contiguous), rectangles as
    :func:`usv_rl.geometry.rects_by_side` sides, so that they compile (``env.compiled_step``)
    to loops that vectorise over boats. Moving and sensing are two graphs on purpose: the ray
    kernel must read the lines and positions as finished buffers; fused into one graph,
    inductor would recompute them inside its loop over rectangles.
    """
    turn_threshold_rad = math.radians(turn_threshold_deg)
    width, height = float(size_cells[0]), float(size_cells[1])
    max_range = float(max_range_cells)
    step_cells = float(kinematic_params.step_cells)
    route_distance_term = reward_cfg.distance_measure == DistanceMeasure.shortest_route
    route_yaw = reward_cfg.yaw_reference == YawReference.route

    def outcome(x0, y0, x1, y1, new_heading, heading_change, travelled_m, goal, sides, padding,
                last_turn_direction, path_length_m, turns, collisions, reached_goal,
                ship0=None, ship1=None, ship_mask=None, route=None,
                shield_override=None):  # fmt: skip
        collided = move_collides(x0, y0, x1, y1, sides, padding, width, height)
        if block_on_collision:  # the move is undone; the heading change stays
            x1, y1 = torch.where(collided, x0, x1), torch.where(collided, y0, y1)
            travelled_m = torch.where(collided, torch.zeros_like(travelled_m), travelled_m)
        position, new_position = torch.stack((x0, y0), -1), torch.stack((x1, y1), -1)
        separation, ship_hit = None, torch.zeros_like(collided)
        if ship0 is not None:
            separation = step_distances(position, new_position, ship0, ship1)
            separation = torch.where(ship_mask, separation, torch.inf)
            ship_hit = (separation <= ship_radius_cells).any(dim=-1)
            collided = collided | ship_hit
        reached = (
            segment_point_distance(position, new_position, goal) <= goal_radius_cells
        ) & ~collided
        # Turns: consecutive turning steps in one direction count as one turn.
        turning = heading_change.abs() >= turn_threshold_rad
        direction = torch.where(turning, torch.sign(heading_change), torch.zeros_like(x1))
        new_turn = turning & (direction != last_turn_direction)
        to_goal = goal - new_position
        distance_before, distance_after = (goal - position).norm(dim=-1), to_goal.norm(dim=-1)
        aim = to_goal  # where the yaw angle is measured to
        if route is not None:
            route_after, first_node = route_and_first_node(new_position, *route, sides, padding)
            if route_yaw:  # the first node is the goal where it is in sight or there is no route
                aim = first_node - new_position
            if route_distance_term:  # where the step's start has no route: the straight line
                before = route_distance(position, *route, sides, padding)
                # a colliding step (ended in or past an obstacle under terminate) pays no progress
                after = torch.where(collided | route_after.isinf(), before, route_after)
                usable = before.isfinite()
                distance_before = torch.where(usable, before, distance_before)
                distance_after = torch.where(usable, after, distance_after)
        yaw_angle = wrap_angle(torch.atan2(aim[:, 1], aim[:, 0]) - new_heading)
        obstacle_distance_cells = None
        if reward_cfg.clearance != 0:  # the rectangles and the border; target ships are not in it
            obstacle_distance_cells = clearance_from_sides(x1, y1, sides, width, height)
        terms = reward_terms(
            reward_cfg,
            reached=reached,
            collided=collided,
            distance_before=distance_before,
            distance_after=distance_after,
            yaw_angle=yaw_angle,
            heading_change=heading_change,
            turning=turning,
            new_turn=new_turn,
            step_cells=step_cells,
            obstacle_distance_cells=obstacle_distance_cells,
            shield_override=shield_override,
        )
        terminated = (reached | ship_hit) if block_on_collision else reached | collided
        return {
            "separation": separation,
            "ship_hit": ship_hit,
            "x": x1,
            "y": y1,
            "heading": new_heading,
            "collided": collided,
            "terminated": terminated,
            "terms": terms,
            "reward": reward_sum(terms),
            "turn_direction": direction,
            "path_length_m": path_length_m + travelled_m,
            "turns": turns + new_turn.long(),
            "collisions": collisions + collided.long(),
            "reached_goal": reached_goal | reached,
            "lines": beam_lines(new_heading, n_rays, rays_per_beam),
        }

    def kinematic_outcome(x0, y0, heading, steer, speed, *rest, route=None, shield_override=None):
        position = torch.stack((x0, y0), -1)
        new_position, new_heading, heading_change = kinematic_step(
            position, heading, steer, speed, kinematic_params
        )
        travelled_m = (new_position - position).norm(dim=-1) * cell_size_m
        x1, y1 = new_position[:, 0], new_position[:, 1]
        return outcome(
            x0, y0, x1, y1, new_heading, heading_change, travelled_m, *rest,
            route=route, shield_override=shield_override,
        )  # fmt: skip

    def sense(x, y, lines, sides, compiled: bool = False):
        args = (x, y, lines, sides, width, height, n_rays, rays_per_beam, max_range)
        return beam_ranges(*args, compiled=compiled)

    return outcome, kinematic_outcome, sense
