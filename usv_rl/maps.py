"""Maps: the `Map` record, what makes one valid (geometry, reachability), files, tensor padding.

Where an env's maps come from (a config's inline or file map, a pool of random maps) is
:mod:`usv_rl.map_config`.

Coordinates are in cells (x east, y north); obstacles are axis-aligned rectangles
`(x_min, y_min, x_max, y_max)`. A map is solvable when the goal cell is reachable from the start
cell on the occupancy grid (8-connected without corner cutting, i.e. 4-connected reachability).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.ndimage
import torch
import yaml

from usv_rl.errors import UsvConfigError

REQUIRED_KEYS = ("size", "cell_size_m", "start", "goal", "obstacles")
OPTIONAL_KEYS = ("start_heading_deg", "name")
MAP_KEYS = REQUIRED_KEYS + OPTIONAL_KEYS
MAP_SUFFIXES = (".json", ".yaml", ".yml")
# The largest maps the planners and the env are sized for: a 2048-cell side is a 16M-cell grid
# for A*, 500 rectangles a 2000-corner visibility graph for the exact shortest path.
MAX_SIDE_CELLS = 2048
MAX_OBSTACLES = 500
# 4-connected structuring element: reachability with 8 moves and no corner cutting.
CROSS = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], dtype=bool)


@dataclass(frozen=True)
class Map:
    """One static scenario: map size, start, goal and rectangular obstacles (all in cells)."""

    size: tuple[int, int]
    cell_size_m: float
    start: tuple[float, float]
    goal: tuple[float, float]
    obstacles: tuple[tuple[float, float, float, float], ...]
    start_heading_deg: float | None = None
    name: str = ""

    def start_heading_rad(self) -> float:
        """Initial heading in radians: the configured one, or pointing from start to goal."""
        if self.start_heading_deg is not None:
            return math.radians(self.start_heading_deg)
        return math.atan2(self.goal[1] - self.start[1], self.goal[0] - self.start[0])

    def to_dict(self) -> dict[str, Any]:
        """Plain dict with exactly the map-file keys (round-trips through `map_from_dict`)."""
        return {
            "name": self.name,
            "size": list(self.size),
            "cell_size_m": self.cell_size_m,
            "start": list(self.start),
            "goal": list(self.goal),
            "start_heading_deg": self.start_heading_deg,
            "obstacles": [list(rect) for rect in self.obstacles],
        }


# ----------------------------------------------------------------------------------------------
# Value checks
# ----------------------------------------------------------------------------------------------


def plain_value(value: Any) -> Any:
    """Lists/tuples/ListConfigs/arrays as nested Python lists, for error messages."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Sequence) and not isinstance(value, str | bytes):
        return [plain_value(v) for v in value]
    return value


def _is_number(value: Any) -> bool:
    """True for finite ints/floats (numpy scalars included); bools are not numbers."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        return False
    return math.isfinite(float(value))


def _number(value: Any, where: str) -> float:
    """A finite number as float, or a one-line error naming `where`."""
    if not _is_number(value):
        raise UsvConfigError(f"{where}: {plain_value(value)!r} is not a number")
    return float(value)


def _numbers(value: Any, length: int, where: str) -> list[float]:
    """A sequence of exactly `length` finite numbers as floats."""
    is_seq = isinstance(value, Sequence | np.ndarray) and not isinstance(value, str | bytes)
    if not is_seq:
        raise UsvConfigError(f"{where}: {plain_value(value)!r} is not a list of {length} numbers")
    if len(value) != length:
        raise UsvConfigError(
            f"{where}: {plain_value(value)} must have {length} values, got {len(value)}"
        )
    return [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]


def checked_size(value: Any, where: str) -> tuple[int, int]:
    """(W, H) as positive integers of at most MAX_SIDE_CELLS."""
    nums = _numbers(value, 2, where)
    for i, v in enumerate(nums):
        if v <= 0 or v != int(v):
            raise UsvConfigError(
                f"{where}[{i}]: {plain_value(value[i])} must be a positive integer"
            )
        if v > MAX_SIDE_CELLS:
            raise UsvConfigError(
                f"{where}[{i}]: {plain_value(value[i])} cells is more than the {MAX_SIDE_CELLS}"
                " a map side may have"
            )
    return int(nums[0]), int(nums[1])


def _inside(point: Sequence[float], size: tuple[int, int]) -> bool:
    """True when the point's cell (floor x, floor y) is on the grid."""
    return 0.0 <= point[0] < size[0] and 0.0 <= point[1] < size[1]


def _point(value: Any, size: tuple[int, int], where: str) -> tuple[float, float]:
    """A start/goal point that lies on the map."""
    x, y = _numbers(value, 2, where)
    if not _inside((x, y), size):
        raise UsvConfigError(
            f"{where}: {plain_value(value)} is outside the {size[0]}x{size[1]} map"
        )
    return x, y


