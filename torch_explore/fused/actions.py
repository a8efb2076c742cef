"""The fused action-space operations, typed wrappers of the ``actions`` kernels for
:mod:`torch_explore.decision.space`: the cell-centred action space in one pass, and, for the spaces
it does not take, the stencil's candidate cells and centres, the line of sight and the
compaction. Every one gives the eager path's values bit for bit."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from torch_explore.fused.registry import array, fused_operation, launch, runs_fused

__all__ = [
    "CentredSpaceCall",
    "centred_action_space",
    "centred_space_call",
    "compact_actions",
    "compacted",
    "line_of_sight",
    "stencil_centres",
]

_REFERENCE = "torch_explore.decision.space:action_space_unchecked"
_OWNER = "torch_explore.decision.space"

#: The ``centred_action_space`` kernel's arguments and its `Bf x A0` outputs (positions,
#: cells, mask), which it compacts into their first slots.
CentredSpaceCall = tuple[tuple, tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


def centred_space_call(
    lo: torch.Tensor, rob: torch.Tensor, constants: Callable[[], tuple | None]
) -> CentredSpaceCall | None:
    """The ``centred_action_space`` call of `Bf x H x W` beliefs ``lo`` (footprint cells at
    +inf included) and `Bf x 2` robots ``rob``, or None where it cannot run: no fused path,
    robots of another dtype, or ``constants()`` None (the stencil, geometry, free boundary
    and reach the owner fixes: ``decision.space``'s constants; asked for only when the
    rest holds)."""
    if not runs_fused(lo, rob) or rob.dtype != lo.dtype:
        return None
    fixed = constants()
    if fixed is None:
        return None
    bf, a0 = lo.shape[0], fixed[1].shape[0]
    mask = torch.empty(bf, a0, dtype=torch.bool)
    cells = torch.empty(bf, a0, 2, dtype=torch.int64)
    positions = torch.empty(bf, a0, 2, dtype=lo.dtype)
    args = (array(lo), array(rob), *fixed, np.empty((bf, 2), dtype=np.int64), mask.numpy(),
            cells.numpy(), positions.numpy())  # fmt: skip
    return args, (positions, cells, mask)


def compacted(
    space: tuple[torch.Tensor, torch.Tensor, torch.Tensor], most: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """The kernel's positions, cells and mask cut to the ``most`` slots an item fills."""
    positions, cells, mask = space
    return (positions[:, :most].contiguous(), cells[:, :most].contiguous(),
            mask[:, :most].contiguous())  # fmt: skip


@fused_operation("centred_action_space", reference=_REFERENCE, owner=_OWNER, exact=True)
def centred_action_space(
    call: CentredSpaceCall,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """The action space of robots at their cells' centres in one pass: the free test, the
    reach, the line of sight and the compaction.

    Returns:
        `Bf x A` positions, `Bf x A x 2` int64 cells and `Bf x A` bool mask, or None where
        the kernel cannot run or a robot is off its cell's centre.
    """
    args, outputs = call
    ran, most = launch("centred_action_space", args, batch=args[0].shape[0])
    return compacted(outputs, most) if ran and most >= 0 else None


@fused_operation("stencil_centres", reference=_REFERENCE, owner=_OWNER, exact=True)
def stencil_centres(
    rc: torch.Tensor,
    offsets: torch.Tensor,
    resolution: float,
    origin: tuple[float, float],
    dtype: torch.dtype,
    free: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor] | None:
    """The candidate cells ``rc + offsets`` (`Bf x A0 x 2` int64) of `Bf x 2` robot cells
    and their centres in metres (`Bf x A0 x 2` ``dtype``), or None where the kernel cannot run
    on the window of believed-free cells ``free``."""
    if not runs_fused(free):
        return None
    bf = rc.shape[0]
    cells = rc.new_empty(bf, offsets.shape[0], 2)
    centres = torch.empty(bf, offsets.shape[0], 2, dtype=dtype)
    args = (array(rc), array(offsets), float(resolution), float(origin[0]), float(origin[1]),
            cells.numpy(), centres.numpy())  # fmt: skip
    return (cells, centres) if launch("stencil_centres", args)[0] else None


@fused_operation("line_of_sight", reference=_REFERENCE, owner=_OWNER, exact=True)
def line_of_sight(
    free: torch.Tensor,
    target: torch.Tensor,
    path: torch.Tensor,
    on_seg: torch.Tensor,
    ok: torch.Tensor,
) -> bool:
    """The line-of-sight test of the sight stencil (``target``, ``path``, ``on_seg``) in the
    `Bf x Ww^2` window of believed-free cells ``free``, anded into the `Bf x A0` bool ``ok``
    (contiguous) in place; False where the kernel cannot run (``ok`` unchanged)."""
    if not runs_fused(free, ok):
        return False
    args = (array(free.contiguous()), array(target), array(path), array(on_seg), array(ok))
    return launch("line_of_sight", args, batch=free.shape[0])[0]


@fused_operation("compact_actions", reference=_REFERENCE, owner=_OWNER, exact=True)
def compact_actions(
    ok: torch.Tensor,
    cells: torch.Tensor,
    rc: torch.Tensor,
    resolution: float,
    origin: tuple[float, float],
    dtype: torch.dtype,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """The valid actions first, in stencil order: `Bf x A` positions (``dtype``), cells and
    mask of the `Bf x A0` candidates ``cells`` where ``ok``, padded with the robots' cells
    ``rc``; None where the kernel cannot run."""
    if not runs_fused(ok, cells):
        return None
    bf, a0 = ok.shape
    mask, slots = ok.new_empty(bf, a0), cells.new_empty(bf, a0, 2)
    positions = torch.empty(bf, a0, 2, dtype=dtype)
    args = (array(ok), array(cells), array(rc), float(resolution), float(origin[0]),
            float(origin[1]), mask.numpy(), slots.numpy(), positions.numpy())  # fmt: skip
    ran, n_max = launch("compact_actions", args)
    if not ran:
        return None
    return (positions[:, :n_max].contiguous(), slots[:, :n_max].contiguous(),
            mask[:, :n_max].contiguous())  # fmt: skip
