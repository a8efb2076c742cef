"""CARMEN logs: the 2-D SLAM and exploration literature's recordings of real robots.

The classic datasets (Intel Research Lab, ACES, CSAIL, Freiburg 079, FHW, ... as the Robotics
Data Set Repository and its successors distribute them) are CARMEN logger files: one message a
line, plain or gzip-compressed text. :func:`read_carmen` reads their laser messages with the
robot's pose into the :class:`~torch_explore.replay.BagScan` records that
:func:`~torch_explore.replay.read_bag` returns, so :func:`~torch_explore.replay.replay` and
``torch-explore replay LOG`` take either.

Messages read (the others, ``ODOM``, ``NEFF``, ``SYNC``, ``RLASER``, ... are skipped):

* ``FLASER n r_1 ... r_n x y theta odom_x odom_y odom_theta ipc_timestamp hostname
  logger_timestamp``: the front laser, ``n`` readings over the front 180 degrees,
  counter-clockwise from -90 degrees: ``pi / n`` apart for an even ``n`` (180, 360: the last
  beam short of +90), ``pi / (n - 1)`` for an odd ``n`` (181, 361: both ends), as CARMEN and
  GMapping's reader lay them out; ``x y theta`` the laser's pose (corrected, in a "corrected"
  log), then the odometry's.
* ``ROBOTLASER1 laser_type start_angle field_of_view angular_resolution maximum_range accuracy
  remission_mode n r_1 ... r_n m v_1 ... v_m laser_x laser_y laser_theta robot_x robot_y
  robot_theta tv rv forward_safety side_safety turn_axis ipc_timestamp hostname
  logger_timestamp``: the beams' geometry given; the laser's pose, then the robot's.

A log with both takes ``ROBOTLASER1`` (``message="auto"``). No-return readings: a reading at or
past the scanner's maximum range means no return and becomes ``+inf`` (REP 117), which clears
free space out to the usable range and marks no hit. The maximum is ``ROBOTLASER1``'s
``maximum_range``; for ``FLASER``, the log's ``PARAM robot_front_laser_max`` (or
``laser_front_laser_max_range``) where it has one, else the largest reading in the log (what
the scanner reports for no return: 50 in the ACES log, whose PARAM lines omit it). The
returned scans' ``range_max`` is that maximum.
"""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import torch

from torch_explore.exceptions import InvalidValueError, MapFileError, RecordingFileError
from torch_explore.replay import BagScan
from torch_explore.sensing.laserscan import LaserScan

__all__ = ["CARMEN_MESSAGES", "CARMEN_POSES", "is_carmen_log", "read_carmen"]

#: The laser messages :func:`read_carmen` reads (``"auto"``: ROBOTLASER1 where the log has it).
CARMEN_MESSAGES = ("auto", "FLASER", "ROBOTLASER1")
#: The poses it can attach: the laser's (corrected, in a corrected log) or the odometry's.
CARMEN_POSES = ("laser", "odometry")
#: PARAM names of the front laser's maximum range, in order of preference.
_RANGE_PARAMS = ("robot_front_laser_max", "laser_front_laser_max_range")
#: Message names a CARMEN log's lines start with (a log is recognised by them).
_KNOWN = {"PARAM", "SYNC", "ODOM", "FLASER", "RLASER", "LASER3", "LASER4", "ROBOTLASER0",
          "ROBOTLASER1", "ROBOTLASER2", "RAWLASER1", "RAWLASER2", "RAWLASER3", "RAWLASER4",
          "TRUEPOS", "NEFF", "GPSNMEA", "GPSGGA"}  # fmt: skip


