"""Target ships as tensors: where they start (Imazu cases, random encounters), how they move,
what the range beams see of them, and when the own ship hits one.

Every function works on all boats at once. Target ships are padded ``[N, S, ...]`` tensors with
a ``mask [N, S]`` (True: a ship), as the obstacles are; a ship is a disc of ``radius`` cells
about its position (a ship of length L: radius L / 2; the own ship is a point, as it is against
the rectangles). Positions are cells, courses radians counter-clockwise from +x, speeds cells
per step. :class:`TrafficConfig` is the ``traffic`` config group (``conf/traffic/``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import torch

from usv_rl.colreg import ColregConfig, ShipDomainConfig
from usv_rl.encounters import (
    IMAZU_CASES,
    Encounter,
    EncounterConfig,
    PlacementConfig,
    classify,
    closest_approach,
    place_case,
)
from usv_rl.errors import UsvConfigError
from usv_rl.fields import check_fields, ranged
from usv_rl.geometry import segment_point_distance
from usv_rl.maps import Map


class TrafficMode(StrEnum):
    """Where the target ships come from."""

    none = "none"  # open water but for the map's rectangles
    imazu = "imazu"  # one Imazu case (traffic.case), laid out from each boat's start
    random = "random"  # random encounters drawn at every reset (traffic.random)


class EncounterKind(StrEnum):
    """The encounters the random generator draws (the own ship's point of view)."""

    head_on = "head_on"
    overtaking = "overtaking"  # the own ship overtakes a slower target
    crossing_give_way = "crossing_give_way"  # the target crosses from starboard
    crossing_stand_on = "crossing_stand_on"  # the target crosses from port


def _pair(values: list[float], where: str) -> tuple[float, float]:
    if len(values) != 2 or values[0] > values[1]:
        raise UsvConfigError(f"{where}: {list(values)} must be [min, max] with min <= max")
    return float(values[0]), float(values[1])


@dataclass
class RandomEncounterConfig:
    """How random encounters are drawn (ranges are inclusive [min, max]). Each target ship
    gets a kind, a time to the closest approach ``tcpa_steps`` and a miss distance
    ``dcpa_cells``; it is placed so that, with nobody manoeuvring, both hold exactly."""

    kinds: list[EncounterKind] = field(default_factory=lambda: list(EncounterKind))
    min_ships: int = ranged(1, ge=0)  # each episode draws min_ships..traffic.n_ships ships
    tcpa_steps: list[float] = ranged(factory=lambda: [20.0, 50.0], gt=0)
    dcpa_cells: list[float] = ranged(factory=lambda: [0.0, 6.0], ge=0)
    speed_ratio: list[float] = ranged(factory=lambda: [0.7, 1.2], gt=0)  # of the own speed
    overtaken_speed_ratio: list[float] = ranged(factory=lambda: [0.3, 0.6], gt=0, lt=1)
    head_on_deg: float = ranged(3.0, ge=0, le=90)  # course off the reciprocal of ours
    overtaking_deg: float = ranged(10.0, ge=0, le=60)  # course off ours
    crossing_deg: list[float] = ranged(factory=lambda: [45.0, 135.0], gt=0, lt=180)  # off ours

    def __post_init__(self) -> None:
        where = "traffic.random"
        check_fields(self, where)
        if not self.kinds:
            raise UsvConfigError(f"{where}.kinds: [] needs at least one encounter kind")
        for name in ("tcpa_steps", "dcpa_cells", "speed_ratio", "overtaken_speed_ratio"):
            _pair(getattr(self, name), f"{where}.{name}")
        _pair(self.crossing_deg, f"{where}.crossing_deg")


@dataclass
class GiveWayConfig:
    """The optional reaction of the target ships: a target that is the give-way vessel to the
    own ship (head-on, overtaking it, or crossing with it on the target's starboard side) turns
    once to starboard when the ships close within ``dcpa_cells`` inside ``tcpa_steps``."""

    enabled: bool = False  # false: target ships never react (as in colav-simulator, TUD_RL)
    turn_deg: float = ranged(30.0, gt=0, le=180)
    dcpa_cells: float = ranged(10.0, gt=0)
    tcpa_steps: float = ranged(20.0, gt=0)

    def __post_init__(self) -> None:
        check_fields(self, "traffic.give_way")


@dataclass
class RouteConfig:
    """Waypoint routes instead of straight lines: each ship turns by an angle drawn from
    ``turn_deg`` (positive: to port) every ``leg_steps`` steps. The waypoints are drawn at
    reset, the first where the ship would be after ``leg_steps`` on its first course, so an
    encounter is as placed until then; a ship that reaches a waypoint ends its step there and
    heads for the next one; after the last it holds its course."""

    legs: int = ranged(1, ge=1, le=16)  # 1: straight lines (the default, as colav-simulator)
    leg_steps: float = ranged(60.0, gt=0)
    turn_deg: list[float] = ranged(factory=lambda: [-45.0, 45.0], ge=-180, le=180)

    def __post_init__(self) -> None:
        check_fields(self, "traffic.route")
        _pair(self.turn_deg, "traffic.route.turn_deg")


@dataclass
class TrafficConfig:
    """Target ships (``conf/traffic/*.yaml``, ``conf/scenario/imazu_*.yaml``)."""

    mode: TrafficMode = TrafficMode.none
    n_ships: int = ranged(3, ge=1, le=16)  # ship slots per boat (padded, masked)
    ship_length_cells: float = ranged(8.0, gt=0)  # 40 m on 5 m cells; a disc of half this
    case: int | None = ranged(None, ge=1, le=len(IMAZU_CASES))  # mode=imazu: the Imazu case
    # mode=imazu, the scale: the ships would all meet own_distance_cells ahead of the boat's
    # start (120 cells: 600 m on the paper's 5 m cells, 24 steps at the kinematic speed)
    own_distance_cells: float = ranged(120.0, gt=0)
    random: RandomEncounterConfig = field(default_factory=RandomEncounterConfig)
    give_way: GiveWayConfig = field(default_factory=GiveWayConfig)
    route: RouteConfig = field(default_factory=RouteConfig)
    encounter: EncounterConfig = field(default_factory=EncounterConfig)
    domain: ShipDomainConfig = field(default_factory=ShipDomainConfig)  # the own ship's
    colreg: ColregConfig = field(default_factory=ColregConfig)  # the behaviour scores
    nearest_ships: int = ranged(3, ge=1, le=16)  # observation `nearest_ships`: ships listed
    risk_horizon_steps: float = ranged(30.0, gt=0)  # ... sorted by closest approach within this

    def __post_init__(self) -> None:
        check_fields(self, "traffic")
        if self.mode == TrafficMode.imazu and self.case is None:
            raise UsvConfigError(
                "traffic.case: None; traffic.mode=imazu needs an Imazu case, 1 to 22"
                " (or +scenario=imazu_NN)"
            )
        if self.mode == TrafficMode.imazu and len(IMAZU_CASES[self.case]) > self.n_ships:
            raise UsvConfigError(
                f"traffic.n_ships: {self.n_ships} is fewer than the"
                f" {len(IMAZU_CASES[self.case])} ships of Imazu case {self.case}"
            )
        if self.mode == TrafficMode.random and self.random.min_ships > self.n_ships:
            raise UsvConfigError(
                f"traffic.random.min_ships: {self.random.min_ships} is more than"
                f" traffic.n_ships={self.n_ships}"
            )

    @property
    def enabled(self) -> bool:
        """Whether there are target ships at all."""
        return self.mode != TrafficMode.none

    @property
    def radius_cells(self) -> float:
        """The ships' disc radius (cells)."""
        return self.ship_length_cells / 2.0


# ----------------------------------------------------------------------------------------------
# Placement
# ----------------------------------------------------------------------------------------------


def _rotate(vectors: torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """``vectors`` [N, S, 2] rotated counter-clockwise by ``angle`` [N]."""
    cos, sin = torch.cos(angle)[:, None], torch.sin(angle)[:, None]
    x, y = vectors[..., 0], vectors[..., 1]
    return torch.stack([cos * x - sin * y, sin * x + cos * y], dim=-1)


@dataclass
class Ships:
    """Target ships of N boats: positions [N, S, 2], courses [N, S], speeds [N, S], mask."""

    position: torch.Tensor
    course_rad: torch.Tensor
    speed: torch.Tensor
    mask: torch.Tensor

    def velocity(self) -> torch.Tensor:
        """Velocities [N, S, 2] (cells per step)."""
        return self.speed[..., None] * torch.stack(
            [torch.cos(self.course_rad), torch.sin(self.course_rad)], dim=-1
        )

    def _fields(self) -> tuple[torch.Tensor, ...]:
        return self.position, self.course_rad, self.speed, self.mask

    def where(self, boats: torch.Tensor, other: Ships) -> Ships:
        """``other``'s ships for the boats of ``boats`` [N] (bool), these ships elsewhere."""
        return Ships(*(
            torch.where(boats.reshape(-1, *([1] * (mine.ndim - 1))), theirs.to(mine.dtype), mine)
            for mine, theirs in zip(self._fields(), other._fields(), strict=True)
        ))  # fmt: skip

    def index_copy(self, rows: torch.Tensor, other: Ships) -> Ships:
        """These ships with boats ``rows`` [K] replaced by ``other``'s K boats."""
        return Ships(*(
            mine.index_copy(0, rows, theirs.to(mine.dtype))
            for mine, theirs in zip(self._fields(), other._fields(), strict=True)
        ))  # fmt: skip


def imazu_ships(
    case: int,
    own_start: torch.Tensor,
    own_heading_rad: torch.Tensor,
    own_speed: float,
    n_ships: int,
    own_distance_cells: float,
) -> Ships:
    """The target ships of Imazu ``case`` for boats at ``own_start`` [N, 2] heading
    ``own_heading_rad`` [N] at ``own_speed`` cells per step: the case of
    :func:`usv_rl.encounters.place_case` (own ship northbound) turned to each boat's heading,
    so that unmanoeuvred all ships meet ``own_distance_cells`` ahead of the boat's start."""
    placed = place_case(case, PlacementConfig([0.0, 0.0], own_distance_cells))
    n, dtype, device = own_start.shape[0], own_start.dtype, own_start.device
    k = len(IMAZU_CASES[case])
    turn = own_heading_rad - math.pi / 2  # the case's own ship heads north
    offsets = placed["start_cells"].to(dtype=dtype, device=device)  # [1 + k, 2], own first
    offsets = (offsets - offsets[0]).expand(n, -1, -1)  # relative to the own ship's start
    position = torch.zeros(n, n_ships, 2, dtype=dtype, device=device)
    position[:, :k] = own_start[:, None, :] + _rotate(offsets, turn)[:, 1:]
    course = torch.zeros(n, n_ships, dtype=dtype, device=device)
    course[:, :k] = placed["course_rad"][1:].to(dtype=dtype, device=device) + turn[:, None]
    speed = torch.zeros(n, n_ships, dtype=dtype, device=device)
    speed[:, :k] = placed["speed_ratio"][1:].to(dtype=dtype, device=device) * own_speed
    mask = torch.zeros(n, n_ships, dtype=torch.bool, device=device)
    mask[:, :k] = True
    return Ships(position, _wrap(course), speed, mask)


def open_water_map(
    size_cells: tuple[int, int], cell_size_m: float, own_distance_cells: float, name: str
) -> Map:
    """The Imazu cases' map (``conf/map/open_water.yaml`` on the paper's grid): no
    obstacles, the own ship ``own_distance_cells`` south of the centre, where the ships would
    meet, and the goal as far north of it."""
    width, height = size_cells
    x, y = width / 2.0, height / 2.0
    if own_distance_cells >= y:
        raise UsvConfigError(
            f"traffic.own_distance_cells: {own_distance_cells:g} does not fit a map"
            f" {height} cells high (the start and goal are that far from its centre)"
        )
    return Map(
        (int(width), int(height)),
        float(cell_size_m),
        (x, y - own_distance_cells),
        (x, y + own_distance_cells),
        (),
        name=name,
    )


def _wrap(angle: torch.Tensor) -> torch.Tensor:
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def _uniform(
    bounds: list[float], shape: tuple[int, ...], rng: torch.Generator, like: torch.Tensor
) -> torch.Tensor:
    low, high = float(bounds[0]), float(bounds[1])
    u = torch.rand(shape, generator=rng, device=like.device).to(like.dtype)
    return low + (high - low) * u


def random_ships(
    cfg: TrafficConfig,
    own_start: torch.Tensor,
    own_heading_rad: torch.Tensor,
    own_speed: float,
    rng: torch.Generator,
) -> tuple[Ships, torch.Tensor]:
    """Random encounters for boats at ``own_start`` [N, 2] heading ``own_heading_rad`` [N] at
    ``own_speed`` cells per step, and each ship's kind [N, S] (an index into
    ``cfg.random.kinds``). Each ship's course relative to ours is drawn for its kind (head-on:
    the reciprocal within ``head_on_deg``; overtaking: ours within ``overtaking_deg`` at an
    ``overtaken_speed_ratio``; crossing: ``crossing_deg`` off ours, to port for a ship crossing
    from starboard and to starboard for one from port); then it is placed so that the ships
    would be closest after exactly ``tcpa_steps`` at a distance of exactly ``dcpa_cells``: the
    meeting point on the own ship's straight track, shifted across the relative motion."""
    r = cfg.random
    n, s = own_start.shape[0], cfg.n_ships
    like = own_start
    kinds = [EncounterKind(k) for k in r.kinds]
    kind = torch.randint(len(kinds), (n, s), generator=rng, device=like.device)
    count = torch.randint(r.min_ships, s + 1, (n, 1), generator=rng, device=like.device)
    mask = torch.arange(s, device=like.device)[None, :] < count

    def spread(deg: float) -> torch.Tensor:
        return torch.deg2rad(_uniform([-deg, deg], (n, s), rng, like))

    crossing = torch.deg2rad(_uniform(r.crossing_deg, (n, s), rng, like))
    relative = {  # the target's course minus ours, by kind
        EncounterKind.head_on: math.pi + spread(r.head_on_deg),
        EncounterKind.overtaking: spread(r.overtaking_deg),
        EncounterKind.crossing_give_way: crossing,  # from starboard, heading to our port side
        EncounterKind.crossing_stand_on: -crossing,
    }
    ratio = _uniform(r.speed_ratio, (n, s), rng, like)
    slow = _uniform(r.overtaken_speed_ratio, (n, s), rng, like)
    course_offset = torch.zeros(n, s, dtype=like.dtype, device=like.device)
    for index, name in enumerate(kinds):
        course_offset = torch.where(kind == index, relative[name], course_offset)
        if name == EncounterKind.overtaking:
            ratio = torch.where(kind == index, slow, ratio)
    course = _wrap(own_heading_rad[:, None] + course_offset)
    speed = ratio * own_speed
    tcpa = _uniform(r.tcpa_steps, (n, s), rng, like)
    dcpa = _uniform(r.dcpa_cells, (n, s), rng, like)
    side = torch.where(torch.rand(n, s, generator=rng, device=like.device) < 0.5, -1.0, 1.0)

    own_direction = torch.stack([torch.cos(own_heading_rad), torch.sin(own_heading_rad)], -1)
    ships = Ships(torch.zeros(n, s, 2, dtype=like.dtype, device=like.device), course, speed, mask)
    closing = ships.velocity() - (own_speed * own_direction)[:, None, :]  # [N, S, 2]
    across = torch.stack([-closing[..., 1], closing[..., 0]], -1)
    across = across / torch.linalg.vector_norm(across, dim=-1, keepdim=True).clamp_min(1e-9)
    # relative position at the CPA: dcpa across the relative motion; back-traced by tcpa steps
    at_cpa = (side * dcpa)[..., None] * across
    ships.position = own_start[:, None, :] + at_cpa - tcpa[..., None] * closing
    return ships, kind


def encounter_codes(
    own_position: torch.Tensor, own_course_rad: torch.Tensor, ships: Ships, cfg: EncounterConfig
) -> torch.Tensor:
    """The :class:`usv_rl.encounters.Encounter` code [N, S] of each ship for each boat."""
    n, s = ships.mask.shape
    own = own_position[:, None, :].expand(n, s, 2).reshape(-1, 2)
    course = own_course_rad[:, None].expand(n, s).reshape(-1)
    codes = classify(own, course, ships.position.reshape(-1, 2), ships.course_rad.reshape(-1), cfg)
    return codes.reshape(n, s)


# ----------------------------------------------------------------------------------------------
# Motion
# ----------------------------------------------------------------------------------------------


def advance(
    position: torch.Tensor, course_rad: torch.Tensor, speed: torch.Tensor, steps: float = 1.0
) -> torch.Tensor:
    """Positions [N, S, 2] after ``steps`` steps on straight courses [N, S] at ``speed`` [N, S]."""
    heading = torch.stack([torch.cos(course_rad), torch.sin(course_rad)], dim=-1)
    return position + (speed * steps)[..., None] * heading


def route_waypoints(ships: Ships, route: RouteConfig, rng: torch.Generator) -> torch.Tensor:
    """Waypoints [N, S, legs, 2] of :class:`RouteConfig` routes from the ships' starts: the
    end of each leg (none for ``legs=1``, a straight line)."""
    position, course = ships.position, ships.course_rad
    points = []
    for leg in range(route.legs if route.legs > 1 else 0):
        if leg > 0:  # the turn at the end of the previous leg
            course = course + torch.deg2rad(_uniform(route.turn_deg, course.shape, rng, course))
        heading = torch.stack([torch.cos(course), torch.sin(course)], dim=-1)
        position = position + (ships.speed * route.leg_steps)[..., None] * heading
        points.append(position)
    if not points:
        return position.new_zeros(*position.shape[:2], 0, 2)
    return torch.stack(points, dim=2)


def follow_routes(
    ships: Ships, waypoints: torch.Tensor, leg: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """One step along the routes: positions [N, S, 2], courses [N, S] and the index [N, S] of
    each ship's next waypoint (``waypoints.shape[2]``: past the last, holding its course)."""
    count = waypoints.shape[2]
    on_route = leg < count
    if count == 0 or not bool(on_route.any()):
        return advance(ships.position, ships.course_rad, ships.speed), ships.course_rad, leg
    index = leg.clamp(max=count - 1)[..., None, None].expand(-1, -1, 1, 2)
    target = torch.gather(waypoints, 2, index).squeeze(2)
    offset = target - ships.position
    course = torch.where(on_route, torch.atan2(offset[..., 1], offset[..., 0]), ships.course_rad)
    arrives = on_route & (torch.linalg.vector_norm(offset, dim=-1) <= ships.speed)
    moved = advance(ships.position, course, ships.speed)
    position = torch.where(arrives[..., None], target, moved)
    return position, course, leg + arrives.long()


def give_way_turns(
    ships: Ships,
    turned: torch.Tensor,
    own_position: torch.Tensor,
    own_velocity: torch.Tensor,
    cfg: TrafficConfig,
) -> tuple[torch.Tensor, torch.Tensor]:
    """New courses [N, S] and turned flags [N, S] of :class:`GiveWayConfig`: a ship that has
    not turned yet, is the give-way vessel to the own ship (its own classification of the own
    ship: head-on, overtaking, or crossing from its starboard side) and would close within
    ``dcpa_cells`` inside ``tcpa_steps`` turns ``turn_deg`` to starboard."""
    g = cfg.give_way
    n, s = ships.mask.shape
    own_course = torch.atan2(own_velocity[:, 1], own_velocity[:, 0])
    target_view = classify(
        ships.position.reshape(-1, 2),
        ships.course_rad.reshape(-1),
        own_position[:, None, :].expand(n, s, 2).reshape(-1, 2),
        own_course[:, None].expand(n, s).reshape(-1),
        cfg.encounter,
    ).reshape(n, s)
    gives_way = (
        (target_view == Encounter.head_on)
        | (target_view == Encounter.overtaking)
        | (target_view == Encounter.crossing_give_way)
    )
    dcpa, tcpa = closest_approach(
        ships.position.reshape(-1, 2),
        ships.velocity().reshape(-1, 2),
        own_position[:, None, :].expand(n, s, 2).reshape(-1, 2),
        own_velocity[:, None, :].expand(n, s, 2).reshape(-1, 2),
    )
    risky = (dcpa.reshape(n, s) < g.dcpa_cells) & (tcpa.reshape(n, s) > 0)
    risky &= tcpa.reshape(n, s) <= g.tcpa_steps
    turn = ships.mask & ~turned & gives_way & risky
    course = torch.where(turn, _wrap(ships.course_rad - math.radians(g.turn_deg)), ships.course_rad)
    return course, turned | turn


def step_distances(
    own0: torch.Tensor, own1: torch.Tensor, ship0: torch.Tensor, ship1: torch.Tensor
) -> torch.Tensor:
    """The least distance [N, S] between the own ship and each target during one step, both
    moving straight and uniformly from ``own0`` [N, 2] / ``ship0`` [N, S, 2] to ``own1`` /
    ``ship1``: the distance from the origin to the segment of their relative motion."""
    start = (own0[:, None, :] - ship0).reshape(-1, 2)
    end = (own1[:, None, :] - ship1).reshape(-1, 2)
    return segment_point_distance(start, end, torch.zeros_like(start)).reshape(ship0.shape[:2])


# ----------------------------------------------------------------------------------------------
# Sensing
# ----------------------------------------------------------------------------------------------


def beam_directions(heading_rad: torch.Tensor, n_rays: int) -> torch.Tensor:
    """Unit vectors [N, n_rays, 2] of beams at heading + 2 pi j / n_rays (the sensor's beams)."""
    steps = torch.arange(n_rays, dtype=heading_rad.dtype, device=heading_rad.device)
    angle = heading_rad[:, None] + steps * (2.0 * math.pi / n_rays)
    return torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1)


def beam_ship_hits(
    origin: torch.Tensor,
    heading_rad: torch.Tensor,
    centers: torch.Tensor,
    radius: torch.Tensor | float,
    mask: torch.Tensor,
    n_rays: int,
    max_range: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Exact range [N, n_rays] along each beam to the first ship disc, clipped to ``max_range``
    (0 on every beam from inside a disc; ``max_range`` where no ship is hit), and the index
    [N, n_rays] of the ship each beam hit (-1: none within range).

    Beam ``o + t d`` meets the disc ``|p - c| = r`` where ``t^2 + 2 b t + q = 0`` with
    ``b = (o - c) . d`` and ``q = |o - c|^2 - r^2``: the nearer root ``-b - sqrt(b^2 - q)``
    when it is real and not behind the origin.
    """
    n = origin.shape[0]
    full = torch.full((n, n_rays), max_range, dtype=origin.dtype, device=origin.device)
    none = torch.full((n, n_rays), -1, dtype=torch.int64, device=origin.device)
    if centers.shape[1] == 0:  # no ships at all
        return full, none
    # only the boats with a ship within range need the beams (most have none, most steps)
    distance = torch.linalg.vector_norm(origin[:, None, :] - centers, dim=-1)
    seen = ((distance <= max_range + radius) & mask).any(dim=-1)
    rows = seen.nonzero().squeeze(-1)
    if len(rows) == 0:
        return full, none
    if len(rows) < n:
        radius = radius[rows] if torch.is_tensor(radius) and radius.ndim else radius
        some, index = beam_ship_hits(
            origin[rows], heading_rad[rows], centers[rows], radius, mask[rows], n_rays, max_range
        )
        return full.index_copy(0, rows, some), none.index_copy(0, rows, index)
    direction = beam_directions(heading_rad, n_rays)  # [N, R, 2]
    offset = origin[:, None, :] - centers  # [N, S, 2]
    # b [N, R, S], written out: an einsum over a 2-long axis is a slow batched matmul
    b = (
        direction[..., 0, None] * offset[:, None, :, 0]
        + direction[..., 1, None] * offset[:, None, :, 1]
    )
    q = (offset * offset).sum(-1) - radius * radius  # [N, S]
    discriminant = b * b - q[:, None, :]
    nearer = -b - torch.sqrt(discriminant.clamp_min(0.0))
    hit = (discriminant >= 0) & (nearer >= 0) & mask[:, None, :]
    t = torch.where(hit, nearer, max_range)
    inside = (q <= 0) & mask  # [N, S]
    t = torch.where(inside[:, None, :], 0.0, t)
    best, index = t.min(dim=-1)
    index = torch.where(best < max_range, index, -1)
    return best.clamp_max(max_range), index


def beam_radial_speeds(
    heading_rad: torch.Tensor, ship_velocity: torch.Tensor, index: torch.Tensor, n_rays: int
) -> torch.Tensor:
    """Per beam [N, n_rays], the speed (cells per step) along the beam of the ship it hit
    (positive: moving away from the own ship), 0 where it hit no ship (the rectangles do not
    move); ``index`` from :func:`beam_ship_hits`, -1 for no ship."""
    direction = beam_directions(heading_rad, n_rays)
    velocity = torch.gather(
        ship_velocity, 1, index.clamp_min(0)[..., None].expand(-1, -1, 2)
    )  # [N, R, 2]
    return torch.where(index >= 0, (velocity * direction).sum(-1), 0.0)


NEAREST_FEATURES = 6  # distance, bearing, relative course, speed, dcpa, tcpa


def nearest_ships(
    own_position: torch.Tensor,
    own_heading_rad: torch.Tensor,
    own_velocity: torch.Tensor,
    ships: Ships,
    k: int,
    horizon_steps: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The ``k`` ships of highest collision risk [N, k, 6] and which rows are ships [N, k].

    Risk orders by the least distance within ``horizon_steps`` on straight courses (the DCPA
    when the closest approach is inside the horizon, else the distance now or at the horizon).
    Features, in cells, radians and cells per step: distance, bearing from the bow (positive to
    port), the ship's course minus our heading, its speed, DCPA, TCPA (steps)."""
    n, s = ships.mask.shape
    offset = ships.position - own_position[:, None, :]
    velocity = ships.velocity()
    closing = velocity - own_velocity[:, None, :]
    dcpa, tcpa = closest_approach(
        own_position[:, None, :].expand(n, s, 2).reshape(-1, 2),
        own_velocity[:, None, :].expand(n, s, 2).reshape(-1, 2),
        ships.position.reshape(-1, 2),
        velocity.reshape(-1, 2),
    )
    dcpa, tcpa = dcpa.reshape(n, s), tcpa.reshape(n, s)
    t = tcpa.clamp(0.0, horizon_steps)
    risk = torch.linalg.vector_norm(offset + closing * t[..., None], dim=-1)
    risk = torch.where(ships.mask, risk, math.inf)
    distance = torch.linalg.vector_norm(offset, dim=-1)
    bearing = _wrap(torch.atan2(offset[..., 1], offset[..., 0]) - own_heading_rad[:, None])
    course = _wrap(ships.course_rad - own_heading_rad[:, None])
    features = torch.stack([distance, bearing, course, ships.speed, dcpa, tcpa], dim=-1)
    if s < k:  # pad to k rows
        pad = torch.zeros(n, k - s, NEAREST_FEATURES, dtype=features.dtype, device=features.device)
        features = torch.cat([features, pad], dim=1)
        inf = torch.full((n, k - s), math.inf, dtype=risk.dtype, device=risk.device)
        risk = torch.cat([risk, inf], dim=1)
    order = risk.argsort(dim=1)[:, :k]
    chosen = torch.gather(features, 1, order[..., None].expand(-1, -1, NEAREST_FEATURES))
    present = torch.gather(torch.isfinite(risk), 1, order)
    return torch.where(present[..., None], chosen, 0.0), present


def hits_ship(
    position: torch.Tensor, centers: torch.Tensor, radius: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """True [N] where the boat at ``position`` [N, 2] is inside (or on) a ship's disc."""
    distance = torch.linalg.vector_norm(position[:, None, :] - centers, dim=-1)
    return ((distance <= radius) & mask).any(dim=-1)
