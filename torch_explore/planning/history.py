"""The ActionHistory of Algorithm 1, for a batch of robots, as tensors.

Each robot's history is the sequence of poses it moved to, oldest first. A move to a new
action pushes it; backtracking (nothing informative) sends the robot to the previous pose and
forgets the current one; an empty history with nothing informative ends the exploration. The
:class:`~torch_explore.Planner` and the environments (:mod:`torch_explore.envs`) keep their
robots' histories in one :class:`ActionHistory` each, so both backtrack alike.
"""

from __future__ import annotations

import torch

from torch_explore._checks import shape_str
from torch_explore.exceptions import InvalidShapeError, InvalidValueError
from torch_explore.fused.decision import history_commit, history_decide, history_previous
from torch_explore.world.grid import OccupancyGrid, cells_set

__all__ = ["ActionHistory"]


class ActionHistory:
    """The ActionHistories of ``n`` robots: `n x L x d` poses and `n` lengths.

    The poses are allocated at the first :meth:`allocate` (in the dtype and on the device of
    the robots' poses) with ``capacity`` slots per robot, and doubled whenever a push needs
    more. Rows are robots; every method takes the rows it acts on (`k` int64, distinct).

    Args:
        robots: ``n``, the number of robots.
        dims: ``d``: 2 for positions ``(x, y)``, 3 for poses ``(x, y, theta)``.
        capacity: slots per robot to allocate at first (at least 2).
    """

    def __init__(self, robots: int, dims: int, capacity: int = 64) -> None:
        self.robots, self.dims = int(robots), int(dims)
        self.capacity = max(2, int(capacity))
        #: `n x L x d` the poses (None until :meth:`allocate`); row ``i``'s first
        #: ``length[i]`` slots are its history, oldest first
        self.poses: torch.Tensor | None = None
        #: `n` int64 the length of each robot's history
        self.length = torch.zeros(self.robots, dtype=torch.long)
        #: incremented by every method that changes a history (a reader's cache key)
        self.version = 0

    def allocate(self, dtype: torch.dtype, device: torch.device | str | None = None) -> None:
        """Allocate the poses (a no-op once allocated). Call it outside
        :func:`torch.inference_mode` when the history is then updated inside it."""
        if self.poses is None:
            self.poses = torch.zeros(self.robots, self.capacity, self.dims, dtype=dtype,
                                     device=device)  # fmt: skip

    def of(self, robot: int) -> torch.Tensor:
        """`K x d` the history of robot ``robot``, oldest first (a copy)."""
        if self.poses is None:
            return torch.zeros(0, self.dims)
        return self.poses[robot, : int(self.length[robot])].clone()

    def clear(self, rows: torch.Tensor | slice) -> None:
        """Forget the histories of ``rows``."""
        self.length[rows] = 0
        self.version += 1

    def start(self, rows: torch.Tensor, poses: torch.Tensor) -> None:
        """Start the histories of ``rows`` anew at `k x d` ``poses`` (cast to the history's
        dtype)."""
        self.allocate(poses.dtype, poses.device)
        self.poses[rows, 0] = poses.to(self.poses.dtype)
        self.length[rows] = 1
        self.version += 1

    def begin(self, rows: torch.Tensor, poses: torch.Tensor) -> None:
        """Start the empty histories among ``rows`` at their `k x d` ``poses`` (a robot's first
        decision of an exploration); the others are left as they are."""
        self.allocate(poses.dtype, poses.device)
        first = self.length[rows] == 0
        if bool(first.any()):
            self.start(rows[first], poses[first])

    def previous(self, rows: torch.Tensor, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Where backtracking leads: ``(poses, can)``, the `k x d` previous pose of each
        history and `k` bool, it has one (length >= 2). Where it has none the pose is
        meaningless (``like``, `k x d`, before the first allocation). Nothing is changed."""
        got = history_previous(self.poses, self.length, rows, like)  # the same, in one pass
        if got is not None:
            return got
        hl = self.length[rows]
        if self.poses is None:
            return like, hl >= 2
        return self.poses[rows, (hl - 2).clamp_min(0)], hl >= 2

    def update(
        self, rows: torch.Tensor, targets: torch.Tensor, push: torch.Tensor, back: torch.Tensor
    ) -> None:
        """Record a step of ``rows``: where ``back`` the robot stepped back (its current pose is
        forgotten), where ``push`` it moved to its `k x d` ``targets``, which join the history
        (``push`` and ``back`` exclusive); the others stayed. Targets are stored in the
        history's dtype (the first poses' : a robot deciding in float64 after float32 has its
        history rounded to float32)."""
        hl = self.length[rows]
        hl = torch.where(back, hl - 1, hl)
        if bool(push.any()) and int(hl.max()) + 1 > self.poses.shape[1]:  # grow
            self.poses = torch.cat((self.poses, torch.zeros_like(self.poses)), dim=1)
        self.poses[rows[push], hl[push]] = targets[push].to(self.poses.dtype)
        self.length[rows] = torch.where(push, hl + 1, hl)
        self.version += 1

    def commit(
        self,
        rows: torch.Tensor,
        poses: torch.Tensor,
        targets: torch.Tensor,
        push: torch.Tensor,
        back: torch.Tensor,
    ) -> None:
        """:meth:`begin` at ``poses`` then :meth:`update` (a decision's record), in one
        kernel on CPU (the same histories)."""
        self.allocate(poses.dtype, poses.device)
        while True:
            done = history_commit(self.poses, self.length, rows, poses, targets, push, back)
            if done is None:
                break
            if done:
                self.version += 1
                return
            self.poses = torch.cat((self.poses, torch.zeros_like(self.poses)), dim=1)
        self.begin(rows, poses)
        self.update(rows, targets, push, back)

    def move(
        self,
        rows: torch.Tensor,
        poses: torch.Tensor,
        targets: torch.Tensor,
        go: torch.Tensor,
        backtracks: bool = True,
        blocked: torch.Tensor | None = None,
        grid: OccupancyGrid | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """Algorithm 1's move of robots ``rows`` at `k x d` ``poses``, recorded: to their
        `k x d` ``targets`` where ``go`` (`k` bool), else back to the previous pose where the
        history has one (and ``backtracks``), else nowhere (the exploration is exhausted);
        then :meth:`commit` of the move. With a team's ``blocked`` cells (`k x H x W` bool,
        on ``grid``'s cells) a target or a previous pose in a blocked cell is not taken: the
        robot waits where it is (it neither moves, backtracks nor is stuck; its history is
        unchanged). On CPU one kernel does it all (the same values).

        Returns:
            ``(new, moved, back, stuck)``: `k x d` where each robot goes, and `k` bool each:
            it moves to its target (``go`` less the blocked targets), it backtracks, it is
            stuck.

        Raises:
            InvalidValueError: ``blocked`` without its ``grid``.
        """
        team = blocked is not None
        if team and grid is None:
            raise InvalidValueError("blocked cells need the grid they lie on (grid=None)")
        self.allocate(poses.dtype, poses.device)
        k = rows.shape[0]
        out = (torch.empty(k, self.dims, dtype=poses.dtype),
               *(torch.empty(k, dtype=torch.bool) for _ in range(3)))  # fmt: skip
        res, origin = (grid.resolution, grid.origin) if team else (1.0, (0.0, 0.0))
        while True:
            status = history_decide(self.poses, self.length, rows, poses, targets, go,
                                    backtracks, blocked, res, origin, out)  # fmt: skip
            if status is None or status < 0:
                break
            if status == 1:
                self.version += 1
                return out
            self.poses = torch.cat((self.poses, torch.zeros_like(self.poses)), dim=1)
        prev, has_prev = self.previous(rows, poses)
        can_back = has_prev & backtracks
        wait = torch.zeros_like(go)
        if team:  # a target or a step back onto a teammate's cell: wait
            in_cell = cells_set(blocked, targets, grid.resolution, grid.origin)
            wait = go & in_cell
            go = go & ~in_cell
            back_blocked = ~go & ~wait & can_back & cells_set(blocked, prev, grid.resolution,
                                                               grid.origin)  # fmt: skip
            wait = wait | back_blocked
            can_back = can_back & ~back_blocked
        back, stuck = ~go & can_back & ~wait, ~go & ~can_back & ~wait
        new = torch.where(go.unsqueeze(1), targets, torch.where(back.unsqueeze(1), prev, poses))
        self.commit(rows, poses, new, go, back)
        return new, go, back, stuck

    def state_dict(self) -> dict[str, torch.Tensor]:
        """``history`` `n x L x d` (L = 0 before the first allocation) and ``length`` `n`."""
        poses = self.poses if self.poses is not None else torch.zeros(self.robots, 0, self.dims)
        return {"history": poses.clone(), "length": self.length.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Restore a :meth:`state_dict` of as many robots with poses of as many dimensions.

        Raises:
            InvalidShapeError: the tensors do not fit.
            InvalidValueError: a length outside ``[0, L]``.
        """
        hist, length = state["history"], state["length"]
        n, d = self.robots, self.dims
        if hist.ndim != 3 or hist.shape[0] != n or hist.shape[2] != d or length.shape != (n,):
            raise InvalidShapeError(
                f"the history must be n x L x {d} and its length n, with n = {n} robots, got "
                f"history {shape_str(hist.shape)}, length {shape_str(length.shape)}"
            )
        if bool((length > hist.shape[1]).any()) or bool((length < 0).any()):
            raise InvalidValueError("state length must lie in [0, L]")
        self.poses = hist.clone() if hist.shape[1] else None
        self.capacity = max(self.capacity, hist.shape[1])
        self.length = length.clone().long()
        self.version += 1
