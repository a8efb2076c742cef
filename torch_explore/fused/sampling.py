"""The fused sampling operations, typed wrappers of the ``sampling`` kernels for
:mod:`torch_explore.decision.sampling`: torch's scrambled Sobol engine (its MT19937 bits and the
points) and the samples snapped to the nearest actions, all bit for bit."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import torch

from torch_explore.fused.registry import array, fused_operation, launch, runs_fused

__all__ = [
    "sample_nearest",
    "sobol_draw",
    "sobol_points",
    "sobol_polar",
    "sobol_random_bits",
]

_REFERENCE = "torch_explore.decision.sampling:sample_actions"
_OWNER = "torch_explore.decision.sampling"


_FLOATS = (torch.float32, torch.float64)


def _draws(gray_bits: torch.Tensor, dtype: torch.dtype, like_torch: Callable[[], bool]) -> bool:
    """Whether the Sobol points of ``dtype`` are drawn by one kernel: float dtypes (the
    default one too), the fused path on, and ``like_torch()`` (the kernel's MT19937 checked
    against torch's generator, asked for last)."""
    return (dtype in _FLOATS and torch.get_default_dtype() in _FLOATS and runs_fused(gray_bits)
            and like_torch())  # fmt: skip


@fused_operation("sobol_random_bits", reference="torch.quasirandom:SobolEngine",
                 owner=_OWNER, exact=True)  # fmt: skip
def sobol_random_bits(seeds: Sequence[int], bits: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The random bits ``torch.quasirandom.SobolEngine(2, True, seed)`` draws for each seed
    (its shift, `S x 2 x 1 x J`, then its scrambling matrices, `S x 2 x J x J`, float32), by
    the kernel's MT19937; None where the kernel cannot run."""
    shift = np.empty((len(seeds), 2, 1, bits), dtype=np.float32)
    ltm = np.empty((len(seeds), 2, bits, bits), dtype=np.float32)
    ok = launch("sobol_random_bits", (np.array(seeds, dtype=np.int64), shift, ltm))[0]
    return (shift, ltm) if ok else None


@fused_operation("sobol_draw", reference=_REFERENCE, owner=_OWNER,
                 exact=True)  # fmt: skip
def sobol_draw(
    seeds: Sequence[int],
    gray_bits: torch.Tensor,
    single: bool,
    dtype: torch.dtype,
    like_torch: Callable[[], bool],
) -> torch.Tensor | None:
    """`S x n x 2` scrambled Sobol points of ``dtype``, one engine per seed (its random bits
    and its points in one kernel; ``single``: the engine's first point through float32);
    None where the kernel cannot run or ``like_torch()`` is False (the kernel's MT19937 does
    not draw torch's bits here)."""
    if not _draws(gray_bits, dtype, like_torch):
        return None
    points = torch.empty(len(seeds), gray_bits.shape[1], 2, dtype=dtype)
    args = (np.array(seeds, dtype=np.int64), array(gray_bits), single, points.numpy())
    return points if launch("sobol_draw", args, batch=len(seeds))[0] else None


@fused_operation("sobol_points", reference=_REFERENCE, owner=_OWNER, exact=True)
def sobol_points(
    shift_bits: torch.Tensor,
    ltm: torch.Tensor,
    gray_bits: torch.Tensor,
    single: bool,
    dtype: torch.dtype,
) -> torch.Tensor | None:
    """`S x n x 2` scrambled Sobol points of ``dtype`` from the engines' random bits drawn by
    torch (``shift_bits`` `S x 2 x 1 x J`, ``ltm`` `S x 2 x J x J`); None where the kernel
    cannot run."""
    if not runs_fused(shift_bits):
        return None
    points = torch.empty(shift_bits.shape[0], gray_bits.shape[1], 2, dtype=dtype)
    args = (array(shift_bits), array(ltm), array(gray_bits), single, points.numpy())
    return points if launch("sobol_points", args)[0] else None


@fused_operation("sobol_polar", reference=_REFERENCE, owner=_OWNER, exact=True)
def sobol_polar(
    seeds: Sequence[int],
    gray_bits: torch.Tensor,
    single: bool,
    dtype: torch.dtype,
    like_torch: Callable[[], bool],
) -> torch.Tensor | None:
    """`2 x S x n` the Sobol points in planes, ``u0`` and ``theta = 2 pi u1`` formed in
    ``dtype`` as torch forms it; None where the kernel cannot run (as :func:`sobol_draw`)."""
    if not _draws(gray_bits, dtype, like_torch):
        return None
    b = len(seeds)
    planes = torch.empty(2, b, gray_bits.shape[1], dtype=dtype)
    two_pi = np.float32(2.0 * math.pi) if dtype == torch.float32 else 2.0 * math.pi
    args = (np.array(seeds, dtype=np.int64), array(gray_bits), single, two_pi, planes.numpy())
    return planes if launch("sobol_polar", args, batch=b)[0] else None


@fused_operation("sample_nearest", reference=_REFERENCE, owner=_OWNER, exact=True)
def sample_nearest(
    polar: Callable[[], tuple[torch.Tensor, torch.Tensor, torch.Tensor]],
    robot: torch.Tensor,
    positions: torch.Tensor,
    mask: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor] | None:
    """The polar Sobol points ``polar()`` (``r``, ``cos theta``, ``sin theta``, `Bf x n` each,
    contiguous; asked for once the kernel can run) snapped to distinct actions of the `Bf x A
    x 2` ``positions`` (``mask``) around `Bf x 2` ``robot``.

    Returns:
        ``(index, positions, mask, exhausted)``: `Bf x n` int64, `Bf x n x 2`, `Bf x n` bool
        and `Bf` bool, or None where the kernel cannot run.
    """
    if not runs_fused(positions):
        return None
    r, cos_t, sin_t = polar()
    bf, n = r.shape
    index = torch.empty(bf, n, dtype=torch.long)
    sample_mask = torch.empty(bf, n, dtype=torch.bool)
    exhausted = torch.empty(bf, dtype=torch.bool)
    out = positions.new_empty(bf, n, 2)
    args = (array(r), array(cos_t), array(sin_t), array(robot), array(positions), array(mask),
            index.numpy(), sample_mask.numpy(), exhausted.numpy(), out.numpy())  # fmt: skip
    if not launch("sample_nearest", args, batch=bf)[0]:
        return None
    return index, out, sample_mask, exhausted
