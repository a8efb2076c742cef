"""Replay a recorded robot: scans and poses from a ROS 1 or ROS 2 bag, through MapUpdate and the
Planner, scan by scan (the ``replay`` extra: ``pip install torch-explore[replay]``).

What the robot would have decided: the belief is built from the bag's ``sensor_msgs/LaserScan``
messages (REP 117 readings as :class:`~torch_explore.LaserScan` defines them) at the poses the
bag recorded, and the :class:`~torch_explore.Planner` decides at every scan (or every
``every``-th) on the belief so far. The robot did not follow those decisions: the poses are the
recording's. Bags are read with `rosbags <https://gitlab.com/ternaris/rosbags>`_ (pure Python, no
ROS install); messages are deserialised from the bag's own definitions, or from the standard
ROS 1 Noetic / ROS 2 Humble definitions when the bag has none.

Poses come from one of:

* a topic of ``nav_msgs/Odometry``, ``geometry_msgs/PoseStamped`` or
  ``geometry_msgs/PoseWithCovarianceStamped``: the pose of the scanner (an offset between base
  and scanner is not applied; give ``pose="tf"`` for that);
* ``pose="tf"``: ``/tf`` and ``/tf_static`` (``tf2_msgs/TFMessage``), the transform from
  ``fixed_frame`` to each scan's ``header.frame_id`` composed along the tf tree.

A pose at a scan's stamp is interpolated linearly between the two nearest samples (the yaw along
the shorter arc); a scan outside the samples' time span is skipped and counted, never
extrapolated. Everything is planar: ``z``, roll and pitch are dropped.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import time
from bisect import bisect_left
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import torch

from torch_explore._checks import check_instance, check_positive_int, check_real
from torch_explore.exceptions import (
    ConfigurationError,
    InvalidShapeError,
    InvalidValueError,
    RecordingFileError,
    TorchExploreError,
)
from torch_explore.planning.config import ExplorationConfig
from torch_explore.planning.planner import Planner
from torch_explore.sensing.laserscan import LaserScan
from torch_explore.world.grid import OccupancyGrid
from torch_explore.world.maps import save_ros_map

__all__ = [
    "MAX_REPLAY_CELLS",
    "POSE_TYPES",
    "BagScan",
    "PoseTrack",
    "ReplayResult",
    "TransformTree",
    "STEP_COLUMNS",
    "read_bag",
    "replay",
    "replay_bag",
    "write_bag",
    "write_replay",
]

#: Message types a pose topic may carry.
POSE_TYPES = (
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
)
_TF_TYPE = "tf2_msgs/msg/TFMessage"
_SCAN_TYPE = "sensor_msgs/msg/LaserScan"


def _stamp(header) -> float:
    """A ``std_msgs/Header``'s stamp in seconds."""
    return float(header.stamp.sec) + 1e-9 * float(header.stamp.nanosec)


