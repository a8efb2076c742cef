"""Whole protocols' wall times: the paper experiment (6 cases x 2 maps x 100 trials; issue 7:
<= 10 min) and the floor-plan experiment (6 cases x 8 plans x 10 trials; issue 12).

``experiments/paper.yaml`` with the beyond-the-paper oracle trials switched off
(``oracle_trials = 0``): exactly the paper's protocol, 100 trials of a case in lockstep; and
``experiments/floorplans.yaml`` as it is (10 trials of a case and plan in lockstep, up to 3000
steps). Each into a temporary folder, in this process; the figure is the runner's own wall
time.
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

from common import Row

from torch_explore.experiments import load_experiment_config, read_results, run_experiment

CONFIG = Path(__file__).resolve().parents[1] / "experiments" / "paper.yaml"
FLOORPLANS = Path(__file__).resolve().parents[1] / "experiments" / "floorplans.yaml"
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
            note="experiments/paper.yaml with oracle_trials = 0, one process"),
        floorplans(),
    ]  # fmt: skip


def floorplans() -> Row:
    """The floor-plan protocol's wall time (minutes), or a note when the plans are missing."""
    from torch_explore.exceptions import MapFileError

    name = "floor-plan experiment (480 trials: 8 plans x 6 cases x 10), wall time"
    config = load_experiment_config(FLOORPLANS)
    try:
        for m in config.maps:
            config.world(m)
    except MapFileError as err:
        return Row(name, float("nan"), note=f"plans missing: {err}")
    with tempfile.TemporaryDirectory() as out:
        res = run_experiment(config, out)
        steps = sum(int(r["steps"]) for r in read_results(out))
    wall = res["wall_seconds"]
    return Row(name, wall / 60.0, unit="min",
               note=f"experiments/floorplans.yaml, one process; {steps} trial-steps, "
                    f"{wall / steps * 1e3:.2f} ms per trial-step")  # fmt: skip


if __name__ == "__main__":
    for r in run():
        value = f"{r.ours_ms / 1e3:.1f} s" if r.unit == "ms" else f"{r.ours_ms:.1f} {r.unit}"
        print(f"{r.figure}: {value}; {r.target} {r.note}")
