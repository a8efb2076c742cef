"""Real robots' scans: ``sensor_msgs/LaserScan`` semantics (REP 117) and the sensor they imply.

A scan as a robot publishes it gives its beams as ``angle_min`` and ``angle_increment``
(counted from the scan's first beam, counter-clockwise, relative to the sensor frame), with
``range_min`` / ``range_max`` and readings that, by REP 117, may be

* ``+inf``: no return within range: the beam is free up to the usable range, with no hit;
* ``-inf``: an object too close to measure, and ``NaN``: an invalid reading: the beam is
  skipped (it observes nothing);
* below ``range_min`` or above ``range_max``: discarded, as the message defines ("values <
  range_min or > range_max should be discarded"): the beam observes nothing;
* equal to ``range_max`` (what many drivers report for no return): no hit, free up to the
  usable range.

The usable range (``max_usable_range``, gmapping's ``maxUrange``; default ``range_max``) caps
what a scan clears and hits: a return past it clears free space to it and marks no hit. It is
the library sensor's ``max_range``, and the scan's ``range_max`` its ``max_reading``.

:class:`LaserScan` holds such a scan and builds the :class:`~torch_explore.RangeSensor` whose
beams are the scan's (``num_beams``, field of view, ``max_range`` the usable range,
``max_reading = range_max``, ``min_range = range_min``, the inverse sensor model of a base
sensor) and the pose to integrate it at (the robot's heading plus the scan's centre angle,
:meth:`LaserScan.pose`). :meth:`~torch_explore.OccupancyGrid.integrate_scan` applies these
rules to the ranges of any sensor (:func:`prepare_ranges`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from torch_explore._checks import check_finite, check_real, check_tensor
from torch_explore.exceptions import InvalidShapeError, InvalidValueError
from torch_explore.sensing.model import RangeSensor

__all__ = ["FULL_CIRCLE_TOLERANCE", "LaserScan", "check_ranges", "prepare_ranges"]

#: A scan whose beams span ``2 pi`` to this many radians is a full circle.
FULL_CIRCLE_TOLERANCE = 1e-6


def prepare_ranges(
    ranges: torch.Tensor, sensor: RangeSensor
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Ranges as the scan integration uses them, by REP 117 (no checks).

    Args:
        ranges: `... x R` readings in metres (NaN, +-inf allowed).
        sensor: gives ``min_range`` and ``max_range``.

    Returns:
        ``(ranges, valid)``: `... x R` ranges with every used reading past ``max_range`` (the
        usable range; ``+inf`` among them) at ``max_range`` (no hit) and skipped beams at 0,
        and `... x R` bool, the beam is used (NaN, ``-inf``, readings below ``min_range`` and
        finite readings above ``sensor.max_reading``, default ``max_range``, are not); None
        when every beam is used and no reading moved (the ranges come back as given).
    """
    valid = ~torch.isnan(ranges) & (ranges >= sensor.min_range)  # -inf and NaN fail both
    limit = sensor.max_range if sensor.max_reading is None else sensor.max_reading
    valid &= (ranges <= limit) | (ranges == math.inf)  # past range_max: discarded
    far = ranges > sensor.max_range
    if bool(valid.all()) and not bool(far.any()):
        return ranges, None
    r = torch.where(far, torch.full_like(ranges, sensor.max_range), ranges)
    return torch.where(valid, r, torch.zeros_like(r)), valid


def check_ranges(name: str, ranges: torch.Tensor) -> None:
    """Raise :class:`InvalidValueError` for a finite negative reading (no REP 117 value),
    naming the first such beam and its value."""
    bad = torch.isfinite(ranges) & (ranges < 0)
    if bool(bad.any()):
        first = torch.nonzero(bad)[0].tolist()
        value = float(ranges[tuple(first)])
        raise InvalidValueError(
            f"{name} must be readings in metres (NaN, +-inf and values below range_min are "
            f"skipped or handled by REP 117), got {int(bad.sum())} negative, first beam "
            f"{first[-1]} ({value:g} m)"
        )


