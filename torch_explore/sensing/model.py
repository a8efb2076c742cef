"""The range sensor: beams, range, field of view and the inverse sensor model, and headings.

:class:`RangeSensor` is the sensor's description (a frozen dataclass): its beam directions
(cached, correctly rounded tables), its log-odds increments and clamps. A pose
``(x, y, theta)`` casts the sensor :func:`turned` by ``theta``; :func:`by_heading` runs any
per-sensor computation over poses of several headings, one call per distinct heading.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_explore._caching import tensor_cache
from torch_explore._checks import check_positive_int, check_real
from torch_explore.exceptions import ConfigurationError, InvalidValueError

__all__ = [
    "MAX_BEAM_CROSSINGS",
    "RangeSensor",
    "turned",
    "by_heading",
]

#: The most boundary crossings per axis a beam may make at a grid's cells (410 m at 5 cm):
#: a traversal holds `R x K` crossings a pose, so a range of kilometres at fine cells is
#: refused with the setting to change rather than met as an allocation of gigabytes.
MAX_BEAM_CROSSINGS = 1 << 13


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


@dataclass(frozen=True)
class RangeSensor:
    """A planar range sensor (360 degrees by default) and its inverse sensor model.

    Beam ``j`` points at angle ``2 pi j / num_beams`` from the pose's heading (+x for poses
    ``(x, y)``), counter-clockwise. A sensor with a field of view ``fov < 2 pi`` spreads its
    beams evenly over ``fov`` centred on the heading, at ``-fov / 2 + fov (j + 1/2) /
    num_beams`` (a 90-degree depth camera: ``RangeSensor(num_beams=90, fov=math.pi / 2)``, one
    beam per degree, none on the edges of the span). The inverse
    sensor model is given as probabilities and applied in log-odds: a cell observed occupied adds
    ``logit(prob_hit)``, a cell observed free adds ``logit(prob_miss)``, and the result is clamped
    to ``[logit(clamp_min), logit(clamp_max)]``. The defaults 0.7 / 0.4 / 0.12 / 0.97 are
    OctoMap's (Hornung et al., 2013), the field's common choice; beams and range are the paper's
    (Section 5.1: 360 beams at 1 degree, 1 m). The paper does not state its inverse model; the
    sharper variants its Table 1 is tested against (``experiments/settings/``, REPORT.md) keep
    the clamp: ``RangeSensor(prob_hit=0.9, prob_miss=0.2)``, ``(0.9, 0.12)`` and
    ``(0.97, 0.12)``, the last two saturating a free cell in one observation (a
    ``prob_miss`` below ``clamp_min``, such as 0.1, needs a wider clamp).

    Args:
        num_beams: number of beams ``R``, evenly spread over the field of view.
        max_range: the maximum range in metres; a beam that hits nothing returns it.
        prob_hit: occupancy probability of a cell observed occupied, in (0.5, 1).
        prob_miss: occupancy probability of a cell observed free, in (0, 0.5).
        clamp_min: lower clamp of a cell's occupancy probability, in (0, 0.5).
        clamp_max: upper clamp of a cell's occupancy probability, in (0.5, 1).
        occupied_threshold: a belief cell blocks a *predicted* beam when its occupancy
            probability is above this value (0.5: unknown cells do not block).
        fov: the field of view in radians, in ``(0, 2 pi]`` (default ``2 pi``: all around).
        min_range: readings below it are skipped when a scan is integrated (REP 117's
            ``range_min``), metres in ``[0, max_range)``; default 0. Predictions and simulated
            scans are unaffected.
        max_reading: the largest valid reading, metres (a scanner's ``range_max``, at least
            ``max_range``; default None: ``max_range``). When a scan is integrated, finite
            readings above it are discarded (the beam observes nothing), as
            ``sensor_msgs/LaserScan`` defines; readings from ``max_range`` up to it (and
            ``+inf``, REP 117's no return) clear free space out to ``max_range`` and mark no
            hit, so ``max_range`` is the usable range (gmapping's ``maxUrange``) of a scanner
            whose readings reach farther. Predictions and simulated scans are unaffected.

    Example:
        >>> sensor = RangeSensor(num_beams=360, max_range=1.0)
        >>> round(sensor.logodds_hit, 4)
        0.8473
    """

    num_beams: int = 360
    max_range: float = 1.0
    prob_hit: float = 0.7
    prob_miss: float = 0.4
    clamp_min: float = 0.12
    clamp_max: float = 0.97
    occupied_threshold: float = 0.5
    fov: float = 2.0 * math.pi
    min_range: float = 0.0
    max_reading: float | None = None

    def __post_init__(self) -> None:
        check_positive_int("num_beams", self.num_beams, ConfigurationError)
        check_real("max_range", self.max_range, ConfigurationError, 0.0, open_minimum=True,
                   unit="metres")  # fmt: skip
        for name in ("prob_hit", "prob_miss", "clamp_min", "clamp_max", "occupied_threshold"):
            check_real(name, getattr(self, name), ConfigurationError, 0.0, 1.0)
        for name, lo, hi in (
            ("prob_hit", 0.5, 1.0),
            ("prob_miss", 0.0, 0.5),
            ("clamp_min", 0.0, 0.5),
            ("clamp_max", 0.5, 1.0),
        ):
            v = getattr(self, name)
            if not (lo < v < hi):
                raise ConfigurationError(f"{name} must lie in ({lo}, {hi}), got {v!r}")
        if not (self.clamp_min <= self.prob_miss and self.prob_hit <= self.clamp_max):
            raise ConfigurationError(
                "the clamp must contain one observation: need clamp_min <= prob_miss and "
                f"prob_hit <= clamp_max, got clamp_min={self.clamp_min}, prob_miss="
                f"{self.prob_miss}, prob_hit={self.prob_hit}, clamp_max={self.clamp_max}"
            )
        if not (0.0 <= self.occupied_threshold < 1.0):
            raise ConfigurationError(
                f"occupied_threshold must lie in [0, 1), got {self.occupied_threshold!r}"
            )
        check_real("min_range", self.min_range, ConfigurationError, 0.0, unit="metres")
        if self.min_range >= self.max_range:
            raise ConfigurationError(
                f"min_range must be below max_range = {self.max_range:g} m, got {self.min_range!r}"
            )
        if self.max_reading is not None:
            check_real("max_reading", self.max_reading, ConfigurationError, self.max_range,
                       unit="metres")  # fmt: skip
        if not (isinstance(self.fov, int | float) and 0.0 < self.fov <= 2.0 * math.pi):
            raise ConfigurationError(f"fov must lie in (0, 2 pi] radians, got {self.fov!r}")

    @property
    def full_circle(self) -> bool:
        """The beams cover the whole circle (``fov == 2 pi``)."""
        return self.fov >= 2.0 * math.pi

    @property
    def logodds_hit(self) -> float:
        """Log-odds increment of a cell observed occupied (``logit(prob_hit)`` > 0)."""
        return _logit(self.prob_hit)

    @property
    def logodds_miss(self) -> float:
        """Log-odds increment of a cell observed free (``logit(prob_miss)`` < 0)."""
        return _logit(self.prob_miss)

    @property
    def logodds_min(self) -> float:
        """Lower log-odds clamp (``logit(clamp_min)``)."""
        return _logit(self.clamp_min)

    @property
    def logodds_max(self) -> float:
        """Upper log-odds clamp (``logit(clamp_max)``)."""
        return _logit(self.clamp_max)

    @property
    def logodds_threshold(self) -> float:
        """``logit(occupied_threshold)``: a belief cell blocks when its log-odds exceed this."""
        if self.occupied_threshold == 0.0:
            return -math.inf
        return _logit(self.occupied_threshold)

    def beam_angles(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """The beam directions relative to the heading.

        Returns:
            `R` tensor of angles in radians, ``2 pi j / R`` (full circle) or
            ``-fov / 2 + fov (j + 1/2) / R``.
        """
        if not self.full_circle:
            angles = _partial_angles(self.num_beams, self.fov)
            return torch.tensor(angles, dtype=torch.float64, device=device).to(dtype)
        j = torch.arange(self.num_beams, dtype=torch.float64, device=device)
        return (2.0 * math.pi / self.num_beams * j).to(dtype)

    def beam_directions(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        """Unit direction vectors of the beams.

        When ``num_beams`` is a multiple of 8 the directions are built from the first octant
        by exact reflections, so the axis beams are exactly ``(±1, 0)`` / ``(0, ±1)`` and the
        diagonal ones have ``|cos| == |sin|`` in every dtype: a beam from a cell centre at 45
        degrees then meets each grid corner as an exact tie, resolved the same way (straight
        into the diagonal cell) in float32 and float64.

        Returns:
            `R x 2` tensor ``(cos, sin)``, computed in float64 and cast to ``dtype``; cached
            and shared between calls, so do not modify it in place.
        """
        dev = torch.device("cpu") if device is None else torch.device(device)
        if not self.full_circle:
            return _turned_directions(self.num_beams, float(self.fov), 0.0, dtype, dev)
        return _beam_directions(self.num_beams, dtype, dev)

    def max_crossings(self, resolution: float) -> int:
        """How many boundary crossings per axis a beam of ``max_range`` can make (``K``).

        Raises:
            InvalidValueError: more than :data:`MAX_BEAM_CROSSINGS` (the traversals hold `R x
                K` crossings a pose: the budget bounds them before anything is allocated).
        """
        k = math.ceil(self.max_range / resolution) + 1
        if k > MAX_BEAM_CROSSINGS:
            raise InvalidValueError(
                f"max_range / resolution = {self.max_range:g} m / {resolution:g} m makes {k} "
                f"boundary crossings a beam, more than MAX_BEAM_CROSSINGS = "
                f"{MAX_BEAM_CROSSINGS} ({(MAX_BEAM_CROSSINGS - 1) * resolution:g} m at these "
                "cells): lower max_range (the usable range) or coarsen the grid"
            )
        return k


def _partial_angles(n: int, fov: float) -> list[float]:
    """The beam angles of a partial field of view, as Python floats."""
    return [-fov / 2.0 + fov * (j + 0.5) / n for j in range(n)]


@dataclass(frozen=True)
class _TurnedSensor(RangeSensor):
    """A :class:`RangeSensor` turned by ``heading`` radians: the sensor of a pose
    ``(x, y, theta)`` cast as ``(x, y)`` (internal; see :func:`turned`)."""

    heading: float = 0.0

    def beam_angles(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        angles = [a + self.heading for a in _relative_angles(self)]
        return torch.tensor(angles, dtype=torch.float64, device=device).to(dtype)

    def beam_directions(
        self, dtype: torch.dtype = torch.float64, device: torch.device | str | None = None
    ) -> torch.Tensor:
        dev = torch.device("cpu") if device is None else torch.device(device)
        return _turned_directions(self.num_beams, float(self.fov), self.heading, dtype, dev)


def _relative_angles(sensor: RangeSensor) -> list[float]:
    """The beam angles relative to the heading, as Python floats (:meth:`beam_angles`)."""
    n = sensor.num_beams
    if sensor.full_circle:
        return [2.0 * math.pi / n * j for j in range(n)]
    return _partial_angles(n, float(sensor.fov))


def turned(sensor: RangeSensor, heading: float) -> RangeSensor:
    """The sensor at heading ``heading`` (radians): ``sensor`` itself at 0, else the same
    sensor with every beam turned (directions ``cos / sin`` of the angle plus the heading,
    correctly rounded, built once per heading)."""
    heading = float(heading)
    if heading == 0.0:
        return sensor
    base = {f.name: getattr(sensor, f.name) for f in dataclasses.fields(RangeSensor)}
    return _TurnedSensor(**base, heading=heading)


@tensor_cache(maxsize=256)
def _turned_directions(
    n: int, fov: float, heading: float, dtype: torch.dtype, device: torch.device
) -> torch.Tensor:
    """The beam directions of ``n`` beams over ``fov`` turned by ``heading``: the correctly
    rounded ``math.cos`` / ``math.sin`` of each angle (a table built once), cast."""
    rel = RangeSensor(num_beams=n, fov=fov)
    dirs = [(math.cos(a + heading), math.sin(a + heading)) for a in _relative_angles(rel)]
    return torch.tensor(dirs, dtype=torch.float64, device=device).to(dtype)


def by_heading(
    poses: torch.Tensor,
    sensor: RangeSensor,
    fn: Callable[..., torch.Tensor],
    *extras: torch.Tensor,
) -> torch.Tensor:
    """``fn(positions, sensor)`` for poses `*B x N x 3` ``(x, y, theta)``, one call per
    distinct heading (no checks).

    The poses of each heading are gathered to the front of every batch row (rows with fewer
    are padded with other poses of the row, whose results are dropped), ``fn`` gets them as
    `*B x m x 2` positions with the sensor :func:`turned` to that heading, and its results
    `*B x m x ...` go back to their poses' places: `*B x N x ...`. ``extras`` (`*B x N x ...`
    tensors, such as the ranges of each pose) are gathered alike and passed after the sensor.
    Poses `*B x N x 2` are passed through with the sensor as it is (heading 0).
    """
    if poses.shape[-1] == 2:
        return fn(poses, sensor, *extras)
    batch, n = poses.shape[:-2], poses.shape[-2]
    bf = math.prod(batch)
    flat = poses.reshape(bf, n, 3)
    heads = flat[..., 2]
    values = torch.unique(heads).tolist() if heads.numel() else [0.0]
    if len(values) == 1:
        return fn(poses[..., :2], turned(sensor, values[0]), *extras)
    xs = [e.reshape(bf, n, *e.shape[len(batch) + 1 :]) for e in extras]
    out = None
    for v in values:
        sel = heads == v
        m = int(sel.sum(dim=1).max())
        order = torch.argsort((~sel).to(torch.int8), dim=1, stable=True)[:, :m]  # bf x m

        sub = _pick(flat[..., :2], order).reshape(*batch, m, 2)
        more = (_pick(x, order).reshape(*batch, m, *x.shape[2:]) for x in xs)
        res = fn(sub, turned(sensor, v), *more)
        res = res.reshape(bf, m, *res.shape[len(batch) + 1 :])
        if out is None:
            out = res.new_zeros((bf, n, *res.shape[2:]))
        rows, slots = torch.gather(sel, 1, order).nonzero(as_tuple=True)
        out[rows, order[rows, slots]] = res[rows, slots]
    return out.reshape(*batch, n, *out.shape[2:])


def _pick(t: torch.Tensor, order: torch.Tensor) -> torch.Tensor:
    """`Bf x m x ...` rows ``order`` (`Bf x m`) of `Bf x N x ...` ``t`` along dimension 1."""
    bf, m = order.shape
    idx = order.reshape(bf, m, *([1] * (t.ndim - 2))).expand(bf, m, *t.shape[2:])
    return torch.gather(t, 1, idx)


@tensor_cache(maxsize=64)
def _beam_directions(n: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """:meth:`RangeSensor.beam_directions`, computed once per (beams, dtype, device)."""
    if n % 8:
        a = 2.0 * math.pi / n * torch.arange(n, dtype=torch.float64, device=device)
        return torch.stack((a.cos(), a.sin()), dim=-1).to(dtype)
    j = torch.arange(n, device=device)
    quarter = n // 4
    q, m = j // quarter, j % quarter  # quadrant, index within it
    low = m <= quarter // 2  # first half of the quadrant: angle m, else 90 deg - (q - m)
    step = 2.0 * math.pi / n
    ang = torch.where(low, m, quarter - m).to(torch.float64) * step
    c = torch.cos(ang)
    s = torch.where(2 * m == quarter, c, torch.sin(ang))  # the diagonal: exactly cos == sin
    u, v = torch.where(low, c, s), torch.where(low, s, c)  # direction within quadrant 0
    # rotate by q quarter turns: (u, v) -> (-v, u) each turn
    x = torch.stack((u, -v, -u, v))[q, j]
    y = torch.stack((v, u, -v, -u))[q, j]
    return torch.stack((x, y), dim=-1).to(dtype)