def _lines(path: Path) -> list[str]:
    """The log's lines, gzip-compressed or not (by its first bytes)."""
    try:
        with path.open("rb") as fh:
            gz = fh.read(2) == b"\x1f\x8b"
        raw = gzip.decompress(path.read_bytes()) if gz else path.read_bytes()
        return raw.decode("utf-8", errors="replace").splitlines()
    except FileNotFoundError:
        raise RecordingFileError(f"no CARMEN log at {path}") from None
    except (OSError, EOFError, gzip.BadGzipFile) as err:
        raise RecordingFileError(f"cannot read the CARMEN log {path}: {err}") from None


def is_carmen_log(path: str | Path) -> bool:
    """Whether ``path`` is a file whose first message line is a CARMEN message (a bag is a
    ``.bag`` file or a folder: False)."""
    p = Path(path)
    if not p.is_file() or p.suffix == ".bag":
        return False
    try:
        lines = _lines(p)
    except MapFileError:
        return False
    for line in lines[:200]:
        word = line.split(maxsplit=1)[0] if line.strip() else ""
        if word and not word.startswith("#"):
            return word in _KNOWN
    return False


def _number(word: str, what: str, where: str) -> float:
    try:
        return float(word)
    except ValueError:
        raise InvalidValueError(f"{where}: {what} must be a number, got {word!r}") from None


def _flaser(fields: list[str], where: str) -> tuple:
    """``(angle_min, increment, maximum or None, readings, laser pose, odometry, stamp)``."""
    n = _count(fields, 1, where)
    if len(fields) < 2 + n + 7:
        raise InvalidValueError(
            f"{where}: FLASER with {n} readings needs at least {2 + n + 7} fields "
            f"(readings, laser pose, odometry, timestamp), got {len(fields)}"
        )
    readings = [_number(v, "a reading", where) for v in fields[2 : 2 + n]]
    tail = [_number(v, "a pose or timestamp", where) for v in fields[2 + n : 2 + n + 7]]
    increment = math.pi / (n - 1) if n % 2 and n > 1 else math.pi / n
    return -math.pi / 2, increment, None, readings, tuple(tail[0:3]), tuple(tail[3:6]), tail[6]


def _robotlaser(fields: list[str], where: str) -> tuple:
    if len(fields) < 9:
        raise InvalidValueError(f"{where}: ROBOTLASER1 needs at least 9 fields, got {len(fields)}")
    start, _, resolution, maximum = (_number(v, "a beam setting", where) for v in fields[2:6])
    n = _count(fields, 8, where)
    at = 9 + n
    m = _count(fields, at, where, least=0) if len(fields) > at else -1  # remissions
    need = at + 1 + max(m, 0) + 12
    if m < 0 or len(fields) < need:
        raise InvalidValueError(
            f"{where}: ROBOTLASER1 with {n} readings needs at least {need} fields, got "
            f"{len(fields)}"
        )
    readings = [_number(v, "a reading", where) for v in fields[9:at]]
    tail = [_number(v, "a pose or timestamp", where) for v in fields[at + 1 + m : need]]
    return start, resolution, maximum, readings, tuple(tail[0:3]), tuple(tail[3:6]), tail[11]


def _count(fields: list[str], i: int, where: str, least: int = 1) -> int:
    """The count at ``fields[i]`` (of readings: at least one; of remissions: ``least`` 0)."""
    try:
        n = int(fields[i])
    except (IndexError, ValueError):
        got = fields[i] if i < len(fields) else "nothing"
        raise InvalidValueError(f"{where}: expected a number of readings, got {got!r}") from None
    if n < least:
        need = "a scan needs at least one reading" if least else "a count cannot be negative"
        raise InvalidValueError(f"{where}: {need}, got {n}")
    return n


