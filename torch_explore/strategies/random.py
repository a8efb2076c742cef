"""``random``: a uniformly random action of ``C_action`` (the floor every method must beat)."""

from __future__ import annotations

import math
from typing import ClassVar

import torch

from torch_explore.strategies.base import DecisionProblem, StrategyValues, register_strategy

__all__ = ["RandomStrategy", "draw_uniform"]


def draw_uniform(seeds: tuple[int, ...], counts: torch.Tensor) -> torch.Tensor:
    """`B` int64 indices on ``counts``' device, each uniform in ``[0, counts[b])`` from its own
    seed (0 where the count is 0).

    The uniform draws come from one CPU generator per seed (the same numbers on every device)
    and go to ``counts``' device; the counts never leave it.
    """
    draws = torch.stack([
        torch.rand((), generator=torch.Generator().manual_seed(int(s)), dtype=torch.float64)
        for s in seeds
    ]).to(counts.device)  # fmt: skip
    return (draws * counts.double()).floor().long().clamp_max((counts - 1).clamp_min(0))


@register_strategy
class RandomStrategy:
    """One action drawn uniformly from each robot's ``C_action``, seeded by the robot's seed for
    the decision (so runs are reproducible), valued by its exact MI so that Algorithm 1's
    threshold and backtracking apply as to every strategy."""

    name: ClassVar[str] = "random"
    exact: ClassVar[bool] = False

    def __call__(self, problem: DecisionProblem) -> StrategyValues:
        """The drawn action per robot, `B x 1`, valued by its MI (-inf with no action)."""
        space = problem.space
        b, a = space.mask.shape
        counts = space.mask.sum(dim=1)
        # valid actions come first in the space
        j = draw_uniform(problem.seeds or tuple(range(b)), counts).unsqueeze(1)
        if a == 0:
            pos = problem.robot.unsqueeze(1)
            return StrategyValues(pos.new_full((b, 1), -math.inf), pos, j.new_zeros((b, 1)))
        dim = space.positions.shape[-1]  # 2, or 3 over headings
        pos = torch.gather(space.positions, 1, j.unsqueeze(-1).expand(-1, -1, dim))
        mi = problem.information(pos).to(problem.sample_mi.dtype)
        return StrategyValues(torch.where((counts > 0).unsqueeze(1), mi, -math.inf), pos, j)
