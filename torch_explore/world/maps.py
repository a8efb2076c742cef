"""Ground-truth maps: seeded maze and unstructured generators, ROS YAML and image loaders.

A :class:`GridMap` carries an `H x W` bool tensor of occupied cells with its resolution and
origin (DESIGN.md's convention: row 0 is the smallest ``y``). Image files have row 0 at the
top (largest ``y``); the loaders flip them.

The built-in generators follow the paper's two environments (Section 5.1, Figs. 3-4):

* :func:`maze`: about 9 m x 6 m of indoor corridors and rooms, walls 0.1 m thick;
* :func:`unstructured`: about 9 m x 7 m of forest-like scattered obstacles of varied size.

Both are walled, use 0.05 m cells by default, and every free cell is reachable from every other
(4-connected): the generators check it and fill any free pocket that is cut off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import torch
import yaml
from PIL import Image, UnidentifiedImageError
from scipy import ndimage

from torch_explore._checks import (
    check_origin,
    check_positive,
    check_positive_int,
    check_seed,
    check_tensor,
)
from torch_explore.exceptions import InvalidValueError, MapFileError, OutOfMapError
from torch_explore.world.grid import OccupancyGrid, cell_to_world, world_to_cell

__all__ = [
    "MAX_MAP_PIXELS",
    "GridMap",
    "maze",
    "unstructured",
    "load_ros_map",
    "load_image_map",
    "load_map",
    "floor_plan",
    "BUILTIN_MAPS",
    "FLOOR_PLANS",
    "UNKNOWN_PIXEL",
    "load_ros_belief",
    "save_ros_map",
]

_FOUR = ndimage.generate_binary_structure(2, 1)


@dataclass(frozen=True, eq=False)
class GridMap:
    """A ground-truth occupancy map.

    Args:
        occupied: `H x W` bool tensor, True where a cell is an obstacle.
        resolution: cell size in metres.
        origin: world ``(x, y)`` of the outer corner of cell ``(0, 0)``.
        name: a label used in figures and summaries.
        start: an optional designated start position ``(x, y)`` in metres (for example the
            marker of a data set's image); ``None`` when the map has none.

    Example:
        >>> m = maze(seed=0)
        >>> m.occupied.shape
        torch.Size([120, 180])
        >>> bool(m.is_free(m.random_free_position(seed=1)))
        True
    """

    occupied: torch.Tensor
    resolution: float = 0.05
    origin: tuple[float, float] = (0.0, 0.0)
    name: str = "map"
    start: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        check_tensor(
            "occupied",
            self.occupied,
            trailing=(None, None),
            min_ndim=2,
            expected="H x W",
            kind="bool",
        )
        if self.occupied.ndim != 2:
            raise InvalidValueError(
                f"occupied of a GridMap must be H x W, got {self.occupied.ndim} dimensions "
                "(stack maps with GridMap.stack for a batch)"
            )
        object.__setattr__(self, "resolution", check_positive("resolution", self.resolution))
        object.__setattr__(self, "origin", check_origin("origin", self.origin))
        if self.start is not None:
            object.__setattr__(self, "start", check_origin("start", self.start))

    def __setstate__(self, state: dict) -> None:
        """Unpickling (``torch.load``, ``weights_only`` or not) runs the constructor's checks:
        a crafted file is refused when it is loaded, not met later."""
        for name, value in state.items():
            object.__setattr__(self, name, value)
        self.__post_init__()

    def __repr__(self) -> str:
        """A summary, not the tensor: name, size in cells and metres, geometry, obstacles."""
        h, w = self.occupied.shape
        share = float(self.occupied.float().mean()) if h * w else 0.0
        return (f"GridMap({self.name!r}, {h} x {w} cells = {w * self.resolution:g} x "
                f"{h * self.resolution:g} m, resolution={self.resolution:g}, "
                f"origin={self.origin}, obstacles {100 * share:.1f} %"
                + (f", start={self.start}" if self.start is not None else "") + ")")  # fmt: skip

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``."""
        return (int(self.occupied.shape[0]), int(self.occupied.shape[1]))

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` in metres."""
        h, w = self.shape
        ox, oy = self.origin
        return (ox, ox + w * self.resolution, oy, oy + h * self.resolution)

    @property
    def free(self) -> torch.Tensor:
        """`H x W` bool: free cells."""
        return ~self.occupied

    def unknown_grid(self, dtype: torch.dtype = torch.float32) -> OccupancyGrid:
        """An all-unknown :class:`OccupancyGrid` with this map's geometry."""
        return OccupancyGrid.unknown(
            self.shape, self.resolution, self.origin, dtype=dtype, device=self.occupied.device
        )

    def contains(self, points: torch.Tensor) -> torch.Tensor:
        """`...` bool: the points `... x 2` (metres) lie inside the map."""
        x0, x1, y0, y1 = self.extent
        return (
            (points[..., 0] >= x0)
            & (points[..., 0] < x1)
            & (points[..., 1] >= y0)
            & (points[..., 1] < y1)
        )

    def is_free(self, points: torch.Tensor) -> torch.Tensor:
        """`...` bool: the points `... x 2` (metres) lie inside the map in a free cell."""
        inside = self.contains(points)
        rc = world_to_cell(points, self.resolution, self.origin)
        h, w = self.shape
        r = rc[..., 0].clamp(0, h - 1)
        c = rc[..., 1].clamp(0, w - 1)
        return inside & ~self.occupied[r, c]

    def check_free(self, name: str, point: torch.Tensor) -> None:
        """Raise :class:`OutOfMapError` unless every point `... x 2` lies in a free cell."""
        if not bool(self.contains(point).all()):
            x0, x1, y0, y1 = self.extent
            raise OutOfMapError(
                f"{name} must lie inside the map x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g}) "
                f"metres, got {point.tolist()}"
            )
        if not bool(self.is_free(point).all()):
            raise OutOfMapError(f"{name} must lie in a free cell, got {point.tolist()}")

    def random_free_positions(
        self, n: int, seed: int | torch.Generator, dtype: torch.dtype = torch.float32
    ) -> torch.Tensor:
        """Centres of ``n`` free cells drawn uniformly (with replacement) from a seed.

        Args:
            n: number of positions.
            seed: an int seed or a ``torch.Generator``.
            dtype: floating dtype of the result.

        Returns:
            `n x 2` tensor of ``(x, y)`` in metres.
        """
        check_positive_int("n", n, minimum=0)
        if not isinstance(seed, torch.Generator):
            seed = torch.Generator().manual_seed(check_seed("seed", seed))
        gen = seed
        cells = torch.nonzero(self.free.cpu())
        if cells.shape[0] == 0:
            raise InvalidValueError(f"map {self.name!r} has no free cell to start from")
        pick = torch.randint(cells.shape[0], (n,), generator=gen)
        return cell_to_world(cells[pick], self.resolution, self.origin, dtype).to(
            self.occupied.device
        )

    def random_free_position(
        self, seed: int | torch.Generator, dtype: torch.dtype = torch.float32
    ) -> torch.Tensor:
        """The centre of one free cell drawn from a seed: a `2` tensor ``(x, y)``."""
        return self.random_free_positions(1, seed, dtype)[0]

    def is_connected(self) -> bool:
        """True when the free cells form one 4-connected component."""
        _, count = ndimage.label(self.free.cpu().numpy(), structure=_FOUR)
        return count <= 1

    @staticmethod
    def stack(maps: list[GridMap]) -> torch.Tensor:
        """`B x H x W` occupied tensor of maps with equal size, resolution and origin."""
        if not maps:
            raise InvalidValueError("stack needs at least one map")
        ref = maps[0]
        for m in maps[1:]:
            if m.shape != ref.shape or m.resolution != ref.resolution or m.origin != ref.origin:
                raise InvalidValueError(
                    f"maps to stack must share shape, resolution and origin: {ref.name!r} is "
                    f"{ref.shape} at {ref.resolution} m, {m.name!r} is {m.shape} at "
                    f"{m.resolution} m"
                )
        return torch.stack([m.occupied for m in maps])


# ---------------------------------------------------------------------- generators


def _keep_largest_free_component(occ: np.ndarray) -> np.ndarray:
    labels, count = ndimage.label(~occ, structure=_FOUR)
    if count <= 1:
        return occ
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return labels != int(np.argmax(sizes))


def _border(occ: np.ndarray, wall: int) -> None:
    occ[:wall, :] = True
    occ[-wall:, :] = True
    occ[:, :wall] = True
    occ[:, -wall:] = True


def maze(
    seed: int = 0,
    width: float = 9.0,
    height: float = 6.0,
    resolution: float = 0.05,
    cell_size: float = 0.75,
    wall_thickness: float = 0.1,
    loop_fraction: float = 0.15,
    num_rooms: int = 3,
) -> GridMap:
    """A walled indoor maze of corridors and rooms (the paper's Fig. 3 environment).

    A lattice of square maze cells (``cell_size`` apart, walls ``wall_thickness`` thick) is
    carved into a spanning tree by a seeded randomized depth-first search; then
    ``loop_fraction`` of the remaining inner walls are removed to create loops, and
    ``num_rooms`` blocks of 2 x 2 maze cells are opened into rooms.

    Args:
        seed: the random seed; the same seed gives the same map.
        width: map width (x) in metres.
        height: map height (y) in metres.
        resolution: cell size in metres.
        cell_size: pitch of the maze lattice in metres (corridor width + wall).
        wall_thickness: wall thickness in metres.
        loop_fraction: fraction of the walls left by the spanning tree that are removed.
        num_rooms: number of 2 x 2 rooms.

    Returns:
        The :class:`GridMap`, named ``"maze"``.
    """
    res = check_positive("resolution", resolution)
    rng = np.random.default_rng(check_seed("seed", seed))
    w_cells = round(width / res)
    h_cells = round(height / res)
    t = max(1, round(wall_thickness / res))
    nx = max(1, int((width - wall_thickness) // cell_size))
    ny = max(1, int((height - wall_thickness) // cell_size))
    xs = np.round(np.linspace(0, w_cells - t, nx + 1)).astype(int)  # wall start columns
    ys = np.round(np.linspace(0, h_cells - t, ny + 1)).astype(int)  # wall start rows
    occ = np.zeros((h_cells, w_cells), dtype=bool)
    for x in xs:
        occ[:, x : x + t] = True
    for y in ys:
        occ[y : y + t, :] = True

    # walls between neighbouring maze cells: ("v", i, j) between (i, j) and (i, j+1);
    # ("h", i, j) between (i, j) and (i+1, j)
    def open_wall(kind: str, i: int, j: int) -> None:
        if kind == "v":
            x = xs[j + 1]
            occ[ys[i] + t : ys[i + 1], x : x + t] = False
        else:
            y = ys[i + 1]
            occ[y : y + t, xs[j] + t : xs[j + 1]] = False

    visited = np.zeros((ny, nx), dtype=bool)
    stack = [(int(rng.integers(ny)), int(rng.integers(nx)))]
    visited[stack[0]] = True
    opened: set[tuple[str, int, int]] = set()
    while stack:
        i, j = stack[-1]
        nbrs = [
            (a, b, wall)
            for a, b, wall in (
                (i, j + 1, ("v", i, j)),
                (i, j - 1, ("v", i, j - 1)),
                (i + 1, j, ("h", i, j)),
                (i - 1, j, ("h", i - 1, j)),
            )
            if 0 <= a < ny and 0 <= b < nx and not visited[a, b]
        ]
        if not nbrs:
            stack.pop()
            continue
        a, b, wall = nbrs[int(rng.integers(len(nbrs)))]
        visited[a, b] = True
        opened.add(wall)
        stack.append((a, b))
    walls = [("v", i, j) for i in range(ny) for j in range(nx - 1)]
    walls += [("h", i, j) for i in range(ny - 1) for j in range(nx)]
    closed = [wl for wl in walls if wl not in opened]
    for k in rng.permutation(len(closed))[: round(loop_fraction * len(closed))]:
        opened.add(closed[int(k)])
    for _ in range(num_rooms if nx > 1 and ny > 1 else 0):
        i, j = int(rng.integers(ny - 1)), int(rng.integers(nx - 1))
        occ[ys[i] + t : ys[i + 2], xs[j] + t : xs[j + 2]] = False  # 2 x 2 room, post removed
    for wl in opened:
        open_wall(*wl)
    # drop lattice posts left standing alone once every wall around them was opened
    labels, count = ndimage.label(occ, structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    occ &= ~((sizes <= t * t) & (np.arange(count + 1) > 0))[labels]
    _border(occ, t)
    occ = _keep_largest_free_component(occ)
    return GridMap(torch.from_numpy(occ), res, (0.0, 0.0), "maze")


def unstructured(
    seed: int = 0,
    width: float = 9.0,
    height: float = 7.0,
    resolution: float = 0.05,
    num_obstacles: int = 45,
    min_radius: float = 0.08,
    max_radius: float = 0.4,
    clearance: float = 0.3,
    wall_thickness: float = 0.1,
) -> GridMap:
    """A walled forest-like map of scattered obstacles of varied size (the paper's Fig. 4).

    Obstacles are discs, axis-free rectangles and ellipses whose size is drawn log-uniformly
    between ``min_radius`` and ``max_radius``; they are placed by rejection so that any two keep
    ``clearance`` metres between their bounding circles, and away from the outer wall.

    Args:
        seed: the random seed; the same seed gives the same map.
        width: map width (x) in metres.
        height: map height (y) in metres.
        resolution: cell size in metres.
        num_obstacles: how many obstacles to try to place (placement gives up after many
            rejections, so a crowded setting may place fewer).
        min_radius: smallest obstacle bounding radius in metres.
        max_radius: largest obstacle bounding radius in metres.
        clearance: minimum free gap between obstacles' bounding circles, in metres.
        wall_thickness: thickness of the outer wall in metres.

    Returns:
        The :class:`GridMap`, named ``"unstructured"``.
    """
    res = check_positive("resolution", resolution)
    rng = np.random.default_rng(check_seed("seed", seed))
    w_cells = round(width / res)
    h_cells = round(height / res)
    t = max(1, round(wall_thickness / res))
    occ = np.zeros((h_cells, w_cells), dtype=bool)
    yy, xx = np.mgrid[0:h_cells, 0:w_cells]
    cx_all = (xx + 0.5) * res
    cy_all = (yy + 0.5) * res
    placed: list[tuple[float, float, float]] = []
    tries = 0
    while len(placed) < num_obstacles and tries < 200 * num_obstacles:
        tries += 1
        r = float(np.exp(rng.uniform(math.log(min_radius), math.log(max_radius))))
        margin = wall_thickness + clearance + r
        if width - 2 * margin <= 0 or height - 2 * margin <= 0:
            break
        cx = float(rng.uniform(margin, width - margin))
        cy = float(rng.uniform(margin, height - margin))
        if any(math.hypot(cx - a, cy - b) < r + q + clearance for a, b, q in placed):
            continue
        placed.append((cx, cy, r))
        dx, dy = cx_all - cx, cy_all - cy
        shape = int(rng.integers(3))
        theta = float(rng.uniform(0, math.pi))
        u = dx * math.cos(theta) + dy * math.sin(theta)
        v = -dx * math.sin(theta) + dy * math.cos(theta)
        aspect = float(rng.uniform(0.4, 1.0))
        if shape == 0:  # disc
            mask = dx * dx + dy * dy <= r * r
        elif shape == 1:  # rotated rectangle inscribed in the bounding circle
            a = r / math.sqrt(1 + aspect * aspect)
            mask = (np.abs(u) <= a) & (np.abs(v) <= a * aspect)
        else:  # rotated ellipse
            mask = (u / r) ** 2 + (v / (r * aspect)) ** 2 <= 1.0
        occ |= mask
    _border(occ, t)
    occ = _keep_largest_free_component(occ)
    return GridMap(torch.from_numpy(occ), res, (0.0, 0.0), "unstructured")


#: The built-in generators by name, as ``--map`` accepts them.
BUILTIN_MAPS = {"maze": maze, "unstructured": unstructured}


#: The floor plans packaged with the library: the eight DRL dungeon plans of the Robust Field
#: Autonomy Lab's exploration data set (BSD-3-Clause, its licence beside the images in
#: ``torch_explore/data/maps/dungeon``), 640 x 480 px at 0.05 m (32 x 24 m) each.
FLOOR_PLANS = tuple(f"train_{i}" for i in range(1, 9))


def floor_plan(name: str) -> GridMap:
    """A packaged floor plan (:data:`FLOOR_PLANS`), loaded as the experiments load it.

    0.05 m per pixel, pixel 127 obstacle and 195 free (thresholds 0.45), the yellow block's
    centre as ``GridMap.start``.

    Args:
        name: one of :data:`FLOOR_PLANS` (``"train_1"`` ... ``"train_8"``).

    Raises:
        MapFileError: ``name`` is not a packaged plan.

    Example:
        >>> import torch_explore as te
        >>> plan = te.floor_plan("train_3")
        >>> plan.shape, plan.resolution, plan.start is not None
        ((480, 640), 0.05, True)
    """
    if name not in FLOOR_PLANS:
        raise MapFileError(f"floor plan must be one of {', '.join(FLOOR_PLANS)}, got {name!r}")
    path = resources.files("torch_explore") / "data" / "maps" / "dungeon" / f"{name}.png"
    with resources.as_file(path) as file:
        return load_image_map(file, 0.05, occupied_thresh=0.45, free_thresh=0.45,
                              start_color=(255, 216, 0), name=name)  # fmt: skip


# ---------------------------------------------------------------------- loaders

_MODES = ("trinary", "scale", "raw")


def _check_thresholds(where: str, occupied_thresh: object, free_thresh: object) -> None:
    try:
        if any(isinstance(v, bool | str) for v in (occupied_thresh, free_thresh)):
            raise TypeError("a bool or a string is not a threshold")
        occ_t, free_t = float(occupied_thresh), float(free_thresh)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise MapFileError(
            f"{where}: occupied_thresh and free_thresh must be numbers, got "
            f"{occupied_thresh!r} and {free_thresh!r}"
        ) from None
    if not (0.0 <= free_t <= 1.0 and 0.0 <= occ_t <= 1.0):
        raise MapFileError(
            f"{where}: occupied_thresh and free_thresh must lie in [0, 1], got "
            f"occupied_thresh={occ_t}, free_thresh={free_t}"
        )
    if free_t > occ_t:
        raise MapFileError(
            f"{where}: free_thresh must not exceed occupied_thresh, got free_thresh={free_t} > "
            f"occupied_thresh={occ_t}"
        )


#: The most pixels a map image may have (8192 x 8192: 410 m square at 5 cm): checked from its
#: header before it is decoded (a small file can claim, or decode to, gigabytes).
MAX_MAP_PIXELS = 1 << 26


def _read_image(path: Path) -> np.ndarray:
    """`H x W` float pixel intensities in [0, 255] (colour channels averaged, alpha dropped)."""
    if not path.is_file():
        raise MapFileError(f"{path}: map image not found")
    try:
        with Image.open(path) as img:  # (reads the header only)
            w, h = img.size
            if w * h > MAX_MAP_PIXELS:
                raise MapFileError(
                    f"{path}: the image is {w} x {h} pixels, more than MAX_MAP_PIXELS = "
                    f"{MAX_MAP_PIXELS} (8192 x 8192): crop or downsample it (a coarser "
                    "resolution)"
                )
            img.load()
            bands = img.getbands()
            arr = np.asarray(img.convert("RGBA" if "A" in bands else "RGB"), dtype=np.float64)
    except Image.DecompressionBombError as err:  # (PIL's own check, at twice its limit)
        raise MapFileError(
            f"{path}: the image is larger, more than MAX_MAP_PIXELS = {MAX_MAP_PIXELS} "
            f"(8192 x 8192; {err}): crop or downsample it (a coarser resolution)"
        ) from None
    except (UnidentifiedImageError, OSError, ValueError) as err:
        raise MapFileError(f"{path}: cannot read the map image ({err})") from None
    channels = 3 if arr.shape[-1] == 4 else arr.shape[-1]
    gray = arr[..., :channels].mean(axis=-1)
    if gray.ndim != 2 or gray.size == 0:
        raise MapFileError(f"{path}: the map image is empty")
    return gray


def load_image_map(
    path: str | Path,
    resolution: float,
    origin: tuple[float, float] = (0.0, 0.0),
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
    negate: bool = False,
    mode: str = "trinary",
    unknown_as_occupied: bool = True,
    start_color: tuple[int, int, int] | None = None,
    name: str | None = None,
) -> GridMap:
    """Load a ground-truth map from an image, with map_server's thresholding rules.

    A pixel's colour channels are averaged to an intensity ``x`` in [0, 255]; its occupancy is
    ``p = (255 - x) / 255`` (``x / 255`` with ``negate``). In ``trinary`` and ``scale`` modes a
    pixel is occupied when ``p > occupied_thresh``, free when ``p < free_thresh`` and unknown
    otherwise; in ``raw`` mode ``x`` itself is the occupancy in percent (255 = unknown). Image
    row 0 is the top of the map (largest ``y``); it is flipped into the grid's convention.

    For the floor plans in ``shared/maps/dungeon`` (127 obstacle, 195 free, a yellow start
    block), ``occupied_thresh=0.45, free_thresh=0.45`` with ``start_color=(255, 216, 0)``
    classifies every pixel and puts the start at the block's centre.

    Args:
        path: the image file (PNG, PGM, ...).
        resolution: metres per pixel (> 0).
        origin: world ``(x, y)`` of the image's lower-left corner.
        occupied_thresh: occupancy above which a pixel is an obstacle.
        free_thresh: occupancy below which a pixel is free.
        negate: invert the intensity convention (white = occupied).
        mode: ``"trinary"``, ``"scale"`` or ``"raw"``.
        unknown_as_occupied: treat unknown pixels as obstacles (True) or as free (False); a
            ground truth has no unknown cells.
        start_color: RGB of marker pixels whose centre becomes ``GridMap.start``; marker
            pixels are free. ``None`` for no marker.
        name: the map's name (default: the file's stem).

    Returns:
        The :class:`GridMap`.

    Raises:
        MapFileError: the file is missing or unreadable, the thresholds or mode are invalid, or
            the marker colour is absent.
        InvalidValueError: a non-positive resolution or a non-finite origin.
    """
    p = Path(path)
    res = check_positive("resolution", resolution)
    org = check_origin("origin", origin)
    _check_thresholds(str(p), occupied_thresh, free_thresh)
    if mode not in _MODES:
        raise MapFileError(f"{p}: mode must be one of {', '.join(_MODES)}, got {mode!r}")
    gray = _read_image(p)
    if mode == "raw":
        unknown = gray >= 254.5
        occ_p = gray / 100.0
    else:
        unknown = np.zeros_like(gray, dtype=bool)
        occ_p = gray / 255.0 if negate else (255.0 - gray) / 255.0
    occupied = (occ_p > occupied_thresh) & ~unknown
    free = (occ_p < free_thresh) & ~unknown
    undecided = ~(occupied | free)
    occ = occupied | (undecided if unknown_as_occupied else np.zeros_like(occupied))
    start = None
    if start_color is not None:
        if (
            not isinstance(start_color, tuple | list)
            or len(start_color) != 3
            or not all(isinstance(c, int) and not isinstance(c, bool) and 0 <= c <= 255
                       for c in start_color)
        ):  # fmt: skip
            raise InvalidValueError(
                f"start_color must be an (r, g, b) triple of ints in [0, 255], got {start_color!r}"
            )
        with Image.open(p) as img:
            rgb = np.asarray(img.convert("RGB"), dtype=np.int64)
        marker = np.all(rgb == np.asarray(start_color, dtype=np.int64), axis=-1)
        if not marker.any():
            raise MapFileError(f"{p}: no pixel has the start colour {tuple(start_color)}")
        occ = occ & ~marker
        rows, cols = np.nonzero(marker[::-1])
        start = (org[0] + (cols.mean() + 0.5) * res, org[1] + (rows.mean() + 0.5) * res)
    occ = occ[::-1].copy()
    return GridMap(torch.from_numpy(occ), res, org, name or p.stem, start)


def load_ros_map(path: str | Path, unknown_as_occupied: bool = True) -> GridMap:
    """Load a ROS map_server map: a YAML file naming an image (PGM or PNG).

    Honours ``image`` (relative to the YAML file), ``resolution``, ``origin`` ``[x, y, yaw]``
    (yaw must be 0), ``negate``, ``occupied_thresh``, ``free_thresh`` and ``mode`` (``trinary``
    by default, ``scale``, ``raw``).

    Args:
        path: the YAML file.
        unknown_as_occupied: treat unknown pixels as obstacles (True) or free (False).

    Returns:
        The :class:`GridMap`, named after the YAML file's stem.

    Raises:
        MapFileError: the YAML is missing, unreadable or malformed (missing keys, bad values),
            or its image is missing or unreadable.
    """
    p = Path(path)
    img_path, res, origin, occ_t, free_t, negate, mode = _read_map_yaml(p)
    return load_image_map(img_path, res, origin, occ_t, free_t, negate, mode,
                          unknown_as_occupied, name=p.stem)  # fmt: skip


def _read_map_yaml(p: Path) -> tuple[Path, float, tuple[float, float], float, float, bool, str]:
    """A map_server YAML file's ``(image path, resolution, origin, occupied_thresh,
    free_thresh, negate, mode)``, checked (:class:`MapFileError` naming the problem)."""
    if not p.is_file():
        raise MapFileError(f"{p}: map YAML file not found")
    try:
        meta = yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as err:
        raise MapFileError(f"{p}: malformed YAML ({' '.join(str(err).split())})") from None
    if not isinstance(meta, dict):
        raise MapFileError(f"{p}: expected a mapping of map_server keys, got {type(meta).__name__}")
    missing = [
        k
        for k in ("image", "resolution", "origin", "occupied_thresh", "free_thresh")
        if k not in meta
    ]
    if missing:
        raise MapFileError(f"{p}: missing key(s) {', '.join(missing)}")
    try:
        res = check_positive("resolution", meta["resolution"])
    except InvalidValueError:
        raise MapFileError(
            f"{p}: resolution must be a positive number, got {meta['resolution']!r}"
        ) from None
    origin = meta["origin"]
    if (
        not isinstance(origin, list | tuple)
        or len(origin) not in (2, 3)
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in origin)
    ):
        raise MapFileError(f"{p}: origin must be [x, y, yaw] of finite numbers, got {origin!r}")
    if len(origin) == 3 and float(origin[2]) != 0.0:
        raise MapFileError(f"{p}: rotated origins are not supported (yaw = {origin[2]})")
    negate = meta.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapFileError(f"{p}: negate must be 0 or 1, got {negate!r}")
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise MapFileError(f"{p}: image must be a file name, got {image!r}")
    img_path = Path(image) if Path(image).is_absolute() else p.parent / image
    _check_thresholds(str(p), meta["occupied_thresh"], meta["free_thresh"])
    mode = meta.get("mode", "trinary")
    if mode not in _MODES:
        raise MapFileError(f"{p}: mode must be one of {', '.join(_MODES)}, got {mode!r}")
    return (img_path, res, (float(origin[0]), float(origin[1])), float(meta["occupied_thresh"]),
            float(meta["free_thresh"]), bool(negate), mode)  # fmt: skip


#: The pixel of a cell a map_server image leaves unknown (trinary and scale modes).
UNKNOWN_PIXEL = 205


def save_ros_map(
    grid: OccupancyGrid,
    path: str | Path,
    mode: str = "trinary",
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
) -> Path:
    """Write a belief as map_saver does: a YAML file and a PGM image beside it.

    The image's row 0 is the map's top (largest ``y``). By ``mode``, a cell's pixel is, with
    ``p`` its occupancy probability in percent (:meth:`OccupancyGrid.to_ros`, ``-1`` unknown):

    * ``trinary``: 0 (black) when ``p >= 100 occupied_thresh``, 254 when
      ``p <= 100 free_thresh``, else 205 (unknown as well);
    * ``scale``: ``255 - round(2.55 p)``, unknown 205;
    * ``raw``: ``p`` itself, unknown 255 (exact in percent, as ``to_ros``).

    Args:
        grid: an unbatched belief `H x W`.
        path: the YAML file to write (the image takes its name, ``.pgm``).
        mode: ``trinary``, ``scale`` or ``raw``.
        occupied_thresh: map_saver's threshold, written to the YAML too.
        free_thresh: map_saver's threshold, written to the YAML too.

    Returns:
        The YAML file's path.

    Raises:
        InvalidShapeError: a batched grid.
        InvalidValueError: an unknown mode or bad thresholds, or a ``path`` ending in
            ``.pgm`` (the YAML would be written over its own image).
    """
    if mode not in _MODES:
        raise InvalidValueError(f"mode must be one of {', '.join(_MODES)}, got {mode!r}")
    if Path(path).suffix.lower() == ".pgm":
        raise InvalidValueError(
            f"path is the map's YAML file and its image takes its name with .pgm: got {path!r},"
            " which would write the YAML over the image (give e.g. map.yaml)"
        )
    _check_thresholds("save_ros_map", occupied_thresh, free_thresh)
    ros = grid.to_ros()
    pct = ros.data.to(torch.int64).reshape(ros.height, ros.width).numpy()
    known = pct >= 0
    if mode == "raw":
        pixels = np.where(known, pct, 255)
    elif mode == "scale":
        pixels = np.where(known, 255 - np.round(2.55 * pct), UNKNOWN_PIXEL)
    else:
        pixels = np.full(pct.shape, UNKNOWN_PIXEL)
        pixels[known & (pct >= 100.0 * occupied_thresh)] = 0
        pixels[known & (pct <= 100.0 * free_thresh)] = 254
    yaml_path = Path(path)
    image = yaml_path.with_suffix(".pgm")
    yaml_path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels[::-1].astype(np.uint8), mode="L").save(image)
    meta = {
        "image": image.name, "mode": mode, "resolution": float(grid.resolution),
        "origin": [float(grid.origin[0]), float(grid.origin[1]), 0.0], "negate": 0,
        "occupied_thresh": float(occupied_thresh), "free_thresh": float(free_thresh),
    }  # fmt: skip
    yaml_path.write_text(yaml.safe_dump(meta, sort_keys=False))
    return yaml_path


def load_ros_belief(
    path: str | Path,
    clamp: tuple[float, float] | None = (0.12, 0.97),
    dtype: torch.dtype = torch.float32,
) -> OccupancyGrid:
    """A belief from a map_server YAML + image (what :func:`save_ros_map` writes, or
    map_saver): each pixel read back to a percent value as map_server reads it, then
    :meth:`OccupancyGrid.from_ros` (clamped to ``clamp``).

    ``raw`` images give the percent values themselves (255 unknown): a :func:`save_ros_map`
    of mode ``raw`` or ``scale`` loads back to ``OccupancyGrid.from_ros(grid.to_ros())``
    exactly (``scale``: the probability ``(255 - pixel) / 255`` in percent, rounded, 205
    unknown, which no percent value is written as). In ``trinary`` mode a pixel is occupied
    (100), free (0) or unknown by the thresholds, as map_server reads it.

    Raises:
        MapFileError: the YAML or its image is missing or malformed.
    """
    p = Path(path)
    img_path, res, origin, occ_t, free_t, negate, mode = _read_map_yaml(p)
    gray = _read_image(img_path)[::-1]  # row 0 at the origin
    occ_p = gray / 255.0 if negate else (255.0 - gray) / 255.0
    if mode == "raw":
        pct = np.where(gray > 100.5, -1, np.round(gray))
    elif mode == "scale":
        pct = np.where(np.abs(gray - UNKNOWN_PIXEL) < 0.5, -1, np.round(100.0 * occ_p))
    else:
        pct = np.where(occ_p > occ_t, 100, np.where(occ_p < free_t, 0, -1))
    h, w = gray.shape
    return OccupancyGrid.from_ros(pct.astype(np.int64).reshape(-1), w, h, res, origin, clamp,
                                  dtype)  # fmt: skip


# beliefs and maps load under torch.load's default (weights_only=True): their fields are
# tensors, numbers, strings and tuples
if hasattr(torch.serialization, "add_safe_globals"):
    torch.serialization.add_safe_globals([GridMap])


def load_map(
    spec: str | Path,
    resolution: float | None = None,
    seed: int = 0,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.196,
    start_color: tuple[int, int, int] | None = None,
) -> GridMap:
    """A map by name (``maze``, ``unstructured``, a packaged floor plan) or from a file.

    Args:
        spec: a built-in name, a packaged floor plan (:data:`FLOOR_PLANS`, see
            :func:`floor_plan`), a ROS ``.yaml``/``.yml`` file, or an image file.
        resolution: cell size in metres: for built-in maps (default 0.05) and required for
            plain images.
        seed: the generator seed of a built-in map.
        occupied_thresh: a plain image's occupancy threshold (map_server's default 0.65; the
            dungeon plans need 0.45).
        free_thresh: a plain image's free threshold (map_server's default 0.196; the dungeon
            plans need 0.45).
        start_color: a plain image's start-marker colour (the dungeon plans: 255 216 0).

    Raises:
        MapFileError: the file is missing or malformed, or an image is given without a
            resolution.
    """
    s = str(spec)
    if s in BUILTIN_MAPS:
        return BUILTIN_MAPS[s](seed=seed, resolution=0.05 if resolution is None else resolution)
    if s in FLOOR_PLANS:
        return floor_plan(s)
    p = Path(s)
    if p.suffix.lower() in (".yaml", ".yml"):
        return load_ros_map(p)
    if not p.exists():
        raise MapFileError(
            f"{p}: no such map file (built-in maps: {', '.join(sorted(BUILTIN_MAPS))}; floor "
            f"plans: {', '.join(FLOOR_PLANS)})"
        )
    if resolution is None:
        raise MapFileError(f"{p}: an image map needs a resolution in metres per pixel")
    return load_image_map(p, resolution, occupied_thresh=occupied_thresh, free_thresh=free_thresh,
                          start_color=start_color)  # fmt: skip
