"""Shared fixtures and helpers for the test suite."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch
from hypothesis import settings

sys.path.insert(0, str(Path(__file__).parent))

settings.register_profile("ci", max_examples=25, deadline=None, derandomize=True)
settings.load_profile("ci")

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
DUNGEON = SHARED / "maps" / "dungeon"


def random_map(h: int, w: int, density: float, seed: int) -> torch.Tensor:
    """`H x W` bool map with random obstacles, the border free (beams can leave the map)."""
    g = torch.Generator().manual_seed(seed)
    return torch.rand(h, w, generator=g) < density


def random_poses(n: int, h: int, w: int, res: float, seed: int, origin=(0.0, 0.0)):
    """`n x 2` float64 continuous positions strictly inside an `H x W` grid."""
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(n, 2, generator=g, dtype=torch.float64) * 0.999 + 0.0005
    return torch.stack((origin[0] + u[:, 0] * w * res, origin[1] + u[:, 1] * h * res), dim=-1)


@pytest.fixture
def dungeon_png() -> Path:
    path = DUNGEON / "train_1.png"
    if not path.exists():
        pytest.skip(f"shared dungeon maps not found at {DUNGEON}")
    return path
