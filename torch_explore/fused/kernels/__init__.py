"""The Numba kernels behind :mod:`torch_explore.fused`, one module per family.

Each kernel is a loop over trials, poses, beams and cells on NumPy views of the tensors'
memory, compiled by Numba on first use and cached on disk (``cache=True``). The batched ones
compute one item (a trial) in an item function, with its own workspace, and loop over items in
``<name>`` (serial) and ``<name>_parallel`` (``prange``), which the seam
(:mod:`torch_explore.fused.registry`) picks for large batches when torch runs more than one
intra-op thread. Per-cell quantities (entropy drops, occupancy probabilities) are computed once
per call and cell, through a small table of the log-odds values met.

The families, each importing only :mod:`~torch_explore.fused.kernels.common` and the families
above it in this list (no cycle), and nothing else of the package:

* ``common``: the shared helpers (the unsigned index, the table of log-odds values, the beams'
  word walk, grid coordinates, the centring test, the 2-norm's fused multiply-add);
* ``mi``: ``stencil_mi``, ``general_mi``;
* ``regression``: ``gp_fit``, ``gp_predict``, ``gp_fit_predict``, ``svr_dual``;
* ``scans``: ``true_scans``, ``ray_march``;
* ``actions``: ``centred_action_space``, ``line_of_sight``, ``stencil_centres``,
  ``compact_actions``;
* ``sampling``: ``sobol_random_bits``, ``sobol_points``, ``sobol_draw``, ``sobol_polar``,
  ``sample_nearest``;
* ``decision``: the kernels that span a decision's stages, ``space_sample_mi``,
  ``gp_space_values``, ``choose_best``, ``history_previous``, ``history_commit``,
  ``history_decide``, ``sample_target_mi``.

Only the seam imports this package (``tests/test_architecture.py``).
"""

from __future__ import annotations

from torch_explore.fused.kernels.actions import (
    centred_action_space,
    centred_action_space_parallel,
    compact_actions,
    line_of_sight,
    line_of_sight_parallel,
    stencil_centres,
)
from torch_explore.fused.kernels.common import cells_blocked, pair_norms
from torch_explore.fused.kernels.decision import (
    choose_best,
    gp_space_values,
    gp_space_values_parallel,
    history_commit,
    history_decide,
    history_previous,
    sample_target_mi,
    space_sample_mi,
    space_sample_mi_parallel,
)
from torch_explore.fused.kernels.mi import (
    general_mi,
    general_mi_parallel,
    stencil_mi,
    stencil_mi_parallel,
)
from torch_explore.fused.kernels.regression import (
    gp_fit,
    gp_fit_predict,
    gp_fit_predict_parallel,
    gp_predict,
    gp_predict_parallel,
    svr_dual,
    svr_dual_parallel,
)
from torch_explore.fused.kernels.sampling import (
    sample_nearest,
    sample_nearest_parallel,
    sobol_draw,
    sobol_draw_parallel,
    sobol_points,
    sobol_polar,
    sobol_polar_parallel,
    sobol_random_bits,
)
from torch_explore.fused.kernels.scans import (
    ray_march,
    ray_march_parallel,
    true_scans,
    true_scans_parallel,
)

__all__ = [
    "cells_blocked",
    "centred_action_space",
    "centred_action_space_parallel",
    "choose_best",
    "compact_actions",
    "general_mi",
    "general_mi_parallel",
    "gp_fit",
    "gp_fit_predict",
    "gp_fit_predict_parallel",
    "gp_predict",
    "gp_predict_parallel",
    "gp_space_values",
    "gp_space_values_parallel",
    "history_commit",
    "history_decide",
    "history_previous",
    "line_of_sight",
    "line_of_sight_parallel",
    "pair_norms",
    "ray_march",
    "ray_march_parallel",
    "sample_nearest",
    "sample_nearest_parallel",
    "sample_target_mi",
    "sobol_draw",
    "sobol_draw_parallel",
    "sobol_points",
    "sobol_polar",
    "sobol_polar_parallel",
    "sobol_random_bits",
    "space_sample_mi",
    "space_sample_mi_parallel",
    "stencil_centres",
    "stencil_mi",
    "stencil_mi_parallel",
    "svr_dual",
    "svr_dual_parallel",
    "true_scans",
    "true_scans_parallel",
]
