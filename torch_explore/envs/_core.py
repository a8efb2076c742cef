"""The batched episode engine behind the Gymnasium environments (torch only, no Gymnasium).

One :class:`Episodes` holds ``n`` exploration episodes on one ground-truth map and steps any
subset of them as one tensor program: the action rule (snap a requested offset to the nearest
legal target), MapUpdate (through the lockstep simulator's state, so beliefs equal
:func:`~torch_explore.run_trials`'s bit for bit), the ActionHistory, rewards, termination and
the egocentric observation crops. :class:`~torch_explore.envs.ExplorationEnv` is an
``Episodes`` of one, :class:`~torch_explore.envs.ExplorationVectorEnv` one of ``num_envs``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import torch

from torch_explore._checks import check_positive_int
from torch_explore.decision import action_space_unchecked
from torch_explore.exceptions import ConfigurationError, InvalidShapeError, InvalidValueError
from torch_explore.planning.config import FREE_THRESHOLD, ExplorationConfig
from torch_explore.planning.history import ActionHistory
from torch_explore.simulation.state import TrialState
from torch_explore.world.grid import OccupancyGrid, world_to_cell
from torch_explore.world.maps import GridMap
from torch_explore.world.windows import cell_windows

__all__ = ["CHANNELS", "Episodes", "StepOutcome", "egocentric_crops", "nearest_legal"]

#: The observation crop's channels: the belief's occupancy probability (0.5 outside the map),
#: and 1 inside the map, 0 outside.
CHANNELS = ("probability", "inside")


def nearest_legal(cand: torch.Tensor, mask: torch.Tensor, want: torch.Tensor) -> torch.Tensor:
    """`k` int64: the index of the legal candidate (`k x C x 2`, legal where ``mask`` `k x C`)
    nearest each requested point `k x 2` (Euclidean; ties to the first; 0 when none is legal)."""
    dist = (cand.double() - want.double().unsqueeze(1)).pow(2).sum(dim=-1)
    return torch.where(mask, dist, math.inf).argmin(dim=1)


def egocentric_crops(
    logodds: torch.Tensor,
    rows: torch.Tensor,
    poses: torch.Tensor,
    resolution: float,
    origin: tuple[float, float],
    crop_cells: int,
) -> torch.Tensor:
    """`k x 2 x S x S` float32 crops (:data:`CHANNELS`) of beliefs ``logodds[rows]`` (`B x H x
    W`, ``rows`` `k`) centred on the cells of `k x 2` ``poses`` (at row and column ``S // 2``;
    rows follow the grid's); 0.5 and 0 outside the map."""
    k, s = rows.numel(), crop_cells
    h, w = logodds.shape[1:]
    cells = world_to_cell(poses[:, :2], resolution, origin)  # k x 2
    span = torch.arange(s) - s // 2
    win = cell_windows(cells[:, 0:1], cells[:, 1:2], span, span, (h, w))  # k x S x S
    inside = win.inside
    at = win.batch_index(rows).view(k, s, s)
    prob = torch.where(inside, torch.sigmoid(logodds.reshape(-1)[at].float()), 0.5)
    return torch.stack((prob, inside.float()), dim=1).reshape(k, 2, s, s)


@dataclass(frozen=True, eq=False)
class StepOutcome:
    """The outcome of one step of ``n`` episodes (tensors of length ``n``).

    Attributes:
        target: `n x 2` where each robot went, metres (its pose when it could not move).
        entropy_drop: `n` float64 map entropy before minus after, bits.
        moved: `n` bool, a legal target existed (otherwise the robot stayed and did not scan).
        backtrack: `n` bool, the target was the previous pose of the ActionHistory.
        terminated: `n` bool, the entropy threshold was reached, or no legal target existed.
        truncated: `n` bool, ``max_steps`` steps were taken without termination.
    """

    target: torch.Tensor
    entropy_drop: torch.Tensor
    moved: torch.Tensor
    backtrack: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor


class Episodes:
    """``n`` exploration episodes on one map, stepped in lockstep.

    Args:
        world: the ground truth.
        config: sensor, action radius, entropy fraction and (unless ``max_steps`` is given) the
            step limit come from it; its strategy is not used.
        n: the number of episodes.
        crop_cells: the side of the square observation crop, in cells (even, >= 2).
        max_steps: steps after which an episode is truncated (default ``config.max_steps``).
    """

    def __init__(
        self,
        world: GridMap,
        config: ExplorationConfig,
        n: int,
        crop_cells: int,
        max_steps: int | None = None,
    ) -> None:
        check_positive_int("the number of environments", n, ConfigurationError)
        if (
            isinstance(crop_cells, bool)
            or not isinstance(crop_cells, int)
            or crop_cells < 2
            or crop_cells % 2
        ):
            raise ConfigurationError(f"crop_cells must be an even int >= 2, got {crop_cells!r}")
        steps = config.max_steps if max_steps is None else max_steps
        check_positive_int("max_steps", steps, ConfigurationError)
        self.world, self.config, self.n = world, config, n
        self.crop_cells, self.max_steps = crop_cells, steps
        free = torch.nonzero(world.free.reshape(-1)).squeeze(1)
        if free.numel() == 0:
            raise ConfigurationError(f"map {world.name!r} has no free cell to start in")
        self._free = free  # flat indices of the free cells, to draw starts
        starts = self.start_from_index(torch.zeros(n, dtype=torch.long))
        self.state = TrialState([world] * n, starts, config.sensor, config.entropy_fraction)
        #: each episode's :class:`~torch_explore.planning.ActionHistory` (positions)
        self.history = ActionHistory(n, 2)
        self.history.allocate(self.state.pose.dtype)
        self.steps = torch.zeros(n, dtype=torch.long)
        self.episode = torch.zeros(n, dtype=torch.long)  # resets so far, per episode slot
        self.trajectory: list[list[tuple[float, float]]] = [[] for _ in range(n)]

    # ------------------------------------------------------------------ starts
    @property
    def num_free(self) -> int:
        """The number of free cells a start is drawn from."""
        return int(self._free.numel())

    def start_from_index(self, index: torch.Tensor) -> torch.Tensor:
        """`k x 2` centres of the free cells of `k` indices into the map's free cells."""
        w = self.world.shape[1]
        flat = self._free[index]
        cells = torch.stack((flat // w, flat % w), dim=-1)
        res, (ox, oy) = self.world.resolution, self.world.origin
        x = ox + (cells[:, 1].double() + 0.5) * res
        y = oy + (cells[:, 0].double() + 0.5) * res
        return torch.stack((x, y), dim=-1).float()

    def check_start(self, start: object) -> torch.Tensor:
        """A user's start ``(x, y)`` as a `2` tensor, checked to lie in a free cell."""
        try:
            t = torch.as_tensor(np.asarray(start, dtype=np.float64)).float()
        except (TypeError, ValueError):
            raise InvalidValueError(
                f"options['start'] must be (x, y) metres, got {start!r}"
            ) from None
        if t.shape != (2,):
            raise InvalidShapeError(f"options['start'] must be (x, y), got shape {tuple(t.shape)}")
        if not bool(torch.isfinite(t).all()):
            raise InvalidValueError(f"options['start'] must be finite, got {start!r}")
        self.world.check_free("options['start']", t)
        return t

    # ------------------------------------------------------------------ episodes
    def reset(self, ids: torch.Tensor, starts: torch.Tensor) -> None:
        """Start episodes ``ids`` (`k` int64) at `k x 2` ``starts`` (free cells, checked)."""
        self.state.restart(ids, starts)
        self.history.start(ids, self.state.pose[ids])
        self.steps[ids] = 0
        self.episode[ids] += 1
        for i, p in zip(ids.tolist(), self.state.pose[ids].tolist(), strict=True):
            self.trajectory[i] = [(p[0], p[1])]

    def done_at_start(self, ids: torch.Tensor) -> torch.Tensor:
        """`k` bool: the first scan alone reached the entropy threshold (a degenerate map)."""
        return self.state.entropy[ids] <= self.state.thresholds[ids]

    def step(self, ids: torch.Tensor, offsets: torch.Tensor) -> StepOutcome:
        """One step of episodes ``ids`` (`k` int64, distinct) with `k x 2` float offsets.

        The target is the legal target nearest ``pose + offset`` (Euclidean; ties to the first
        in ``C_action``'s order, the history's pose last). Legal targets are the actions of
        ``C_action`` (:func:`~torch_explore.action_space` at the pose) and the previous pose of
        the ActionHistory (stepping back, Algorithm 1's backtracking). A robot with neither
        (enclosed at its start) stays, does not scan, and its episode terminates.
        """
        st, cfg = self.state, self.config
        pose = st.pose[ids]
        g = OccupancyGrid.unchecked(st.logodds[ids], st.resolution, st.origin)
        space = action_space_unchecked(g, pose, cfg.sensor, cfg.action_radius, FREE_THRESHOLD,
                                       cfg.robot_radius)  # fmt: skip
        prev, has_prev = self.history.previous(ids, pose)  # k x 2, k
        cand = torch.cat((space.positions, prev.unsqueeze(1)), dim=1)  # k x (A + 1) x 2
        mask = torch.cat((space.mask, has_prev.unsqueeze(1)), dim=1)
        j = nearest_legal(cand, mask, pose.double() + offsets.double())
        moved = mask.any(dim=1)
        target = torch.gather(cand, 1, j.view(-1, 1, 1).expand(-1, 1, 2)).squeeze(1)
        target = torch.where(moved.unsqueeze(1), target, pose)
        back = has_prev & moved & (target == prev).all(dim=1)
        before = st.entropy[ids].clone()
        go = torch.nonzero(moved).squeeze(1)
        st.move(ids[go], target[go])
        drop = before - st.entropy[ids]
        # the ActionHistory: a step back forgets the current pose, any other move is recorded
        self.history.update(ids, target, moved & ~back, back)
        steps = self.steps[ids] + 1
        self.steps[ids] = steps
        terminated = (st.entropy[ids] <= st.thresholds[ids]) | ~moved
        truncated = (steps >= self.max_steps) & ~terminated
        for i, p in zip(ids[go].tolist(), target[go].tolist(), strict=True):
            self.trajectory[i].append((p[0], p[1]))
        return StepOutcome(target, drop, moved, back, terminated, truncated)

    # ------------------------------------------------------------------ observations
    def crops(self, ids: torch.Tensor) -> torch.Tensor:
        """`k x 2 x S x S` float32 egocentric crops (:data:`CHANNELS`) centred on each robot's
        cell (at row and column ``S // 2``; rows follow the grid's, increasing with ``y``)."""
        st = self.state
        return egocentric_crops(st.logodds, ids, st.pose[ids], st.resolution, st.origin,
                                self.crop_cells)  # fmt: skip

    def frame(self, i: int) -> np.ndarray:
        """`H' x W' x 3` uint8 picture of episode ``i``: the belief (white free, black
        occupied, grey unknown), its trajectory (a blue line) and the robot (a red disc of at
        least 0.1 m radius, with a dark tick along its heading: the pose's over headings, else the
        direction of its last move); image row 0 is the map's top, each cell at least one
        pixel, small maps enlarged."""
        st = self.state
        p = torch.sigmoid(st.logodds[i].float()).numpy()
        grey = np.round(255.0 * (1.0 - p)).astype(np.uint8)
        h, w = grey.shape
        scale = max(1, 480 // max(h, w))
        img = np.repeat(grey[::-1, :, None], 3, axis=2).repeat(scale, 0).repeat(scale, 1)
        ox, oy = st.origin
        px = scale / st.resolution  # pixels per metre

        def pixels(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Image (rows, cols) of world points `N x 2`, clipped to the image."""
            cols = np.clip(((xy[:, 0] - ox) * px).astype(int), 0, img.shape[1] - 1)
            rows = np.clip((img.shape[0] - (xy[:, 1] - oy) * px).astype(int), 0,
                           img.shape[0] - 1)  # fmt: skip
            return rows, cols

        def line(a: np.ndarray, b: np.ndarray, color: tuple[int, int, int]) -> None:
            n = int(np.ceil(np.abs(b - a).max() * px)) + 2
            t = np.linspace(0.0, 1.0, n)[:, None]
            img[pixels(a + t * (b - a))] = color

        pose = st.pose[i].double().numpy()
        path = np.array(self.trajectory[i] or [tuple(pose.tolist())], dtype=np.float64)[:, :2]
        for a, b in itertools.pairwise(path):
            line(a, b, (40, 90, 220))
        radius = max(4.0, 0.1 * px)
        rr, cc = np.ogrid[: img.shape[0], : img.shape[1]]
        row, col = (v[0] for v in pixels(pose[None, :2]))
        img[(rr - row) ** 2 + (cc - col) ** 2 <= radius**2] = (220, 30, 30)
        move = path[-1] - path[-2] if len(path) > 1 else np.zeros(2)
        heading = pose[2] if pose.shape[0] == 3 else np.arctan2(move[1], move[0])
        if pose.shape[0] == 3 or np.abs(move).max() > 0:
            tip = pose[:2] + 2.0 * radius / px * np.array([np.cos(heading), np.sin(heading)])
            for d in (-1, 0, 1):  # three pixels wide
                off = np.array([d, d]) / px
                line(pose[:2] + off, tip + off, (60, 0, 0))
        return np.ascontiguousarray(img)