def _rect(value: Any, size: tuple[int, int], where: str) -> tuple[float, float, float, float]:
    """An obstacle rectangle with min <= max that lies within [0, W] x [0, H]."""
    x_min, y_min, x_max, y_max = _numbers(value, 4, where)
    if x_min > x_max:
        raise UsvConfigError(f"{where}: x_min {x_min} > x_max {x_max}")
    if y_min > y_max:
        raise UsvConfigError(f"{where}: y_min {y_min} > y_max {y_max}")
    if x_min < 0 or y_min < 0 or x_max > size[0] or y_max > size[1]:
        raise UsvConfigError(
            f"{where}: {plain_value(value)} is outside the {size[0]}x{size[1]} map"
        )
    return x_min, y_min, x_max, y_max


def checked_clearance(value: Any, where: str) -> float:
    """Obstacle inflation in cells, >= 0."""
    clearance = _number(value, where)
    if clearance < 0:
        raise UsvConfigError(f"{where}: {clearance} must be >= 0")
    return clearance


def _fmt_point(point: Sequence[float]) -> str:
    """Point as `[x, y]` for messages."""
    return f"[{point[0]:g}, {point[1]:g}]"


# ----------------------------------------------------------------------------------------------
# Building, validating, loading
# ----------------------------------------------------------------------------------------------


def map_from_dict(data: Mapping[str, Any], *, where: str = "map") -> Map:
    """Build a `Map` from map-file keys, checking keys, types and geometry (not reachability)."""
    if not isinstance(data, Mapping):
        raise UsvConfigError(f"{where}: expected a mapping of map keys, got {type(data).__name__}")
    for key in data:
        if key not in MAP_KEYS:
            raise UsvConfigError(f"{where}.{key}: unknown key (allowed: {', '.join(MAP_KEYS)})")
    for key in REQUIRED_KEYS:
        if key not in data:
            raise UsvConfigError(f"{where}.{key}: missing required key")

    size = checked_size(data["size"], f"{where}.size")
    cell_size_m = _number(data["cell_size_m"], f"{where}.cell_size_m")
    if cell_size_m <= 0:
        raise UsvConfigError(f"{where}.cell_size_m: {cell_size_m} must be > 0")
    start = _point(data["start"], size, f"{where}.start")
    goal = _point(data["goal"], size, f"{where}.goal")

    raw_obstacles = data["obstacles"]
    if raw_obstacles is None:
        raw_obstacles = []
    if not isinstance(raw_obstacles, Sequence) or isinstance(raw_obstacles, str | bytes):
        raise UsvConfigError(
            f"{where}.obstacles: {plain_value(raw_obstacles)!r} is not a list of rectangles"
        )
    if len(raw_obstacles) > MAX_OBSTACLES:
        raise UsvConfigError(
            f"{where}.obstacles: {len(raw_obstacles)} rectangles is more than the"
            f" {MAX_OBSTACLES} a map may have"
        )
    obstacles = tuple(
        _rect(rect, size, f"{where}.obstacles[{i}]") for i, rect in enumerate(raw_obstacles)
    )

    heading = data.get("start_heading_deg")
    if heading is not None:
        heading = _number(heading, f"{where}.start_heading_deg")
    name = data.get("name") or ""
    if not isinstance(name, str):
        raise UsvConfigError(f"{where}.name: {name!r} is not a string")
    return Map(size, cell_size_m, start, goal, obstacles, heading, name)


def occupancy_grid(m: Map, clearance_cells: float) -> np.ndarray:
    """Bool [W, H]: True where the cell centre is in a closed rectangle inflated by clearance."""
    width, height = m.size
    centres_x = np.arange(width, dtype=np.float64) + 0.5
    centres_y = np.arange(height, dtype=np.float64) + 0.5
    grid = np.zeros((width, height), dtype=bool)
    for x_min, y_min, x_max, y_max in m.obstacles:
        in_x = (centres_x >= x_min - clearance_cells) & (centres_x <= x_max + clearance_cells)
        in_y = (centres_y >= y_min - clearance_cells) & (centres_y <= y_max + clearance_cells)
        grid |= in_x[:, None] & in_y[None, :]
    return grid


def cell_of(point: Sequence[float]) -> tuple[int, int]:
    """Grid cell (floor x, floor y) of a point."""
    return math.floor(point[0]), math.floor(point[1])


