"""Replaying recorded bags (issue 27, item 2): bags written with rosbags' writers from a
simulated trial, in ROS 1 and ROS 2 formats, with poses on /odom and on the tf tree; the replay
must rebuild the simulator's decisions exactly."""

from __future__ import annotations

import json
import math

import pytest
import torch

import torch_explore as te
from torch_explore.cli import main
from torch_explore.exceptions import InvalidShapeError, InvalidValueError, OutOfMapError
from torch_explore.replay import STEP_COLUMNS, BagScan, PoseTrack, TransformTree
from torch_explore.sensing.casting import cast_rays

pytest.importorskip("rosbags")

STEPS = 12


@pytest.fixture(scope="module")
def trial():
    """A simulated GP trial on the maze and the scans its robot took (cast_rays' ranges at the
    trajectory, readings at the maximum range published as +inf as a LaserScan would)."""
    world = te.maze(seed=0)
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=STEPS)
    result = te.run_trial(world, world.random_free_position(seed=3), config, seed=3)
    traj = result.trajectory.double()
    sensor = config.sensor
    ranges = cast_rays(world.occupied, traj.float(), sensor, world.resolution, world.origin)
    ranges = ranges.double().masked_fill(ranges >= sensor.max_range, math.inf)
    scans = [te.LaserScan(r, 0.0, 2 * math.pi / sensor.num_beams, 0.0, sensor.max_range)
             for r in ranges]  # fmt: skip
    poses = torch.cat((traj, torch.zeros(len(traj), 1, dtype=torch.float64)), 1)
    stamps = [100.0 + 0.2 * i for i in range(len(traj))]
    return world, config, result, scans, poses, stamps


def compose(a, b):
    """The planar transform a * b."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def world_grid(world):
    return te.OccupancyGrid.unknown(world.shape, world.resolution, world.origin)


@pytest.mark.parametrize("ros", [1, 2])
@pytest.mark.parametrize("pose", ["odom", "tf"])
def test_replay_rebuilds_the_simulated_decisions(tmp_path, trial, ros, pose):
    world, config, result, scans, poses, stamps = trial
    path = tmp_path / ("run.bag" if ros == 1 else "run")
    # with tf: the odometry frame sits off the map frame, and the scanner has an offset on the
    # base (rotated by pi / 2, its first beam along the base's y axis)
    offset = (0.1, -0.05, math.pi / 2) if pose == "tf" else (0.0, 0.0, 0.0)
    c, s_ = math.cos(offset[2]), math.sin(offset[2])
    inverse = (-(c * offset[0] + s_ * offset[1]), s_ * offset[0] - c * offset[1], -offset[2])
    base = torch.tensor([compose(p, inverse) for p in poses.tolist()], dtype=torch.float64)
    te.write_bag(path, stamps, base, scans, ros=ros, pose=pose, laser_offset=offset,
                 map_to_odom=(0.3, -0.2, 0.4))  # fmt: skip
    out = te.replay_bag(path, pose="/odom" if pose == "odom" else "tf", config=config, seed=3,
                        grid=world_grid(world))  # fmt: skip
    assert out.num_scans == len(scans) and out.skipped == 0
    torch.testing.assert_close(out.poses[:, :2], poses[:, :2], atol=1e-9, rtol=0)
    # the Planner, fed the recorded scans, decides what the simulated robot did
    assert bool(out.decided.all())
    torch.testing.assert_close(out.targets[:-1], result.trajectory[1:].double(), atol=0, rtol=0)
    # and the belief is the simulator's
    torch.testing.assert_close(out.belief.logodds, result.belief)
    entropy = [result.initial_entropy] + [s.entropy for s in result.steps]
    torch.testing.assert_close(out.entropy, torch.tensor(entropy, dtype=torch.float64),
                               atol=0.05, rtol=0)  # fmt: skip


def test_replay_equals_integrating_the_scans_one_by_one(trial):
    """The reference: MapUpdate of each scan at its pose, on the replay's own grid."""
    _, config, _, scans, poses, stamps = trial
    bag = [BagScan(t, s, tuple(p)) for t, s, p in zip(stamps, scans, poses.tolist(), strict=True)]
    out = te.replay(bag, config, every=4)
    ref = te.OccupancyGrid.unknown(out.belief.shape, out.belief.resolution, out.belief.origin)
    sensor = scans[0].sensor(config.sensor)
    for s, p in zip(scans, poses, strict=True):
        ref = ref.integrate_scan(s.pose(p).float(), s.beam_ranges(), sensor)
    assert torch.equal(out.belief.logodds, ref.logodds)
    assert out.decided.tolist() == [i % 4 == 0 for i in range(len(scans))]
    assert out.targets[~out.decided].isnan().all()
    # the grid holds every pose and reading: its extent covers the path plus the sensor range
    x0, x1, y0, y1 = out.belief.extent
    assert x0 <= float(poses[:, 0].min()) - 1.0 and x1 >= float(poses[:, 0].max()) + 1.0
    assert y0 <= float(poses[:, 1].min()) - 1.0 and y1 >= float(poses[:, 1].max()) + 1.0


