"""Fused CPU kernels for the hot loops (Numba), with eager torch as the reference path.

The eager implementations (:mod:`torch_explore.information`, ...) are tensor programs of a few
hundred small operations per call; at the sizes of one decision step (10 candidates, 360 beams,
~25 cells each) their cost is the operations' dispatch, not the arithmetic. The kernels here
compute the same quantities in one compiled loop per call, reading the belief in place:

* ``stencil_mi``: the predicted MI of cell-centred poses (both beam models, any field of view
  and headings), the action space's and the planner's candidates
  (:func:`~torch_explore.predict_information`);
* ``general_mi``: the same at poses anywhere in their cells, each beam traversed exactly in
  the kernel (the eager traversal's crossings, in the poses' dtype, merged in its order);
* ``gp_fit`` / ``gp_predict``: the Matérn GP's Cholesky fit and posterior mean / variance
  (:class:`~torch_explore.models.GPSurrogate`'s default backend); ``gp_fit_predict`` both in
  one call, and ``gp_space_values`` the GP strategy's whole values over an action space
  (``GPSurrogate.fit_predict_values``; bit for bit);
* ``true_scans``: the simulation's cell-centred true scans integrated into the beliefs in
  place (the beliefs bit for bit; the entropy drops with float64 cell entropies), and the
  trials' entropy, coverage, path and pose updated with them (``TrialState.move``);
* ``space_sample_mi``: a decision's action space, its Sobol sample and the samples' MI in one
  call (``actions.sampled_space_information``; bit for bit); ``choose_best``: the planner's
  choice among the candidates (bit for bit);
* ``line_of_sight`` / ``stencil_centres`` / ``compact_actions``: the action space's
  visibility test, candidate cells and centres, and compaction, for the spaces
  ``centred_action_space`` does not take (footprints, robots off their cells' centres; bit
  for bit);
* ``sobol_draw`` / ``sample_nearest``: :func:`~torch_explore.sample_actions`' scrambled Sobol
  points (the engine's random bits and points) and their snapping to actions (bit for bit);
  ``sobol_polar`` the points in planes with their angle formed, for the polar map whose
  square root and cosines stay torch's (bit for bit);
* ``centred_action_space``: the action space of cell-centred robots in one pass (bit for bit);
* ``history_previous`` / ``history_commit``: the ActionHistory's look-up and record;
  ``history_decide`` the planner's move (target, previous pose or staying) and its record in
  one pass (``ActionHistory.decide``);
* ``sample_target_mi``: the simulation's computed MI at targets that are samples of their
  decision (looked up, bit for bit);
* ``svr_dual``: the SVR's interior-point dual, item by item (to the method's tolerance; its
  prediction through ``gp_predict``'s posterior mean);
* ``ray_march``: :class:`~torch_explore.RayCaster`'s jumps through its clearance tables, the
  eager caster's expressions in the poses' dtype (the ranges bit for bit).

Batched kernels have a parallel variant over trials, which :func:`launch` takes for batches of
:data:`PARALLEL_MIN_BATCH` trials or more when torch runs more than one intra-op thread.

Equivalence: the kernels evaluate the same formulas (entropies, inverse sensor model, clamps,
the beams' cells from the same cached stencils) in float64 and return the caller's dtype, but
sum in another order, so they equal the eager path to rounding (tested within 1e-5 relative
over random grids, poses, headings, fields of view, batches and both dtypes), not bit for bit.
Every pose is computed on its own, so a batched call equals its items stacked, bit for bit,
and so do the serial and parallel variants.

The mechanism was chosen by measurement (``benchmarks/NOTES.md``): Numba's ``njit`` with
``cache=True`` needs no compiler at install or run time (llvmlite ships LLVM in its wheel),
compiles on first use and caches the machine code on disk (``NUMBA_CACHE_DIR`` moves the cache).

The fused path runs on CPU tensors when Numba imports and it is enabled: by default, unless the
environment sets ``TORCH_EXPLORE_FUSED=0``, or :func:`set_fused` turned it off. Where it cannot
run (Numba missing or failing to compile), the eager path runs, with one warning. CUDA tensors
always take the eager path.
"""

from __future__ import annotations

import functools
import importlib
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch

__all__ = [
    "FUSED_ENV",
    "FusedPathWarning",
    "PARALLEL_MIN_BATCH",
    "fused_available",
    "fused_enabled",
    "set_fused",
    "array",
    "kernel_geometry",
    "launch",
    "norm_rounding_matches",
    "runs_fused",
    "sensor_constants",
    "use_fused",
]

#: Environment variable that turns the fused path off when set to ``0`` (``false``, ``no``).
FUSED_ENV = "TORCH_EXPLORE_FUSED"


class FusedPathWarning(RuntimeWarning):
    """The fused kernels cannot run here; the eager torch path runs instead (warned once)."""


_state = {"enabled": os.environ.get(FUSED_ENV, "1").strip().lower() not in ("0", "false", "no")}
_module: list = []
_failed: list[str] = []


def _disable(reason: str) -> None:
    """Fall back to eager for the rest of the process, warning once."""
    if not _failed:
        warnings.warn(
            f"torch_explore's fused kernels cannot run ({reason}); using the eager torch path",
            FusedPathWarning,
            stacklevel=4,
        )
    _failed.append(reason)


def _kernels():
    """The kernels module, imported on first use (None where Numba cannot run)."""
    if _failed:
        return None
    if not _module:
        try:
            kernels = importlib.import_module("torch_explore.fused.kernels")
        except Exception as err:  # Numba missing, or an incompatible NumPy / llvmlite
            _disable(f"{type(err).__name__}: {err}")
            return None
        _module.append(kernels)
    return _module[0]


