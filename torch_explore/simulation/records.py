"""What a trial records: one StepRecord per iteration, one TrialResult per trial, and their rows."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import torch

__all__ = ["STEP_FIELDS", "StepRecord", "TrialResult", "step_fields", "step_rows"]


@dataclass(frozen=True)
class StepRecord:
    """One iteration of one trial.

    Attributes:
        step: iteration number, from 1.
        pose: ``(x, y)`` before the move, metres (``(x, y, theta)`` over headings).
        action: ``(x, y)`` the robot moved to (the previous pose when backtracking;
            ``(x, y, theta)`` over headings).
        predicted_mi: the chosen action's value in the ActionSet, bits (NaN when backtracking
            and for frontier waypoints, whose value is a cost in metres).
        computed_mi: the chosen action's MI computed by Algorithm 2, bits (NaN when
            backtracking).
        entropy: map entropy after the scan at the new pose, bits.
        path_length: distance travelled so far, metres.
        backtrack: the robot stepped back along its history.
        mi_seconds: time spent computing MI this step (batch share).
        regression_seconds: time spent in the surrogate (batch share).
        update_seconds: time spent on the scan and map update (batch share).
        oracle_mi: the best MI over the whole action space (dense oracle), bits; NaN unless
            the trial was run with the oracle.
        surrogate_rmse: RMSE (bits) of the gp / svr values over the action space against the
            oracle; NaN otherwise.
        coverage: the share of the trial's observable cells that have left the unknown band
            (:data:`KNOWN_LOGODDS`) after the scan at the new pose.
        frontier: the move was a frontier waypoint (``fallback="frontier"`` or the frontier
            strategy's own moves).
    """

    step: int
    pose: tuple[float, float]
    action: tuple[float, float]
    predicted_mi: float
    computed_mi: float
    entropy: float
    path_length: float
    backtrack: bool
    mi_seconds: float
    regression_seconds: float
    update_seconds: float
    oracle_mi: float = math.nan
    surrogate_rmse: float = math.nan
    coverage: float = math.nan
    frontier: bool = False

    @property
    def decision_seconds(self) -> float:
        """Compute time of the decision (MI and strategy), seconds (batch share)."""
        return self.mi_seconds + self.regression_seconds

    @property
    def regret(self) -> float:
        """Oracle best MI minus the chosen action's computed MI, bits (NaN when unknown)."""
        return self.oracle_mi - self.computed_mi


@dataclass(frozen=True, eq=False)
class TrialResult:
    """The outcome of one exploration trial.

    Attributes:
        seed: the trial's seed.
        start: the start position ``(x, y)`` in metres (a pose ``(x, y, theta)`` over
            headings).
        steps: the :class:`StepRecord` of every iteration.
        termination: why the trial ended: ``"entropy"`` (the entropy threshold), ``"max_steps"``
            or ``"exhausted"`` (Gymnasium's ``terminated`` is a bool; this is the reason).
        initial_entropy: entropy after the first scan, bits.
        entropy_threshold: the trial's entropy threshold, bits.
        belief: the final belief, `H x W` log-odds: a view of the batch's one `B x H x W`
            belief tensor (no copy, so 64 trials on a 100 m map hold 1 GiB, not 2); ``clone()``
            it to keep (or pickle) one belief without the others' storage.
        map_name: the ground truth's name.
        initial_coverage: coverage after the first scan (see ``StepRecord.coverage``).
        observable_cells: the number of cells the trial can observe (coverage's denominator).
    """

    seed: int
    start: tuple[float, float]
    steps: tuple[StepRecord, ...]
    termination: str
    initial_entropy: float
    entropy_threshold: float
    belief: torch.Tensor
    map_name: str
    initial_coverage: float = math.nan
    observable_cells: int = 0

    @property
    def final_entropy(self) -> float:
        """Entropy at the end, bits."""
        return self.steps[-1].entropy if self.steps else self.initial_entropy

    @property
    def path_length(self) -> float:
        """Distance travelled, metres."""
        return self.steps[-1].path_length if self.steps else 0.0

    @property
    def final_coverage(self) -> float:
        """Coverage at the end (share of observable cells out of the unknown band)."""
        return self.steps[-1].coverage if self.steps else self.initial_coverage

    @property
    def scans(self) -> int:
        """Scans integrated: the first, and one after every move."""
        return 1 + len(self.steps)

    @property
    def terminated(self) -> str:
        """Deprecated: renamed :attr:`termination` (a reason, where Gymnasium's ``terminated``
        is a bool)."""
        warnings.warn("TrialResult.terminated is deprecated: use TrialResult.termination",
                      DeprecationWarning, stacklevel=2)  # fmt: skip
        return self.termination

    @property
    def decisions(self) -> int:
        """Decisions made: one per move, and the last one of an exhausted trial."""
        return len(self.steps) + (self.termination == "exhausted")

    @property
    def mean_decision_seconds(self) -> float:
        """Mean compute time of a decision (MI and strategy, not the map update), seconds."""
        if not self.steps:
            return 0.0
        return sum(s.decision_seconds for s in self.steps) / len(self.steps)

    def coverages(self) -> list[float]:
        """Coverage after the first scan and after every step."""
        return [self.initial_coverage] + [s.coverage for s in self.steps]

    @property
    def mean_step_seconds(self) -> float:
        """Mean decision + map-update time per step (MI, regression, update), seconds."""
        if not self.steps:
            return 0.0
        total = sum(s.mi_seconds + s.regression_seconds + s.update_seconds for s in self.steps)
        return total / len(self.steps)

    @property
    def trajectory(self) -> torch.Tensor:
        """`(K + 1) x 2` positions visited, from the start (`(K + 1) x 3` poses over
        headings)."""
        pts = [self.start] + [s.action for s in self.steps]
        return torch.tensor(pts, dtype=torch.float64)

    def entropies(self) -> list[float]:
        """Entropy after the first scan and after every step, bits."""
        return [self.initial_entropy] + [s.entropy for s in self.steps]


#: The columns of a trial's per-step rows (:func:`step_rows`) over positions ``(x, y)``; over
#: poses ``(x, y, theta)`` the headings follow each position (:func:`step_fields`).
STEP_FIELDS = (
    "step", "x", "y", "action_x", "action_y", "predicted_mi", "computed_mi", "oracle_mi",
    "surrogate_rmse", "entropy", "coverage", "path_length", "backtrack", "frontier",
    "mi_seconds", "regression_seconds", "update_seconds",
)  # fmt: skip


def step_fields(dims: int = 2) -> tuple[str, ...]:
    """The columns of :func:`step_rows` for poses of ``dims`` (2 or 3) coordinates."""
    if dims == 2:
        return STEP_FIELDS
    return ("step", "x", "y", "theta", "action_x", "action_y", "action_theta", *STEP_FIELDS[5:])


def step_rows(result: TrialResult, dims: int = 2) -> list[dict[str, float | int]]:
    """A trial's rows, one per scan: the first scan's (step 0, at the start, nothing chosen)
    and one per :class:`StepRecord`, with the columns of :func:`step_fields`. The command
    line's ``steps.csv`` and the experiments' are written from these rows.

    Args:
        result: the trial.
        dims: 2 to write positions ``(x, y)``, 3 for poses ``(x, y, theta)``.
    """
    names = ("x", "y", "theta")[:dims]
    start = dict(zip(names, result.start, strict=False))
    nan = math.nan
    rows: list[dict[str, float | int]] = [{
        "step": 0, **start, **{f"action_{k}": v for k, v in start.items()},
        "predicted_mi": nan, "computed_mi": nan, "oracle_mi": nan, "surrogate_rmse": nan,
        "entropy": result.initial_entropy, "coverage": result.initial_coverage,
        "path_length": 0.0, "backtrack": 0, "frontier": 0, "mi_seconds": 0.0,
        "regression_seconds": 0.0, "update_seconds": 0.0,
    }]  # fmt: skip
    for s in result.steps:
        rows.append({
            "step": s.step, **dict(zip(names, s.pose, strict=False)),
            **{f"action_{k}": v for k, v in zip(names, s.action, strict=False)},
            "predicted_mi": s.predicted_mi, "computed_mi": s.computed_mi,
            "oracle_mi": s.oracle_mi, "surrogate_rmse": s.surrogate_rmse, "entropy": s.entropy,
            "coverage": s.coverage, "path_length": s.path_length, "backtrack": int(s.backtrack),
            "frontier": int(s.frontier), "mi_seconds": s.mi_seconds,
            "regression_seconds": s.regression_seconds, "update_seconds": s.update_seconds,
        })  # fmt: skip
    return rows
