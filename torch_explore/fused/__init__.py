"""Fused CPU kernels for the hot loops (Numba), with eager torch as the reference path.

The eager implementations (:mod:`torch_explore.decision.information`, ...) are tensor programs
of a few hundred small operations per call; at the sizes of one decision step (10 candidates,
360 beams, ~25 cells each) their cost is the operations' dispatch, not the arithmetic. The
kernels here compute the same quantities in one compiled loop per call, reading the belief in place:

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
  call (``decision.sampled_space_information``; bit for bit); ``choose_best``: the planner's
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
  one pass (``ActionHistory.move``);
* ``sample_target_mi``: the simulation's computed MI at targets that are samples of their
  decision (looked up, bit for bit);
* ``svr_dual``: the SVR's interior-point dual, item by item (to the method's tolerance; its
  prediction through ``gp_predict``'s posterior mean);
* ``ray_march``: :class:`~torch_explore.RayCaster`'s jumps through its clearance tables, the
  eager caster's expressions in the poses' dtype (the ranges bit for bit).

Batched kernels have a parallel variant over trials, which the launcher takes for batches of
:data:`PARALLEL_MIN_BATCH` trials or more when torch runs more than one intra-op thread.

The seam: every operation is declared once (:data:`OPERATIONS`,
:func:`~torch_explore.fused.registry.fused_operation`) on its typed wrapper in one family
module, ``mi``, ``regression``, ``scans``, ``actions``, ``sampling`` or ``decision``; the
kernels themselves lie in the same families under :mod:`torch_explore.fused.kernels`. A wrapper
takes tensors and plain values, tests whether the kernel can run on them, owns the NumPy
marshalling and returns the result, or None: the owner module then runs its eager code, the
reference the declaration names. No module outside this package launches a kernel or asks
whether one runs (``tests/test_architecture.py``).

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

from torch_explore.fused import actions, decision, mi, regression, sampling, scans
from torch_explore.fused.registry import (
    FUSED_ENV,
    OPERATIONS,
    PARALLEL_MIN_BATCH,
    FusedOperation,
    FusedPathWarning,
    array,
    fused_available,
    fused_enabled,
    fused_operation,
    kernel_geometry,
    launch,
    norm_rounding_matches,
    runs_fused,
    sensor_constants,
    set_fused,
    use_fused,
)

__all__ = [
    "FUSED_ENV",
    "OPERATIONS",
    "PARALLEL_MIN_BATCH",
    "FusedOperation",
    "FusedPathWarning",
    "actions",
    "array",
    "decision",
    "fused_available",
    "fused_enabled",
    "fused_operation",
    "kernel_geometry",
    "launch",
    "mi",
    "norm_rounding_matches",
    "regression",
    "runs_fused",
    "sampling",
    "scans",
    "sensor_constants",
    "set_fused",
    "use_fused",
]