def is_reachable(m: Map, clearance_cells: float) -> bool:
    """True when the goal cell is reachable from the start cell (8 moves, no corner cutting)."""
    free = ~occupancy_grid(m, clearance_cells)
    start, goal = cell_of(m.start), cell_of(m.goal)
    if not (free[start] and free[goal]):
        return False
    labels, _ = scipy.ndimage.label(free, structure=CROSS)
    return bool(labels[start] == labels[goal])


def in_inflated(point: Sequence[float], rect: Sequence[float], clearance: float) -> bool:
    """True when the point lies in the closed rectangle inflated by `clearance`."""
    x_min, y_min, x_max, y_max = rect
    return (
        x_min - clearance <= point[0] <= x_max + clearance
        and y_min - clearance <= point[1] <= y_max + clearance
    )


def _covering_obstacle(point: Sequence[float], m: Map, clearance: float) -> int | None:
    """Index of the first obstacle whose inflated rectangle contains the point, else None."""
    for i, rect in enumerate(m.obstacles):
        if in_inflated(point, rect, clearance):
            return i
    return None


def validate_map(m: Map, *, clearance_cells: float, where: str = "map") -> None:
    """Check start/goal are clear of inflated obstacles and the goal is reachable from the start."""
    clearance = checked_clearance(clearance_cells, f"{where}.clearance_cells")
    for key, point in (("start", m.start), ("goal", m.goal)):
        hit = _covering_obstacle(point, m, clearance)
        if hit is not None:
            raise UsvConfigError(
                f"{where}.{key}: {_fmt_point(point)} is inside {where}.obstacles[{hit}] "
                f"{list(m.obstacles[hit])} inflated by clearance {clearance:g}"
            )
    grid = occupancy_grid(m, clearance)
    for key, point in (("start", m.start), ("goal", m.goal)):
        if grid[cell_of(point)]:
            raise UsvConfigError(
                f"{where}.{key}: {_fmt_point(point)} lies in blocked grid cell {cell_of(point)} "
                f"at clearance {clearance:g}"
            )
    if not is_reachable(m, clearance):
        raise UsvConfigError(
            f"{where}.goal: {_fmt_point(m.goal)} is unreachable from start "
            f"{_fmt_point(m.start)} at clearance {clearance:g}"
        )


def _read_map_file(path: Path) -> Any:
    """Parsed JSON/YAML content of a map file."""
    if path.is_dir():
        raise UsvConfigError(f"map.path: {str(path)!r} is a folder, not a map file")
    if path.suffix.lower() not in MAP_SUFFIXES:
        raise UsvConfigError(
            f"map.path: {str(path)!r} must end in one of {', '.join(MAP_SUFFIXES)}"
        )
    if not path.is_file():
        raise UsvConfigError(f"map.path: file not found: {str(path)!r}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise UsvConfigError(
            f"map.path: {str(path)!r} is not UTF-8 text (byte {err.start}: {err.reason})"
        ) from None
    try:
        if path.suffix.lower() == ".json":
            return json.loads(text)
        return yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as err:
        first_line = str(err).strip().splitlines()[0]
        raise UsvConfigError(f"map.path: cannot parse {str(path)!r}: {first_line}") from err


def load_map(path: str | Path, *, clearance_cells: float) -> Map:
    """Load and fully validate a JSON/YAML map file; an empty name becomes the file stem."""
    path = Path(path)
    data = _read_map_file(path)
    try:
        m = map_from_dict(data, where="map")
        if not m.name:
            m = Map(
                m.size, m.cell_size_m, m.start, m.goal, m.obstacles, m.start_heading_deg, path.stem
            )
        validate_map(m, clearance_cells=clearance_cells, where="map")
    except UsvConfigError as err:
        raise UsvConfigError(f"{err} (in {str(path)!r})") from err
    return m


# ----------------------------------------------------------------------------------------------
# Tensors
# ----------------------------------------------------------------------------------------------


def stack_obstacles(
    maps: Sequence[Map], max_obstacles: int | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Obstacles padded to [P, K, 4] float32 plus a [P, K] bool mask (padding: zeros, False)."""
    most = max((len(m.obstacles) for m in maps), default=0)
    if max_obstacles is None:
        k = max(most, 1)
    else:
        if max_obstacles < 1:
            raise UsvConfigError(f"max_obstacles: {max_obstacles} must be >= 1")
        k = max_obstacles
    rects = torch.zeros((len(maps), k, 4), dtype=torch.float32)
    mask = torch.zeros((len(maps), k), dtype=torch.bool)
    for p, m in enumerate(maps):
        count = len(m.obstacles)
        if count > k:
            raise UsvConfigError(
                f"map.obstacles: map {m.name!r} has {count} obstacles > max_obstacles {k}"
            )
        if count:
            rects[p, :count] = torch.tensor(m.obstacles, dtype=torch.float32)
            mask[p, :count] = True
    return rects, mask
