"""The decision step's core, Algorithm 1's first half and Algorithm 2: where the robot may go
and what it would learn there.

* :mod:`~torch_explore.decision.space`: the local action space ``C_action`` (believed-free,
  visible cells within the action radius), over headings and with a footprint;
* :mod:`~torch_explore.decision.sampling`: Sobol sampling of it (torch's scrambled engine,
  bit for bit, for many seeds at once);
* :mod:`~torch_explore.decision.information`: the predicted mutual information of sensing
  poses, Algorithm 2 (deterministic beams) and the expected beam model;
* :mod:`~torch_explore.decision.candidates`: a decision's space, sample and the samples' MI
  in one call;
* :mod:`~torch_explore.decision.oracle`: the dense oracle, the MI of every action.

What a strategy makes of the candidates (regression, acquisition, the choice) lives in
:mod:`torch_explore.strategies` and :mod:`torch_explore.planning`.
"""

from __future__ import annotations

from torch_explore.decision.candidates import sampled_space_information
from torch_explore.decision.information import (
    MI_CHUNK_ELEMENTS,
    MODELS,
    integrate_predicted_scans,
    observation_gains,
    predict_information,
    predict_information_unchecked,
)
from torch_explore.decision.oracle import dense_information
from torch_explore.decision.sampling import sample_actions
from torch_explore.decision.space import (
    ACTION_SPACE_ELEMENTS,
    SIGHT_CHUNK_ELEMENTS,
    SIGHT_STENCIL_ELEMENTS,
    ActionSample,
    ActionSpace,
    action_space,
    action_space_unchecked,
    check_action_space_size,
    clearance_mask,
    heading_values,
    with_headings,
)

__all__ = [
    "ACTION_SPACE_ELEMENTS",
    "MI_CHUNK_ELEMENTS",
    "MODELS",
    "SIGHT_CHUNK_ELEMENTS",
    "SIGHT_STENCIL_ELEMENTS",
    "ActionSample",
    "ActionSpace",
    "action_space",
    "action_space_unchecked",
    "check_action_space_size",
    "clearance_mask",
    "dense_information",
    "heading_values",
    "integrate_predicted_scans",
    "observation_gains",
    "predict_information",
    "predict_information_unchecked",
    "sample_actions",
    "sampled_space_information",
    "with_headings",
]
