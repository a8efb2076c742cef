"""The fused MI operations (Algorithm 2 and the expected beam model), typed wrappers of the
``stencil_mi`` and ``general_mi`` kernels for :mod:`torch_explore.decision.information`."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import torch

from torch_explore._geometry import floor_coordinates_numpy
from torch_explore.fused.registry import (
    array,
    fused_operation,
    kernel_geometry,
    launch,
    runs_fused,
    sensor_constants,
)

__all__ = ["centred_information", "general_information"]

_REFERENCE = "torch_explore.decision.information:predict_information_unchecked"


@fused_operation("stencil_mi", "general_mi", reference=_REFERENCE,
                 owner="torch_explore.decision.information", exact=False)  # fmt: skip
def centred_information(
    logodds: torch.Tensor,
    rows: torch.Tensor | None,
    poses: torch.Tensor,
    sensor,
    resolution: float,
    origin: tuple[float, float],
    model: str,
    constants: Callable[[tuple[float, ...]], tuple],
) -> torch.Tensor | None:
    """Predicted MI of cell-centred poses by the ``stencil_mi`` kernel (the eager path's
    values to rounding).

    Args:
        logodds: `*B x H x W` beliefs (float32 or float64).
        rows: `Bf` int64: the belief row (of ``logodds`` as `B x H x W`) of each batch row of
            poses (None: the poses have the beliefs' batch shape).
        poses: `*Bf x n x 2|3` poses in ``logodds``' dtype (heading 0 for positions).
        sensor: the :class:`~torch_explore.RangeSensor`.
        resolution: the cell size in metres.
        origin: the grid's origin.
        model: ``"deterministic"`` or ``"expected"``.
        constants: the stencil tries' arrays, model flag and sensor constants of the
            ascending headings given (``information.stencil_mi_constants``).

    Returns:
        `*Bf x n` MI in bits (the poses' batch shape), in ``logodds``' dtype. Positions `... x
        2` of which one is off its cell's centre go to the exact traversal's kernel
        (``general_mi``) with their grid coordinates computed here in NumPy, as
        ``floor_coordinates`` computes them (the torch path's coordinates, checks and
        centring test cost ~0.12 ms for 20 poses). None where the kernels cannot run on these
        tensors (or cannot run at all, warned once), a pose `... x 3` is off its cell's
        centre, or a pose lies outside the map or is not finite (the kernel tests what
        ``check_coordinates_in_map`` tests): the caller takes another path, or raises.
    """
    if not (poses.is_cpu and runs_fused(logodds)):  # (poses with gradients: detached)
        return None
    h, w = logodds.shape[-2:]
    n = poses.shape[-2]
    lo = array(logodds).reshape(-1, h, w)  # (NumPy reshapes: a torch one costs ~3 us)
    p = array(poses.detach() if poses.requires_grad else poses)
    p = p.reshape(-1, n, p.shape[-1])
    bf = p.shape[0]
    values: tuple[float, ...] = (0.0,)
    if p.shape[-1] == 3:  # the distinct headings, ascending, and each pose's among them
        heading = p[..., 2].ravel()
        # a set (~10x faster than np.unique for a few poses), each pose's by searchsorted
        values = tuple(sorted(set(heading.tolist())))
        if not all(map(math.isfinite, values)):
            return None
        at = np.array(values, dtype=heading.dtype).searchsorted(heading)  # (the method:
        which = at.astype(np.int32).reshape(bf, n)  # np.searchsorted dispatches, ~2 us)
    else:
        which = np.zeros((bf, n), dtype=np.int32)
    out = np.empty(poses.shape[:-1], dtype=lo.dtype)  # (torch.empty and .numpy(): 3 us more)
    origin = (float(origin[0]), float(origin[1]))
    belief_rows = np.arange(bf, dtype=np.int64) if rows is None else array(rows)
    args = (lo, belief_rows, p, kernel_geometry(float(resolution), origin), which,
            *constants(values), out.reshape(bf, n))  # fmt: skip
    ran, status = launch("stencil_mi", args, batch=bf)
    if ran and status == 1:
        return torch.from_numpy(out)
    if not ran or status != 0 or p.shape[-1] != 2 or bf * n == 0:
        return None
    # off-centre positions, in the map and finite: their coordinates in the poses' dtype
    g, cells = floor_coordinates_numpy(p, resolution, origin)
    mi = _general_kernel(lo, belief_rows, g.astype(lo.dtype, copy=False), cells, sensor,
                         resolution, model)  # fmt: skip
    return None if mi is None else mi.view(poses.shape[:-1])


@fused_operation("general_mi", reference=_REFERENCE, owner="torch_explore.decision.information",
                 exact=False)  # fmt: skip
def general_information(
    logodds: torch.Tensor,
    rows: torch.Tensor | None,
    coords: torch.Tensor,
    cells: torch.Tensor,
    sensor,
    resolution: float,
    model: str,
) -> torch.Tensor | None:
    """Predicted MI of poses anywhere in their cells by the ``general_mi`` kernel, each beam
    traversed exactly in the kernel (the eager traversal's crossings, in the poses' dtype).

    Args:
        logodds: `B x H x W` beliefs.
        rows: `Bf` int64 belief rows of the batch rows of poses (None: one each).
        coords: `Bf x n x 2` the poses' grid coordinates (``floor_coordinates``, in the
            poses' dtype); heading 0.
        cells: `Bf x n x 2` their floors as int64 ``(column, row)``.
        sensor: the sensor.
        resolution: the cell size in metres.
        model: ``"deterministic"`` or ``"expected"``.

    Returns:
        `Bf x n` MI in ``logodds``' dtype, or None where the kernel cannot run.
    """
    if not runs_fused(logodds):
        return None
    bf = cells.shape[0]
    return _general_kernel(
        array(logodds.detach()),
        np.arange(bf, dtype=np.int64) if rows is None else array(rows),
        array(coords.detach().to(logodds.dtype)),
        array(cells),
        sensor,
        resolution,
        model,
    )


def _general_kernel(
    lo: np.ndarray,
    rows: np.ndarray,
    coords: np.ndarray,
    cells: np.ndarray,
    sensor,
    resolution: float,
    model: str,
) -> torch.Tensor | None:
    """The ``general_mi`` kernel on NumPy arrays: beliefs ``lo`` `B x H x W`, ``rows``
    `Bf` int64, ``coords`` `Bf x n x 2` grid coordinates in ``lo``'s dtype and ``cells``
    their int64 floors. Returns `Bf x n` MI in ``lo``'s dtype, or None where the kernel
    cannot run."""
    bf, n = cells.shape[:2]
    np_dtype = lo.dtype.type
    dtype = torch.float32 if np_dtype == np.float32 else torch.float64
    out = np.empty((bf, n), dtype=np.float64)
    args = (
        lo,
        rows,
        coords,
        cells,
        array(sensor.beam_directions(dtype)),
        np_dtype(resolution),
        np_dtype(np.finfo(np_dtype).tiny),
        float(np_dtype(sensor.max_range)),  # compared in the poses' dtype, as eager does
        sensor.max_crossings(resolution),
        model == "deterministic",
        *sensor_constants(sensor, dtype),
        out,
    )
    if not launch("general_mi", args, batch=bf)[0]:
        return None
    result = torch.from_numpy(out)
    return result if dtype == torch.float64 else result.to(dtype)
