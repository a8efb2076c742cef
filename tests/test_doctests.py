"""The docstring examples are part of the documentation: they must run and be right."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "torch_explore",
    "torch_explore.world.grid",
    "torch_explore.sensing.model",
    "torch_explore.sensing.casting",
    "torch_explore.sensing.raycaster",
    "torch_explore.world.maps",
    "torch_explore.decision.information",
    "torch_explore.decision.space",
    "torch_explore.decision.sampling",
    "torch_explore.decision.oracle",
    "torch_explore.models.kernels",
    "torch_explore.models.base",
    "torch_explore.models.gp",
    "torch_explore.models.svr",
    "torch_explore.planning.planner",
    "torch_explore.models.bki",
    "torch_explore.envs.exploration",
    "torch_explore.envs.vector",
    "torch_explore.envs.policy",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} docstring example(s) failed in {name}"
