"""The full paper experiment: 6 cases x 2 maps x 100 trials, wall time (issue 7: <= 10 min).

``experiments/paper.yaml`` with the beyond-the-paper oracle trials switched off
(``oracle_trials = 0``): exactly the paper's protocol, 100 trials of a case in lockstep, into a
temporary folder, in this process. The figure is the runner's own wall time.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

from common import Row

from torch_explore.experiments import load_experiment_config, run_experiment

CONFIG = Path(__file__).resolve().parents[1] / "experiments" / "paper.yaml"
TARGET_S = 600.0


def run() -> list[Row]:
    config = dataclasses.replace(load_experiment_config(CONFIG), oracle_trials=0)
    with tempfile.TemporaryDirectory() as out:
        res = run_experiment(config, out)
    wall = res["wall_seconds"]
    n = res["new_trials"]
    verdict = "met" if wall <= TARGET_S else "missed"
    return [
        Row(f"full paper experiment ({n} trials: 2 maps x 6 cases x 100, no oracle), wall time",
            wall * 1e3, target=f"<= 10 min ({verdict}: {wall / 60:.1f} min)",
            note="experiments/paper.yaml with oracle_trials = 0, one process")
    ]  # fmt: skip


if __name__ == "__main__":
    for r in run():
        print(f"{r.figure}: {r.ours_ms / 1e3:.1f} s; {r.target}")