@dataclass(frozen=True, eq=False)
class LaserScan:
    """One planar scan, as ``sensor_msgs/LaserScan`` carries it.

    Args:
        ranges: `R` readings in metres, beam ``j`` at ``angle_min + j * angle_increment``
            (NaN, +-inf allowed; see the module docstring).
        angle_min: the first beam's angle in radians, relative to the sensor's heading.
        angle_increment: radians between beams (negative for a clockwise scan).
        range_min: readings below it are discarded, metres (>= 0).
        range_max: finite readings above it are discarded; a reading equal to it (and
            ``+inf``) observes no hit: free space out to the usable range, metres (>
            ``range_min``).

    Raises:
        InvalidShapeError: ``ranges`` is not a 1-D tensor of at least one reading.
        InvalidValueError: bad angles or ranges, beams spanning more than a full circle, or
            a negative reading (naming the beam).

    Example:
        >>> scan = LaserScan(torch.tensor([1.0, float("inf"), float("nan"), 0.5]),
        ...                  angle_min=-0.3, angle_increment=0.2, range_min=0.1, range_max=4.0)
        >>> sensor = scan.sensor()
        >>> sensor.num_beams, round(sensor.fov, 6), sensor.min_range, sensor.max_range
        (4, 0.8, 0.1, 4.0)
        >>> [round(v, 6) for v in scan.pose(torch.tensor([1.0, 2.0, 0.0])).tolist()]
        [1.0, 2.0, 0.0]
    """

    ranges: torch.Tensor
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    def __post_init__(self) -> None:
        check_tensor("ranges", self.ranges, trailing=(None,), expected="R", kind="float")
        if self.ranges.ndim != 1 or self.ranges.numel() == 0:
            raise InvalidShapeError(
                f"ranges must be a 1-D tensor of R >= 1 readings, got shape "
                f"{tuple(self.ranges.shape)}"
            )
        check_real("angle_min", self.angle_min)
        check_real("angle_increment", self.angle_increment)
        if self.angle_increment == 0 and self.ranges.numel() > 1:
            raise InvalidValueError("angle_increment must not be 0 for a scan of several beams")
        check_real("range_min", self.range_min, minimum=0.0, unit="metres")
        check_real("range_max", self.range_max, minimum=self.range_min, open_minimum=True,
                   unit="metres")  # fmt: skip
        span = abs(self.angle_increment) * self.ranges.numel()
        if span > 2.0 * math.pi + FULL_CIRCLE_TOLERANCE:
            raise InvalidValueError(
                f"the beams span {span:g} rad (R = {self.ranges.numel()} x |angle_increment| "
                f"= {abs(self.angle_increment):g}), more than a full circle"
            )
        check_ranges("ranges", self.ranges)

    @classmethod
    def from_msg(cls, msg: object) -> LaserScan:
        """A scan from any object with ``sensor_msgs/LaserScan``'s fields (``ranges``,
        ``angle_min``, ``angle_increment``, ``range_min``, ``range_max``), such as a message
        deserialised by ``rosbags`` or ``rclpy``."""
        try:
            ranges = torch.as_tensor([float(v) for v in msg.ranges], dtype=torch.float64)
            return cls(ranges, float(msg.angle_min), float(msg.angle_increment),
                       float(msg.range_min), float(msg.range_max))  # fmt: skip
        except (AttributeError, TypeError) as err:
            raise InvalidValueError(
                f"msg must have LaserScan's fields (ranges, angle_min, angle_increment, "
                f"range_min, range_max): {err}"
            ) from None

    @property
    def num_beams(self) -> int:
        """``R``."""
        return int(self.ranges.numel())

    @property
    def full_circle(self) -> bool:
        """The beams cover the whole circle (``R |angle_increment| = 2 pi``)."""
        span = abs(self.angle_increment) * self.num_beams
        return abs(span - 2.0 * math.pi) <= FULL_CIRCLE_TOLERANCE

    def _counter_clockwise(self) -> tuple[torch.Tensor, float, float]:
        """``(ranges, angle_min, increment)`` with the beams in counter-clockwise order."""
        if self.angle_increment >= 0:
            return self.ranges, float(self.angle_min), float(self.angle_increment)
        last = self.angle_min + (self.num_beams - 1) * self.angle_increment
        return self.ranges.flip(0), float(last), -float(self.angle_increment)

    @property
    def heading_offset(self) -> float:
        """The angle, from the robot's heading, of the library sensor's heading: the first
        beam for a full circle (whose beam ``j`` is at ``2 pi j / R``), else the centre of the
        beams (a field of view is centred on its heading)."""
        _, a0, inc = self._counter_clockwise()
        if self.full_circle:
            return a0
        return a0 + (self.num_beams - 1) * inc / 2.0

    def sensor(
        self, base: RangeSensor | None = None, max_usable_range: float | None = None
    ) -> RangeSensor:
        """The :class:`~torch_explore.RangeSensor` whose beams are this scan's, with the
        inverse sensor model (hit, miss, clamps, threshold) of ``base`` (default
        :class:`RangeSensor`'s).

        Args:
            base: the inverse sensor model's source.
            max_usable_range: the usable range in metres (default ``range_max``): the
                sensor's ``max_range``, what a scan clears and hits at most (the smaller of it
                and ``range_max``); ``range_max`` becomes its ``max_reading``.

        Raises:
            InvalidValueError: ``max_usable_range`` is not a number above ``range_min``.
        """
        base = RangeSensor() if base is None else base
        _, _, inc = self._counter_clockwise()
        fov = 2.0 * math.pi if self.full_circle else max(inc * self.num_beams, 1e-9)
        usable = float(self.range_max)
        if max_usable_range is not None:
            check_real("max_usable_range", max_usable_range, minimum=self.range_min,
                       open_minimum=True, unit="metres")  # fmt: skip
            usable = min(usable, float(max_usable_range))
        reading = None if usable == float(self.range_max) else float(self.range_max)
        return dataclasses.replace(base, num_beams=self.num_beams, fov=min(fov, 2.0 * math.pi),
                                   max_range=usable, min_range=float(self.range_min),
                                   max_reading=reading)  # fmt: skip

    def beam_ranges(self) -> torch.Tensor:
        """`R` the readings in the order of :meth:`sensor`'s beams (counter-clockwise)."""
        return self._counter_clockwise()[0]

    def pose(self, robot: torch.Tensor) -> torch.Tensor:
        """The pose `3` ``(x, y, theta)`` to integrate the scan at, for a robot (sensor frame)
        at `2` ``(x, y)`` (heading 0) or `3` ``(x, y, yaw)``: its heading plus
        :attr:`heading_offset`."""
        check_tensor("robot", robot, trailing=(None,), expected="2 or 3", kind="float")
        if robot.shape not in ((2,), (3,)):
            raise InvalidShapeError(
                f"robot must be (x, y) or (x, y, yaw), got {tuple(robot.shape)}"
            )
        check_finite("robot", robot)
        yaw = float(robot[2]) if robot.shape[0] == 3 else 0.0
        theta = math.remainder(yaw + self.heading_offset, 2.0 * math.pi) % (2.0 * math.pi)
        return torch.cat((robot[:2], robot.new_tensor([theta])))