def read_carmen(path: str | Path, pose: str = "laser", message: str = "auto") -> list[BagScan]:
    """The laser scans of a CARMEN log with the poses they were taken at.

    Args:
        path: the log, plain text or gzip-compressed (``.log``, ``.clf``, ``.gz``).
        pose: ``"laser"`` (default: the laser's pose, the corrected one in a corrected log)
            or ``"odometry"`` (FLASER's odometry, ROBOTLASER1's robot pose).
        message: ``"auto"`` (ROBOTLASER1 where the log has it, else FLASER), ``"FLASER"`` or
            ``"ROBOTLASER1"``.

    Returns:
        One :class:`~torch_explore.replay.BagScan` per laser message, in the log's order:
        ``stamp`` the message's ``ipc_timestamp``, ``scan`` a
        :class:`~torch_explore.LaserScan` (no-return readings ``+inf``, ``range_min`` 0,
        ``range_max`` the scanner's maximum), ``pose`` ``(x, y, theta)``.

    Raises:
        RecordingFileError: no file at ``path``, or one that cannot be read (a broken gzip
            stream; a :class:`~torch_explore.exceptions.MapFileError`).
        InvalidValueError: an unknown ``pose`` or ``message``; a laser message that cannot be
            read (the line number and what is wrong are named); no laser message of the kind
            asked for (the message types the log holds are named).

    Example:
        >>> import tempfile, os
        >>> line = "FLASER 3 1.0 50 2.5 0.1 0.2 0.0 0 0 0 12.5 host 12.5"
        >>> with tempfile.NamedTemporaryFile("w", suffix=".log", delete=False) as fh:
        ...     _ = fh.write("PARAM robot_front_laser_max 50 host 0\\n" + line + "\\n")
        >>> scan = read_carmen(fh.name)[0]
        >>> scan.pose, scan.scan.ranges.tolist(), scan.scan.range_max
        ((0.1, 0.2, 0.0), [1.0, inf, 2.5], 50.0)
        >>> os.unlink(fh.name)
    """
    if pose not in CARMEN_POSES:
        raise InvalidValueError(f"pose must be one of {', '.join(CARMEN_POSES)}, got {pose!r}")
    if message not in CARMEN_MESSAGES:
        raise InvalidValueError(
            f"message must be one of {', '.join(CARMEN_MESSAGES)}, got {message!r}"
        )
    path = Path(path)
    lines = _lines(path)
    seen: dict[str, int] = {}
    params: dict[str, str] = {}
    for line in lines:
        fields = line.split()
        if fields and not fields[0].startswith("#"):
            seen[fields[0]] = seen.get(fields[0], 0) + 1
            if fields[0] == "PARAM" and len(fields) >= 3:
                params[fields[1]] = fields[2]
    kind = message
    if kind == "auto":
        kind = "ROBOTLASER1" if seen.get("ROBOTLASER1") else "FLASER"
    if not seen.get(kind):
        held = ", ".join(f"{k} ({v})" for k, v in sorted(seen.items())) or "none"
        raise InvalidValueError(f"{path} has no {kind} message; its messages: {held}")
    parse = _flaser if kind == "FLASER" else _robotlaser
    raw = []
    for i, line in enumerate(lines, 1):
        fields = line.split()
        if fields and fields[0] == kind:
            raw.append(parse(fields, f"{path.name} line {i}"))
    maximum = _flaser_maximum(params, raw) if kind == "FLASER" else None
    out = []
    for angle_min, increment, top, readings, laser, odometry, stamp in raw:
        top = maximum if top is None else top
        r = torch.tensor(readings, dtype=torch.float64)
        r = torch.where(r >= top, torch.full_like(r, math.inf), r)  # no return: REP 117
        scan = LaserScan(r, angle_min, increment, 0.0, float(top))
        out.append(BagScan(stamp, scan, laser if pose == "laser" else odometry))
    return out


def _flaser_maximum(params: dict[str, str], raw: list[tuple]) -> float:
    """The front laser's maximum range: a PARAM line's, else the log's largest reading."""
    for name in _RANGE_PARAMS:
        if name in params:
            try:
                value = float(params[name])
            except ValueError:
                continue
            if math.isfinite(value) and value > 0:
                return value
    return max(max(r[3]) for r in raw)
