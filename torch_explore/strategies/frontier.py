"""``frontier``: frontier-based exploration (Yamauchi 1997; the cost of ROS's ``explore_lite``).

Frontier cells are believed-free cells (occupancy probability below 0.5, observed) with an
unknown 4-neighbour (log-odds exactly 0: never observed); 8-connected frontier cells form one
frontier. The robot plans shortest paths over believed-free cells at least ``clearance``
metres from every believed-occupied cell (a dilation by the clearance's disk for the clearance,
scikit-image's geometric minimum-cost path for the search), and goes to the frontier
of lowest cost

    cost = path distance (m) - gain * size (cells) * resolution (m),

explore_lite's frontier cost with its ``gain_scale`` (default 1) and a unit weight on the path
distance (explore_lite's ``potential_scale`` of 1e-3 multiplies a Euclidean distance that its
code already scales by the resolution twice; we weigh the path itself). Each decision is the
point of that path at most ``action_radius`` metres of travel ahead, so the robot scans at least
every ``action_radius`` metres, the local strategies' sensing rate; the path is replanned at
every decision, so a goal that stops being a frontier is dropped at once. With no reachable
frontier left the robot is done (it does not backtrack).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import torch
from scipy import ndimage

from torch_explore.exceptions import ConfigurationError
from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy
from torch_explore.world.grid import cell_to_world, world_to_cell

__all__ = [
    "FrontierStrategy",
    "TravelSearch",
    "frontier_cells",
    "frontier_plan",
    "nearest_goals",
    "near_obstacles",
    "travel_distances",
    "waypoint",
]

_FOUR = ndimage.generate_binary_structure(2, 1)
_EIGHT = ndimage.generate_binary_structure(2, 2)


def frontier_cells(logodds: np.ndarray) -> np.ndarray:
    """`H x W` bool: believed-free cells (log-odds < 0) with an unknown (exactly 0) 4-neighbour."""
    free, unknown = logodds < 0, logodds == 0
    return free & ndimage.binary_dilation(unknown, structure=_FOUR)


def near_obstacles(occupied: np.ndarray, resolution: float, clearance: float) -> np.ndarray:
    """`H x W` bool: cells whose centre lies less than ``clearance`` metres from an occupied
    cell's centre.

    The same cells as ``distance_transform_edt(~occupied) * resolution < clearance`` (scipy's
    distances are the square roots of integer squared offsets, computed here the same way), found
    by a dilation with the disk of those offsets: a few neighbours per cell instead of a
    transform of the whole grid. A grid without an occupied cell takes the transform itself
    (scipy then measures from outside the grid).
    """
    if clearance <= 0:
        return np.zeros_like(occupied)
    if not occupied.any():
        return ndimage.distance_transform_edt(~occupied) * resolution < clearance
    reach = math.ceil(clearance / resolution)
    di, dj = np.mgrid[-reach : reach + 1, -reach : reach + 1]
    disk = np.sqrt((di**2 + dj**2).astype(np.float64)) * resolution < clearance
    return ndimage.binary_dilation(occupied, structure=disk)


class TravelSearch:
    """The shortest-path search of :func:`travel_distances`, in the grid's cells.

    The search runs on the bounding box of the passable cells (no path leaves it); ``traceback``
    maps cells between the box and the grid.
    """

    def __init__(self, mcp, offset: tuple[int, int]) -> None:
        self.mcp, self.offset = mcp, offset

    def traceback(self, goal) -> list[tuple[int, int]]:
        """The cells ``(row, col)`` of the shortest path from the start to ``goal``."""
        r0, c0 = self.offset
        path = self.mcp.traceback((int(goal[0]) - r0, int(goal[1]) - c0))
        return [(int(r) + r0, int(c) + c0) for r, c in path]


def travel_distances(
    logodds: np.ndarray,
    start: tuple[int, int],
    resolution: float,
    clearance: float,
    footprint: float = 0.0,
    blocked: np.ndarray | None = None,
):
    """Shortest path lengths (in cells) from ``start`` over the passable cells, and the search.

    Passable: believed-free cells at least ``clearance`` metres (cell centres, as scipy's EDT
    measures) from every believed-occupied cell, the believed-free cells within ``footprint`` of
    the start (the robot leaves through its own footprint), and the start; ``blocked`` cells
    (`H x W` bool, a team's other robots) are not, except the start.

    Returns:
        ``(dist, search)``: `H x W` float distances (inf where unreachable) and a
        :class:`TravelSearch` (``search.traceback(goal)`` gives a path), scikit-image's
        ``MCP_Geometric`` on the passable cells' bounding box.
    """
    from skimage.graph import MCP_Geometric

    free, occupied = logodds < 0, logodds > 0
    passable = free & ~near_obstacles(occupied, resolution, clearance)
    if footprint > 0:
        rows, cols = np.ogrid[: logodds.shape[0], : logodds.shape[1]]
        own = ((rows - start[0]) ** 2 + (cols - start[1]) ** 2) * resolution**2
        passable |= free & (own <= footprint**2 + 1e-12)
    if blocked is not None:
        passable &= ~blocked
    passable[start] = True
    rows = np.flatnonzero(passable.any(axis=1))
    cols = np.flatnonzero(passable.any(axis=0))
    r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
    costs = np.where(passable[r0:r1, c0:c1], 1.0, np.inf)
    mcp = MCP_Geometric(costs, fully_connected=True)
    box, _ = mcp.find_costs([(start[0] - r0, start[1] - c0)])
    dist = np.full(logodds.shape, np.inf)
    dist[r0:r1, c0:c1] = box
    return dist, TravelSearch(mcp, (int(r0), int(c0)))


def nearest_goals(labels: np.ndarray, count: int, reach: np.ndarray, dist: np.ndarray):
    """Per frontier (label ``1 .. count``) with a reachable cell, its nearest reachable cell.

    Returns:
        ``(goals, which)``: flat indices of the goal cells and their frontiers' labels, by label.
    """
    flat = labels.ravel()
    d = np.where(reach, dist, np.inf).ravel()
    cells = np.flatnonzero(reach.ravel())
    if cells.size == 0:
        return cells, cells
    order = np.lexsort((d[cells], flat[cells]))  # by label, then by distance
    cells = cells[order]
    first = np.concatenate(([True], flat[cells][1:] != flat[cells][:-1]))
    goals = cells[first]
    return goals, flat[goals]


def frontier_plan(
    logodds: np.ndarray,
    start: tuple[int, int],
    resolution: float,
    clearance: float,
    gain: float,
    footprint: float = 0.0,
) -> tuple[list[tuple[int, int]], float, int] | None:
    """The path to the lowest-cost reachable frontier of one belief.

    Args:
        logodds: `H x W` log-odds (0 exactly: unknown).
        start: the robot's cell ``(row, col)``.
        resolution: metres per cell.
        clearance: metres a path keeps from believed-occupied cells (the robot's own cell is
            always allowed).
        gain: the weight of a frontier's size in the cost.
        footprint: the robot's radius in metres: the believed-free cells whose centres lie
            that close to the start cell's are passable whatever their clearance (the robot
            stands there already and leaves through them, as ``action_space`` lets it).

    Returns:
        ``(path cells from the start to the goal, cost, frontier size)``, or None when no
        frontier is reachable.
    """
    frontier = frontier_cells(logodds)
    frontier[start] = False  # standing on it: the scan there has seen its neighbours
    if not frontier.any():
        return None
    dist, search = travel_distances(logodds, start, resolution, clearance, footprint)
    reach = frontier & np.isfinite(dist)
    if not reach.any():
        return None
    labels, count = ndimage.label(frontier, structure=_EIGHT)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    goals, which = nearest_goals(labels, count, reach, dist)
    d = np.where(reach, dist, np.inf).ravel()
    cost = d[goals] * resolution - gain * sizes[which] * resolution
    best = int(np.argmin(cost))
    goal = np.unravel_index(goals[best], logodds.shape)
    path = search.traceback(goal)
    return path, float(cost[best]), int(sizes[which[best]])


def waypoint(path: list[tuple[int, int]], resolution: float, step: float) -> tuple[int, int]:
    """The cell of ``path`` at most ``step`` metres of travel from its start (at least one cell
    on, unless the path is the start alone)."""
    p = np.asarray(path, dtype=np.float64)
    travel = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T)) * resolution))
    k = int(np.searchsorted(travel, step + 1e-9, side="right")) - 1
    return path[max(k, 1) if len(path) > 1 else 0]


@register_strategy
class FrontierStrategy:
    """Frontier-based exploration as a strategy (see the module docstring).

    Args:
        clearance: metres a path keeps from believed-occupied cells (default 0.1 m).
        gain: explore_lite's ``gain_scale``, the weight of a frontier's size (default 1).

    The decision's value is the chosen frontier's negative cost in metres (larger is better),
    and it is informative whenever a frontier is reachable.

    The graph search runs on the CPU (NumPy, one search per robot, as explore_lite's): the
    belief is copied to the host once per decision and the waypoints go back to the robots'
    device; it is the one strategy whose decision leaves the device.
    """

    name: ClassVar[str] = "frontier"
    exact: ClassVar[bool] = False
    backtracks: ClassVar[bool] = False  # done when no frontier is left

    def __init__(self, clearance: float = 0.1, gain: float = 1.0) -> None:
        if not (math.isfinite(clearance) and clearance >= 0):
            raise ConfigurationError(f"clearance must be >= 0 metres, got {clearance!r}")
        if not (math.isfinite(gain) and gain >= 0):
            raise ConfigurationError(f"gain must be >= 0, got {gain!r}")
        self.clearance, self.gain = float(clearance), float(gain)

    def __call__(self, problem: DecisionProblem, radius: float | None = None) -> StrategyValues:
        """The next waypoint per robot, `B x 1` (informative where a frontier is reachable).

        Args:
            problem: the decision problem.
            radius: metres of travel per decision (default: the action space's radius).
        """
        grid = problem.belief
        res, origin = grid.resolution, grid.origin
        lo = grid.logodds.detach().cpu().numpy()
        cells = world_to_cell(problem.robot[:, :2], res, origin).cpu().numpy()
        step = problem.space.radius if radius is None else radius
        b = lo.shape[0]
        way = cells.copy()
        value = np.full(b, -math.inf)
        found = np.zeros(b, dtype=bool)
        clearance = max(self.clearance, problem.robot_radius)  # the robot's footprint, if wider
        for i in range(b):  # one graph search per robot
            plan = frontier_plan(lo[i], (int(cells[i, 0]), int(cells[i, 1])), res,
                                 clearance, self.gain, problem.robot_radius)  # fmt: skip
            if plan is None:
                continue
            path, cost, _ = plan
            way[i] = waypoint(path, res, step)
            value[i], found[i] = -cost, True
        dtype, device = problem.sample_mi.dtype, problem.robot.device
        found_t = torch.from_numpy(found).to(device)
        pos = cell_to_world(torch.from_numpy(way).to(device), res, origin, problem.robot.dtype)
        pos = torch.where(found_t.unsqueeze(1), pos, problem.robot[:, :2])
        return StrategyValues(
            torch.from_numpy(value).to(device, dtype).unsqueeze(1),
            pos.unsqueeze(1),
            torch.full((b, 1), -1, dtype=torch.long, device=device),
            informative=found_t,
        )
