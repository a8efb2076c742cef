"""Write tests/data/lockstep_reference.json: entropies and targets of a lockstep batch of
every built-in strategy on both maps (run at the commit whose results must be kept).

    python tests/make_lockstep_reference.py
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

import torch_explore as te
from torch_explore.planning.config import ExplorationConfig
from torch_explore.simulation.lockstep import run_trials

CASES = [(m, s, n) for m in ("maze", "unstructured") for s in ("da", "gp", "svr", "dense")
         for n in (10, 20)]  # fmt: skip
TRIALS, STEPS = 3, 40


def lockstep_cases(cases=CASES) -> dict[str, dict]:
    """Per case: the entropies and positions after every step of each trial."""
    out = {}
    for m, s, n in cases:
        world = te.load_map(m, seed=0)
        starts = world.random_free_positions(TRIALS, seed=5)
        starts[0] += torch.tensor([0.013, -0.007])  # a continuous start: integrate_scan
        config = ExplorationConfig(strategy=s, samples=n, max_steps=STEPS)
        res = run_trials([world] * TRIALS, starts, config, [11, 12, 13])
        out[f"{m}/{s}/{n}"] = {
            "entropy": [r.entropies() for r in res],
            "actions": [[list(st.action) for st in r.steps] for r in res],
            "terminated": [r.termination for r in res],
        }
    return out


if __name__ == "__main__":
    path = Path(__file__).parent / "data" / "lockstep_reference.json"
    path.write_text(json.dumps(lockstep_cases()))
    print(f"wrote {path}")