def test_scans_without_a_pose_are_skipped_and_counted(tmp_path, trial):
    _, config, _, scans, poses, stamps = trial
    bag = [BagScan(t, s, tuple(p)) for t, s, p in zip(stamps, scans, poses.tolist(), strict=True)]
    bag[0] = BagScan(bag[0].stamp, bag[0].scan, None)
    out = te.replay(bag, config)
    assert out.skipped == 1 and out.num_scans == len(scans) - 1
    with pytest.raises(InvalidValueError, match="none of the 2 scans has a pose"):
        te.replay([BagScan(0.0, scans[0], None), BagScan(1.0, scans[1], None)], config)


def test_pose_track_interpolates_and_never_extrapolates():
    track = PoseTrack([2.0, 1.0], [(2.0, 0.0, -3.0), (0.0, 2.0, 3.0)])  # sorted on the way in
    assert track.at(0.5) is None and track.at(2.5) is None
    x, y, yaw = track.at(1.5)
    assert (x, y) == (1.0, 1.0)
    # 3 -> -3 rad is the short way across pi, not 6 rad the long way
    assert math.isclose(abs(yaw), math.pi, abs_tol=1e-12)
    assert track.at(1.0) == (0.0, 2.0, 3.0)


def test_transform_tree_composes_and_names_a_broken_chain():
    tree = TransformTree()
    tree.add("map", "odom", 0.0, (1.0, 0.0, math.pi / 2), static=True)
    tree.add("odom", "base", 0.0, (1.0, 0.0, 0.0))
    tree.add("odom", "base", 2.0, (3.0, 0.0, 0.0))
    tree.add("/base", "laser", 0.0, (0.0, 0.0, math.pi), static=True)
    x, y, yaw = tree.lookup("map", "laser", 1.0)  # base at (2, 0) in odom: (1, 2) in map
    assert math.isclose(x, 1.0, abs_tol=1e-12) and math.isclose(y, 2.0, abs_tol=1e-12)
    assert math.isclose(yaw, 1.5 * math.pi, abs_tol=1e-12)
    assert tree.lookup("map", "laser", 5.0) is None  # outside the odometry's samples
    with pytest.raises(InvalidValueError, match="no tf chain from 'world' to 'laser'"):
        tree.lookup("world", "laser", 1.0)
    with pytest.raises(InvalidValueError, match="two parents"):
        tree.add("map", "base", 0.0, (0.0, 0.0, 0.0))


def test_bag_errors_name_the_topics(tmp_path, trial):
    _, _, _, scans, poses, stamps = trial
    path = te.write_bag(tmp_path / "b", stamps[:3], poses[:3], scans[:3])
    with pytest.raises(InvalidValueError, match=r"no topic '/laser'.*/odom \(nav_msgs"):
        list(te.read_bag(path, scan_topic="/laser"))
    with pytest.raises(InvalidValueError, match="carries sensor_msgs/msg/LaserScan"):
        list(te.read_bag(path, pose="/scan"))
    with pytest.raises(te.ConfigurationError, match="no bag at"):
        list(te.read_bag(tmp_path / "missing"))
    with pytest.raises(InvalidValueError, match="same N scans"):
        te.write_bag(tmp_path / "c", stamps[:2], poses[:3], scans[:3])


def test_replay_refuses_bad_input(trial):
    _, config, _, scans, poses, stamps = trial
    bag = [BagScan(t, s, tuple(p)) for t, s, p in zip(stamps, scans, poses.tolist(), strict=True)]
    other = te.LaserScan(torch.ones(90, dtype=torch.float64), 0.0, 2 * math.pi / 90, 0.0, 1.0)
    with pytest.raises(InvalidValueError, match="scan 1 has"):
        te.replay([bag[0], BagScan(1.0, other, bag[1].pose)], config)
    with pytest.raises(InvalidValueError, match="every"):
        te.replay(bag, config, every=0)
    with pytest.raises(InvalidShapeError, match="one H x W"):
        te.replay(bag, config, grid=te.OccupancyGrid.unknown((2, 8, 8)))
    with pytest.raises(OutOfMapError):
        te.replay(bag, config, grid=te.OccupancyGrid.unknown((4, 4), 0.05, (-10.0, -10.0)))


def test_write_replay_and_the_command_line(tmp_path, trial):
    _, _, _, scans, poses, stamps = trial
    bag = te.write_bag(tmp_path / "run.bag", stamps, poses, scans, ros=1)
    out = tmp_path / "out"
    argv = ["replay", str(bag), "--every", "2", "--samples", "10", "--out", str(out), "--quiet"]
    assert main(argv) == 0
    for name in ("map.yaml", "map.pgm", "steps.csv", "summary.json", "replay.png"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scans"] == len(scans) and summary["decisions"] == (len(scans) + 1) // 2
    rows = (out / "steps.csv").read_text().splitlines()
    assert rows[0].split(",") == list(STEP_COLUMNS) and len(rows) == len(scans) + 1
    # the saved map loads back as the replay's belief, to map_saver's trinary precision
    belief = te.load_ros_belief(out / "map.yaml")
    again = te.replay_bag(bag, every=2)
    assert belief.shape == again.belief.shape
    p = again.belief.probability()
    loaded = belief.probability()
    assert bool(((p > 0.65) <= (loaded > 0.5)).all()) and bool(
        ((p < 0.196) <= (loaded < 0.5)).all()
    )
    assert main(["replay", str(tmp_path / "nothing"), "--out", str(tmp_path / "o2")]) == 2