def _yaw(q) -> float:
    """The yaw of a quaternion (``x, y, z, w``), radians."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]):
    """The planar transform ``a * b`` (``b`` expressed in ``a``'s child frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


class PoseTrack:
    """Planar poses ``(x, y, yaw)`` sampled in time, interpolated between samples.

    Args:
        stamps: the samples' times in seconds, in any order (sorted here; of equal stamps the
            last one given is kept).
        poses: one ``(x, y, yaw)`` per stamp.
    """

    def __init__(self, stamps: Sequence[float], poses: Sequence[tuple[float, float, float]]):
        if len(stamps) != len(poses):
            raise InvalidValueError(f"{len(stamps)} stamps for {len(poses)} poses")
        by_time = dict(zip(stamps, poses, strict=True))
        self.stamps = sorted(by_time)
        self.poses = [tuple(float(v) for v in by_time[t]) for t in self.stamps]

    def __len__(self) -> int:
        return len(self.stamps)

    def at(self, t: float) -> tuple[float, float, float] | None:
        """The pose at time ``t`` (linear in ``x, y``, the yaw along the shorter arc), or None
        outside ``[first stamp, last stamp]``."""
        if not self.stamps or t < self.stamps[0] or t > self.stamps[-1]:
            return None
        i = bisect_left(self.stamps, t)
        if self.stamps[i] == t or i == 0:
            return self.poses[i]
        (t0, p0), (t1, p1) = (
            (self.stamps[i - 1], self.poses[i - 1]),
            (self.stamps[i], self.poses[i]),
        )
        w = (t - t0) / (t1 - t0)
        turn = math.remainder(p1[2] - p0[2], 2.0 * math.pi)
        return (p0[0] + w * (p1[0] - p0[0]), p0[1] + w * (p1[1] - p0[1]),
                math.remainder(p0[2] + w * turn, 2.0 * math.pi))  # fmt: skip


class TransformTree:
    """A planar tf tree: each child frame's transform from its parent, static or over time."""

    def __init__(self) -> None:
        self.parent: dict[str, str] = {}
        self.static: dict[str, tuple[float, float, float]] = {}
        self.samples: dict[str, tuple[list[float], list[tuple[float, float, float]]]] = {}
        self._tracks: dict[str, PoseTrack] = {}

    def add(self, parent: str, child: str, stamp: float, pose, static: bool = False) -> None:
        """Record the transform ``parent -> child`` (``pose`` ``(x, y, yaw)``) at ``stamp``.

        Raises:
            InvalidValueError: ``child`` has another parent already, or the transform closes
                a cycle (the frames on it named: a tf tree is a tree).
        """
        parent, child = parent.lstrip("/"), child.lstrip("/")
        known = self.parent.get(child)
        if known is not None and known != parent:
            raise InvalidValueError(
                f"frame {child!r} has two parents in the tf tree: {known!r} and {parent!r}"
            )
        if known is None:  # a new edge: walking up from the parent must not reach the child
            chain, at = [child, parent], parent
            while at in self.parent and at != child:
                at = self.parent[at]
                chain.append(at)
            if at == child:
                raise InvalidValueError(
                    f"the transform {parent!r} -> {child!r} closes a cycle in the tf tree: "
                    f"{' -> '.join(reversed(chain))}"
                )
        self.parent[child] = parent
        if static:
            self.static[child] = tuple(pose)
        else:
            times, poses = self.samples.setdefault(child, ([], []))
            times.append(stamp)
            poses.append(tuple(pose))
            self._tracks.pop(child, None)

    def lookup(self, fixed: str, frame: str, t: float) -> tuple[float, float, float] | None:
        """The pose of ``frame`` in ``fixed`` at time ``t``, or None when a transform along the
        chain has no sample around ``t``.

        Raises:
            InvalidValueError: ``frame`` is not connected to ``fixed``.
        """
        fixed, frame = fixed.lstrip("/"), frame.lstrip("/")
        pose, chain, at = (0.0, 0.0, 0.0), [frame], frame
        while at != fixed:
            if at not in self.parent:
                raise InvalidValueError(
                    f"no tf chain from {fixed!r} to {frame!r}: the chain "
                    f"{' <- '.join(chain)} ends at {at!r}, which has no parent "
                    f"(frames with a parent: {', '.join(sorted(self.parent)) or 'none'})"
                )
            if at in self.static:
                step = self.static[at]
            else:
                if at not in self._tracks:
                    self._tracks[at] = PoseTrack(*self.samples[at])
                step = self._tracks[at].at(t)
                if step is None:
                    return None
            pose = _compose(step, pose)
            at = self.parent[at]
            chain.append(at)
        return pose


@dataclass(frozen=True)
class BagScan:
    """One scan of a bag and the scanner's pose when it was taken.

    Attributes:
        stamp: the scan's ``header.stamp``, seconds.
        scan: the readings and their geometry.
        pose: ``(x, y, yaw)`` of the scanner in the fixed frame, or None (no pose at that time).
    """

    stamp: float
    scan: LaserScan
    pose: tuple[float, float, float] | None


def _rosbags():
    try:
        import rosbags.highlevel
        import rosbags.rosbag1
        import rosbags.rosbag2
        import rosbags.typesys
    except ImportError as err:
        raise ConfigurationError(
            "reading and writing bags needs rosbags: pip install 'torch-explore[replay]'"
        ) from err
    return rosbags


def _open(path: Path):
    rb = _rosbags()
    AnyReader, Stores, get_typestore = (rb.highlevel.AnyReader, rb.typesys.Stores,
                                        rb.typesys.get_typestore)  # fmt: skip
    if not path.exists():
        raise ConfigurationError(f"no bag at {path}")
    store = Stores.ROS1_NOETIC if path.is_file() and path.suffix == ".bag" else Stores.ROS2_HUMBLE
    return AnyReader([path], default_typestore=get_typestore(store))


def _messages(path: Path, scan_topic: str, pose: str) -> tuple:
    """``(tf tree, pose track samples, (stamp, frame, scan) list)`` of a bag's messages."""
    with _open(path) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        listing = ", ".join(f"{t} ({m})" for t, m in sorted(topics.items())) or "none"

        def connections(topic: str, types: Sequence[str]):
            if topic not in topics:
                raise InvalidValueError(f"the bag has no topic {topic!r}; its topics: {listing}")
            if topics[topic] not in types:
                raise InvalidValueError(
                    f"topic {topic!r} carries {topics[topic]}, expected {' or '.join(types)}"
                )
            return [c for c in reader.connections if c.topic == topic]

        scans = connections(scan_topic, (_SCAN_TYPE,))
        if pose == "tf":
            sources = connections("/tf", (_TF_TYPE,))
            sources += [c for c in reader.connections if c.topic == "/tf_static"]
        else:
            sources = connections(pose, POSE_TYPES)
        tree, track, raw = TransformTree(), ([], []), []
        for conn, _, data in reader.messages(connections=scans + sources):
            msg = reader.deserialize(data, conn.msgtype)
            if conn.topic == scan_topic:
                raw.append((_stamp(msg.header), msg.header.frame_id, LaserScan.from_msg(msg)))
            elif conn.msgtype == _TF_TYPE:
                for tf in msg.transforms:
                    tr, q = tf.transform.translation, tf.transform.rotation
                    tree.add(tf.header.frame_id, tf.child_frame_id, _stamp(tf.header),
                             (tr.x, tr.y, _yaw(q)), static=conn.topic == "/tf_static")  # fmt: skip
            else:
                p = msg.pose.pose if hasattr(msg.pose, "pose") else msg.pose
                track[0].append(_stamp(msg.header))
                track[1].append((p.position.x, p.position.y, _yaw(p.orientation)))
    return tree, track, raw


def read_bag(
    path: str | Path,
    scan_topic: str = "/scan",
    pose: str = "/odom",
    fixed_frame: str = "map",
) -> Iterator[BagScan]:
    """The scans of a ROS 1 (``.bag`` file) or ROS 2 (folder) bag with the scanner's poses.

    Args:
        path: the bag.
        scan_topic: the ``sensor_msgs/LaserScan`` topic.
        pose: a pose topic (:data:`POSE_TYPES`) or ``"tf"`` (``/tf`` and ``/tf_static``).
        fixed_frame: with ``pose="tf"``, the frame the map is built in.

    Yields:
        :class:`BagScan`, in the order of the scans' stamps.

    Raises:
        ConfigurationError: rosbags is not installed, or there is no bag at ``path``.
        RecordingFileError: the bag cannot be read (cut, empty, a folder without its
            metadata, a foreign file: the reader's error is the cause).
        InvalidValueError: a topic is missing or carries another message type (the message
            lists the bag's topics and types), or a scan's readings are malformed.
    """
    path = Path(path)
    try:
        tree, track, raw = _messages(path, scan_topic, pose)
    except TorchExploreError:  # (the library's own verdicts: a missing topic, a bad scan)
        raise
    except Exception as err:  # a cut, empty or foreign file: the reader's error as the cause
        raise RecordingFileError(
            f"{path}: cannot read the bag ({type(err).__name__}: {' '.join(str(err).split())})"
        ) from err
    poses = PoseTrack(*track)
    for stamp, frame, scan in sorted(raw, key=lambda r: r[0]):
        at = tree.lookup(fixed_frame, frame, stamp) if pose == "tf" else poses.at(stamp)
        yield BagScan(stamp, scan, at)


@dataclass(frozen=True)
class ReplayResult:
    """A replayed recording.

    Attributes:
        belief: the final belief `H x W`.
        stamps: `N` the stamps of the scans integrated, seconds from the first one.
        poses: `N x 3` the scanner's poses ``(x, y, yaw)`` at those scans.
        decided: `N` bool, the Planner decided at that scan.
        targets: `N x 2` (or `N x 3` over headings) the decisions' targets (NaN where none).
        values: `N` the best candidate's value in bits (NaN where no decision).
        backtracked: `N` bool, the decision was to backtrack.
        exhausted: `N` bool, nothing informative was left.
        entropy: `N` the belief's entropy after each scan, bits.
        decision_seconds: `N` each decision's time (NaN where none).
        skipped: scans without a pose at their stamp (not integrated).
        config: the configuration the Planner ran with (its sensor: the scans').
    """

    belief: OccupancyGrid
    stamps: torch.Tensor
    poses: torch.Tensor
    decided: torch.Tensor
    targets: torch.Tensor
    values: torch.Tensor
    backtracked: torch.Tensor
    exhausted: torch.Tensor
    entropy: torch.Tensor
    decision_seconds: torch.Tensor
    skipped: int
    config: ExplorationConfig = field(repr=False)

    @property
    def num_scans(self) -> int:
        """``N``, the scans integrated."""
        return int(self.stamps.numel())


#: The most cells of the grid a replay sizes to its scans (2^27, 512 MB of float32 log-odds:
#: 580 m square at 5 cm), checked before it is allocated (one outlier pose far away would
#: otherwise take gigabytes).
MAX_REPLAY_CELLS = 1 << 27


def _bounds(scans: Sequence[BagScan], resolution: float, margin: float, usable: float):
    """``(shape, origin)`` of a grid holding every pose and every finite reading it integrates
    (those in ``[range_min, range_max]``, each reaching at most the ``usable`` range; the free
    space of ``+inf`` readings is kept where it falls inside)."""
    xs, ys = [], []
    for s in scans:
        r = s.scan.ranges
        used = r.isfinite() & (r >= s.scan.range_min) & (r <= s.scan.range_max)
        reach = min(float(r[used].max()) if bool(used.any()) else 0.0, usable)
        xs += [s.pose[0] - reach, s.pose[0] + reach]
        ys += [s.pose[1] - reach, s.pose[1] + reach]
    x0, y0 = min(xs) - margin, min(ys) - margin
    w = math.ceil((max(xs) + margin - x0) / resolution)
    h = math.ceil((max(ys) + margin - y0) / resolution)
    return (h, w), (x0, y0)


def replay(
    scans: Sequence[BagScan],
    config: ExplorationConfig | None = None,
    resolution: float = 0.05,
    every: int = 1,
    seed: int = 0,
    margin: float = 0.5,
    grid: OccupancyGrid | None = None,
    on_scan=None,
    max_usable_range: float | None = None,
) -> ReplayResult:
    """Build the belief scan by scan and let the Planner decide at every ``every``-th scan.

    The grid covers every pose and every reading with ``margin`` metres to spare, unless
    ``grid`` gives the initial belief (a prior map, or the geometry to build the map in). The
    Planner's sensor is the scans' (:meth:`LaserScan.sensor` with ``config.sensor``'s inverse
    sensor model), so its MI predicts what this scanner would see; the Planner keeps its
    ActionHistory across the scans, as on the robot.

    Args:
        scans: :class:`BagScan` in time order (from :func:`read_bag`, or built by hand).
        config: the exploration configuration (default :class:`ExplorationConfig`'s); its
            ``sensor`` gives the inverse sensor model.
        resolution: the grid's cell size, metres.
        every: decide at every ``every``-th scan integrated (the first scan included).
        seed: the Planner's seed.
        margin: metres of grid beyond the farthest reading.
        grid: an unbatched initial belief `H x W` (default: unknown, sized as above);
            ``resolution`` and ``margin`` are then unused.
        on_scan: called with the scan's index after each scan (a progress bar's ``update``).
        max_usable_range: the usable range in metres (default: the scans' ``range_max``): what
            a scan clears and hits at most, and the Planner's sensor range
            (:meth:`LaserScan.sensor`); returns past it clear free space to it and mark no
            hit, as gmapping's ``maxUrange``.

    Returns:
        A :class:`ReplayResult`.

    Raises:
        InvalidValueError: no scan with a pose, scans of different beam geometry, or bad
            ``resolution`` / ``every`` / ``margin``.
        InvalidShapeError: ``grid`` is batched.
        OutOfMapError: a pose lies outside ``grid``.
    """
    config = ExplorationConfig() if config is None else config
    check_instance("config", config, ExplorationConfig, ConfigurationError)
    check_real("resolution", resolution, minimum=0.0, open_minimum=True, unit="metres")
    check_real("margin", margin, minimum=0.0, unit="metres")
    check_positive_int("every", every)
    posed = [s for s in scans if s.pose is not None]
    if not posed:
        raise InvalidValueError(
            f"none of the {len(scans)} scans has a pose at its stamp: check the pose source "
            "and, with tf, the fixed frame"
        )
    first = posed[0].scan
    geometry = (first.num_beams, first.angle_min, first.angle_increment, first.range_max)
    for i, s in enumerate(posed):
        g = (s.scan.num_beams, s.scan.angle_min, s.scan.angle_increment, s.scan.range_max)
        if g != geometry:
            raise InvalidValueError(
                f"scan {i} has (beams, angle_min, angle_increment, range_max) = {g}, the first "
                f"{geometry}: one replay takes one scanner's scans"
            )
    sensor = first.sensor(config.sensor, max_usable_range)
    config = replace(config, sensor=sensor)
    if grid is None:
        shape, origin = _bounds(posed, resolution, margin, sensor.max_range)
        if shape[0] * shape[1] > MAX_REPLAY_CELLS:
            xy = torch.tensor([s.pose[:2] for s in posed], dtype=torch.float64)
            far = int((xy - xy.median(dim=0).values).norm(dim=1).argmax())
            raise InvalidValueError(
                f"the scans' poses and readings span a grid of {shape[0]} x {shape[1]} cells at "
                f"{resolution:g} m, more than MAX_REPLAY_CELLS = {MAX_REPLAY_CELLS}; the pose "
                f"farthest from the others is scan {far} at {tuple(posed[far].pose[:2])}: drop "
                "outlier poses, give grid=, a coarser resolution or a shorter usable range"
            )
        belief = OccupancyGrid.unknown(shape, resolution, origin, dtype=torch.float32)
    elif not isinstance(grid, OccupancyGrid) or grid.logodds.ndim != 2:
        raise InvalidShapeError(
            f"grid must be one H x W OccupancyGrid, got {type(grid).__name__} of shape "
            f"{tuple(getattr(getattr(grid, 'logodds', None), 'shape', ()))}"
        )
    else:
        belief = grid
    planner = Planner(config, seed=seed)
    n, dims = len(posed), config.pose_dims
    out = {
        "targets": torch.full((n, dims), math.nan, dtype=torch.float64),
        "values": torch.full((n,), math.nan, dtype=torch.float64),
        "seconds": torch.full((n,), math.nan, dtype=torch.float64),
        "decided": torch.zeros(n, dtype=torch.bool),
        "backtracked": torch.zeros(n, dtype=torch.bool),
        "exhausted": torch.zeros(n, dtype=torch.bool),
        "entropy": torch.zeros(n, dtype=torch.float64),
    }
    for i, s in enumerate(posed):
        robot = torch.tensor(s.pose, dtype=torch.float64)
        at = s.scan.pose(robot)
        belief = belief.integrate_scan(at.to(belief.logodds.dtype), s.scan.beam_ranges(), sensor)
        out["entropy"][i] = float(belief.entropy())
        if i % every == 0:
            start = time.perf_counter()
            decision = planner.decide(belief, at[:dims].to(belief.logodds.dtype))
            out["seconds"][i] = time.perf_counter() - start
            out["decided"][i] = True
            out["targets"][i] = decision.target.double()
            out["values"][i] = float(decision.value)
            out["backtracked"][i] = bool(decision.backtracked)
            out["exhausted"][i] = bool(decision.exhausted)
        if on_scan is not None:
            on_scan(i)
    stamps = torch.tensor([s.stamp for s in posed], dtype=torch.float64)
    return ReplayResult(
        belief=belief, stamps=stamps - stamps[0],
        poses=torch.tensor([s.pose for s in posed], dtype=torch.float64),
        decided=out["decided"], targets=out["targets"], values=out["values"],
        backtracked=out["backtracked"], exhausted=out["exhausted"], entropy=out["entropy"],
        decision_seconds=out["seconds"], skipped=len(scans) - n, config=config,
    )  # fmt: skip


def replay_bag(
    path: str | Path,
    scan_topic: str = "/scan",
    pose: str = "/odom",
    fixed_frame: str = "map",
    **kwargs,
) -> ReplayResult:
    """:func:`replay` of :func:`read_bag`'s scans (``kwargs`` go to :func:`replay`; a CARMEN
    log's scans: :func:`torch_explore.read_carmen`)."""
    return replay(list(read_bag(path, scan_topic, pose, fixed_frame)), **kwargs)


#: The columns of a replay's ``steps.csv``, one row per scan integrated.
STEP_COLUMNS = ("scan", "stamp", "x", "y", "yaw", "entropy", "decided", "target_x", "target_y",
                "target_theta", "value", "backtracked", "exhausted", "decision_ms")  # fmt: skip


def write_replay(result: ReplayResult, out: str | Path, figure: bool = True) -> Path:
    """Write a replay to a folder: ``map.yaml`` + ``map.pgm`` (:func:`save_ros_map`, trinary),
    ``steps.csv`` (one row per scan: pose, entropy, the decision; :data:`STEP_COLUMNS`),
    ``summary.json`` and, with ``figure``, ``replay.png`` (the belief, the path and the
    decisions' targets).

    Returns:
        The folder.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    save_ros_map(result.belief, out / "map.yaml")
    with open(out / "steps.csv", "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(STEP_COLUMNS)
        for i in range(result.num_scans):
            t = result.targets[i].tolist() + [math.nan] * (3 - result.targets.shape[1])
            writer.writerow([i, f"{float(result.stamps[i]):.9f}",
                             *(f"{v:.6f}" for v in result.poses[i].tolist()),
                             f"{float(result.entropy[i]):.3f}", int(result.decided[i]),
                             *(f"{v:.6f}" for v in t), f"{float(result.values[i]):.4f}",
                             int(result.backtracked[i]), int(result.exhausted[i]),
                             f"{1e3 * float(result.decision_seconds[i]):.3f}"])  # fmt: skip
    decided = result.decided
    summary = {
        "scans": result.num_scans,
        "skipped_without_pose": result.skipped,
        "decisions": int(decided.sum()),
        "backtracked": int(result.backtracked.sum()),
        "exhausted_at_scan": int(result.exhausted.nonzero()[0, 0]) if result.exhausted.any()
        else None,
        "entropy_first_scan_bits": float(result.entropy[0]),
        "entropy_last_scan_bits": float(result.entropy[-1]),
        "path_length_m": float(result.poses[1:, :2].sub(result.poses[:-1, :2]).norm(dim=-1).sum()),
        "mean_decision_ms": float(1e3 * result.decision_seconds[decided].mean())
        if decided.any() else None,
        "grid": {"shape": list(result.belief.shape), "resolution": result.belief.resolution,
                 "origin": list(result.belief.origin)},
        "strategy": str(result.config.strategy), "samples": result.config.samples,
        "sensor": {"beams": result.config.sensor.num_beams, "fov": result.config.sensor.fov,
                   "range_min": result.config.sensor.min_range,
                   "range_max": result.config.sensor.max_range},
    }  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if figure:
        from torch_explore.plotting import plot_replay, plt

        fig = plot_replay(result)
        fig.savefig(out / "replay.png", dpi=110)
        plt.close(fig)
    return out


def write_bag(
    path: str | Path,
    stamps: Sequence[float],
    poses: torch.Tensor,
    scans: Sequence[LaserScan],
    ros: int = 2,
    pose: str = "odom",
    laser_offset: tuple[float, float, float] = (0.0, 0.0, 0.0),
    map_to_odom: tuple[float, float, float] = (0.0, 0.0, 0.0),
    overwrite: bool = False,
) -> Path:
    """Write scans and poses as a ROS bag, as a robot would record them (for example from a
    simulated trial, to try :func:`replay_bag`).

    Args:
        path: a ``.bag`` file (``ros=1``) or a folder to create (``ros=2``, sqlite3 storage).
        stamps: `N` the scans' times in seconds (> 0).
        poses: `N x 3` the robot base's poses ``(x, y, yaw)`` in the map frame at those times.
        scans: `N` :class:`LaserScan`, on ``/scan`` in frame ``laser``.
        ros: 1 or 2.
        pose: ``"odom"``: ``nav_msgs/Odometry`` on ``/odom`` (frame ``map``, the scanner's
            pose: ``laser_offset`` applied); ``"tf"``: ``/tf`` with ``odom -> base_link`` at
            every stamp and ``/tf_static`` with ``map -> odom`` (``map_to_odom``) and
            ``base_link -> laser`` (``laser_offset``).
        laser_offset: the scanner's pose ``(x, y, yaw)`` on the base.
        map_to_odom: with ``pose="tf"``, the odometry frame's pose in the map.
        overwrite: replace a bag already at ``path`` (else refused).

    Returns:
        The bag's path.

    Raises:
        ConfigurationError: rosbags is not installed.
        InvalidValueError: lengths that differ, ``ros`` other than 1 or 2, an unknown ``pose``,
            stamps that are not positive, finite and increasing, poses that are not finite, or
            a bag at ``path`` without ``overwrite``.
    """
    rb = _rosbags()
    if ros not in (1, 2):
        raise InvalidValueError(f"ros must be 1 or 2, got {ros!r}")
    if pose not in ("odom", "tf"):
        raise InvalidValueError(f"pose must be 'odom' or 'tf', got {pose!r}")
    poses = torch.as_tensor(poses, dtype=torch.float64)
    if not (len(stamps) == poses.shape[0] == len(scans)) or poses.shape[-1] != 3:
        raise InvalidValueError(
            f"stamps ({len(stamps)}), poses ({tuple(poses.shape)}, N x 3) and scans "
            f"({len(scans)}) must describe the same N scans"
        )
    times = [check_real("stamps", t, minimum=0.0, open_minimum=True, unit="seconds")
             for t in stamps]  # fmt: skip
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            raise InvalidValueError(
                f"stamps must increase: stamp {i} ({times[i]:g} s) is not after stamp {i - 1} "
                f"({times[i - 1]:g} s)"
            )
    if not bool(torch.isfinite(poses).all()):
        bad = int(torch.nonzero(~torch.isfinite(poses).all(dim=-1))[0])
        raise InvalidValueError(f"poses must be finite, got {poses[bad].tolist()} at scan {bad}")
    import numpy as np

    store = rb.typesys.get_typestore(
        rb.typesys.Stores.ROS1_NOETIC if ros == 1 else rb.typesys.Stores.ROS2_HUMBLE
    )
    if _TF_TYPE not in store.types:  # ROS 1 Noetic's store lacks tf2_msgs
        store.register(rb.typesys.get_types_from_msg(
            "geometry_msgs/TransformStamped[] transforms", _TF_TYPE))  # fmt: skip
    T = store.types  # the message classes
    path = Path(path)
    if path.exists():
        if not overwrite:
            raise InvalidValueError(f"{path} exists: pass overwrite=True to replace it")
        if path.is_dir():
            shutil.rmtree(path)
        else:
            path.unlink()

    def header(t: float, frame: str):
        stamp = T["builtin_interfaces/msg/Time"](sec=int(t), nanosec=round((t % 1.0) * 1e9))
        if ros == 1:
            return T["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def quaternion(yaw: float):
        return T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2.0),
                                                 w=math.cos(yaw / 2.0))  # fmt: skip

    def transform(t: float, parent: str, child: str, p):
        return T["geometry_msgs/msg/TransformStamped"](
            header=header(t, parent), child_frame_id=child,
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=0.0),
                rotation=quaternion(p[2])))  # fmt: skip

    def inverse(p):
        c, s = math.cos(p[2]), math.sin(p[2])
        return (-(c * p[0] + s * p[1]), s * p[0] - c * p[1], -p[2])

    serialize = store.serialize_ros1 if ros == 1 else store.serialize_cdr
    writer = rb.rosbag1.Writer(path) if ros == 1 else rb.rosbag2.Writer(path, version=9)
    with writer:
        conn = {"scan": writer.add_connection("/scan", _SCAN_TYPE, typestore=store)}
        if pose == "odom":
            conn["odom"] = writer.add_connection("/odom", POSE_TYPES[0], typestore=store)
        else:
            conn["tf"] = writer.add_connection("/tf", _TF_TYPE, typestore=store)
            conn["static"] = writer.add_connection("/tf_static", _TF_TYPE, typestore=store)

        def write(name: str, t: float, msg) -> None:
            writer.write(conn[name], round(t * 1e9), serialize(msg, msg.__msgtype__))

        if pose == "tf":
            t0 = float(stamps[0])
            write("static", t0, T[_TF_TYPE](transforms=[
                transform(t0, "map", "odom", map_to_odom),
                transform(t0, "base_link", "laser", laser_offset)]))  # fmt: skip
        zeros = np.zeros(0, dtype=np.float32)
        for t, p, scan in zip(stamps, poses.tolist(), scans, strict=True):
            t = float(t)
            if pose == "odom":
                x, y, yaw = _compose(p, laser_offset)
                cov = np.zeros(36, dtype=np.float64)
                msg = T[POSE_TYPES[0]](
                    header=header(t, "map"), child_frame_id="laser",
                    pose=T["geometry_msgs/msg/PoseWithCovariance"](
                        pose=T["geometry_msgs/msg/Pose"](
                            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                            orientation=quaternion(yaw)), covariance=cov),
                    twist=T["geometry_msgs/msg/TwistWithCovariance"](
                        twist=T["geometry_msgs/msg/Twist"](
                            linear=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                            angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)),
                        covariance=cov))  # fmt: skip
                write("odom", t, msg)
            else:
                in_odom = _compose(inverse(map_to_odom), p)
                write("tf", t, T[_TF_TYPE](transforms=[
                    transform(t, "odom", "base_link", in_odom)]))  # fmt: skip
            r = scan.ranges.detach().cpu().numpy().astype(np.float32)
            last = scan.angle_min + (scan.num_beams - 1) * scan.angle_increment
            write("scan", t, T[_SCAN_TYPE](
                header=header(t, "laser"), angle_min=scan.angle_min, angle_max=last,
                angle_increment=scan.angle_increment, time_increment=0.0, scan_time=0.0,
                range_min=scan.range_min, range_max=scan.range_max, ranges=r,
                intensities=zeros))  # fmt: skip
    return path