def fused_available() -> bool:
    """Whether the fused kernels can run in this process (Numba imports)."""
    return _kernels() is not None


def fused_enabled() -> bool:
    """Whether the fused path is switched on (it still needs :func:`fused_available`)."""
    return bool(_state["enabled"])


def set_fused(enabled: bool) -> None:
    """Switch the fused path on or off for this process (the eager path is the reference)."""
    _state["enabled"] = bool(enabled)


@contextmanager
def use_fused(enabled: bool) -> Iterator[None]:
    """Context manager: the fused path on (or off) inside the block, restored after it.

    Example:
        >>> with use_fused(False):  # the eager reference
        ...     pass
    """
    before = _state["enabled"]
    _state["enabled"] = bool(enabled)
    try:
        yield
    finally:
        _state["enabled"] = before


def runs_fused(*tensors: torch.Tensor) -> bool:
    """Whether a call on ``tensors`` takes the fused path: enabled, available, all on CPU and
    not requiring gradients."""
    if not _state["enabled"]:
        return False
    for t in tensors:
        if not t.is_cpu or t.requires_grad:
            return False
    return (bool(_module) and not _failed) or _kernels() is not None


def array(t: torch.Tensor) -> np.ndarray:
    """The NumPy view of a CPU tensor's memory (copied only when not contiguous)."""
    return (t if t.is_contiguous() else t.contiguous()).numpy()


@functools.lru_cache(maxsize=64)
def kernel_geometry(resolution: float, origin: tuple[float, float]) -> np.ndarray:
    """A grid's geometry as the kernels take it: float64 ``[origin x, origin y, 1 /
    resolution, CENTRE_TOLERANCE, resolution]`` (cached per grid: never written)."""
    from torch_explore._geometry import CENTRE_TOLERANCE

    res = float(resolution)
    return np.array([float(origin[0]), float(origin[1]), 1.0 / res, CENTRE_TOLERANCE, res])


@functools.lru_cache(maxsize=64)
def sensor_constants(sensor, dtype: torch.dtype) -> tuple[float, float, float, float, float]:
    """The sensor's log-odds hit, miss, clamps and blocking threshold for the kernels (which
    compute in float64); the threshold rounded to ``dtype`` first, as the eager path compares
    beliefs of that dtype with it."""
    thr = sensor.logodds_threshold
    if dtype == torch.float32 and np.isfinite(thr):
        thr = float(np.float32(thr))
    return (sensor.logodds_hit, sensor.logodds_miss, sensor.logodds_min, sensor.logodds_max,
            thr)  # fmt: skip


@functools.lru_cache(maxsize=1)
def norm_rounding_matches() -> bool:
    """Whether torch's CPU 2-norm over a last dimension of 2 rounds as the kernels do,
    ``sqrt(fma(y, y, x * x))`` in the dtype (torch 2.13's vectorised norm on x86-64 with FMA):
    checked once per process on 4096 seeded pairs of each dtype, one at a time and batched
    (about one in ten rounds differently without the fma). Kernels that reproduce a norm of
    the eager path (the action space's reach, a step's length) run only where it holds."""
    g = torch.Generator().manual_seed(0)
    for dtype in (torch.float32, torch.float64):
        xy = (torch.rand(4096, 2, generator=g, dtype=torch.float64) * 20 - 10).to(dtype)
        ours = np.empty(4096, dtype=xy.numpy().dtype)
        if not launch("pair_norms", (xy.numpy(), ours))[0]:
            return False
        theirs = torch.linalg.vector_norm(xy, dim=1).numpy()
        single = [float(torch.linalg.vector_norm(xy[i : i + 1], dim=1)) for i in range(64)]
        if not (np.array_equal(ours, theirs) and np.array_equal(ours[:64], single)):
            return False
    return True


#: Batches (trials) from which a kernel with a parallel variant runs it, when torch has more
#: than one intra-op thread: parallel loops over trials halve a 64-trial call on two cores but
#: wait on a busy core as torch's own threads do (benchmarks/NOTES.md), so they follow the
#: thread setting the user chose for torch, and small calls never take them.
PARALLEL_MIN_BATCH = 8


def launch(name: str, args: tuple, batch: int = 1) -> tuple[bool, object]:
    """Run the kernel ``name`` of :mod:`torch_explore.fused.kernels` on ``args`` (NumPy arrays
    and scalars; outputs written in place). A ``batch`` of at least
    :data:`PARALLEL_MIN_BATCH` items runs the kernel's ``_parallel`` variant, where it has one,
    on ``torch.get_num_threads()`` threads when that is above 1.

    Returns:
        ``(True, the kernel's return value)``, or ``(False, None)`` where it cannot run (with
        the one warning; the caller takes the eager path).
    """
    kernels = _module[0] if _module and not _failed else _kernels()
    if kernels is None:
        return False, None
    fn = getattr(kernels, name)
    if batch >= PARALLEL_MIN_BATCH:
        threads = torch.get_num_threads()
        if threads > 1 and hasattr(kernels, name + "_parallel"):
            import numba

            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            fn = getattr(kernels, name + "_parallel")
    try:
        result = fn(*args)
    except Exception as err:  # a Numba typing or lowering failure: eager from here on
        if type(err).__module__.startswith("numba"):
            _disable(f"{type(err).__name__}: {err}")
            return False, None
        raise
    return True, result
