"""CARMEN logs: FLASER and ROBOTLASER1 read into the replay's scans (beam geometry, no-return
readings, poses, PARAM lines, gzip), clear errors for what cannot be read, the two shared logs
of real robots, and ``torch-explore replay LOG``."""

from __future__ import annotations

import gzip
import json
import math

import pytest
import torch
from conftest import SHARED

import torch_explore as te
from torch_explore.carmen import is_carmen_log, read_carmen
from torch_explore.cli import main
from torch_explore.exceptions import InvalidValueError, MapFileError

LOGS = SHARED / "data" / "carmen"


def flaser(readings, laser=(1.0, 2.0, 0.5), odom=(0.1, 0.2, 0.3), t=10.0) -> str:
    values = " ".join(f"{r:g}" for r in readings)
    return (f"FLASER {len(readings)} {values} {' '.join(map(str, laser))} "
            f"{' '.join(map(str, odom))} {t} host {t}")  # fmt: skip


def write(tmp_path, lines, name="run.log", compress=False):
    text = "\n".join(lines) + "\n"
    path = tmp_path / name
    path.write_bytes(gzip.compress(text.encode()) if compress else text.encode())
    return path


@pytest.mark.parametrize("n, increment, last", [(180, math.pi / 180, math.radians(89)),
                                                 (181, math.pi / 180, math.pi / 2),
                                                 (360, math.pi / 360, math.radians(89.5)),
                                                 (361, math.pi / 360, math.pi / 2)])  # fmt: skip
def test_flaser_beams_span_the_front_half_counter_clockwise(tmp_path, n, increment, last):
    """Beam ``j`` at ``-90 deg + j * increment``: 180 / 360 readings stop short of +90
    degrees, 181 / 361 include both ends; the library sensor's beams are at those angles."""
    readings = [1.0 + 0.01 * j for j in range(n)]
    scans = read_carmen(write(tmp_path, ["# a comment", flaser(readings)]))
    scan = scans[0].scan
    assert scan.angle_min == -math.pi / 2 and scan.angle_increment == pytest.approx(increment)
    assert scan.angle_min + (n - 1) * scan.angle_increment == pytest.approx(last)
    sensor = scan.sensor()
    heading = scan.pose(torch.zeros(3, dtype=torch.float64))[2]
    angles = sensor.beam_angles().double() + float(heading)
    want = -math.pi / 2 + increment * torch.arange(n, dtype=torch.float64)
    diff = torch.remainder(angles - want + math.pi, 2 * math.pi) - math.pi
    assert float(diff.abs().max()) < 1e-9


def test_flaser_poses_stamps_and_no_return_readings(tmp_path):
    first, second = flaser([1.0, 8.0, 9.5, 2.0], t=3.5), flaser([0.5] * 4, t=4.0)
    lines = ["PARAM robot_front_laser_max 8 host 0", "ODOM 0 0 0 0 0 0 1 host 1", first,
             "NEFF 1 2 3", second]  # fmt: skip
    path = write(tmp_path, lines)
    laser = read_carmen(path)
    assert [s.stamp for s in laser] == [3.5, 4.0]
    assert laser[0].pose == (1.0, 2.0, 0.5)
    assert laser[0].scan.ranges.tolist() == [1.0, math.inf, math.inf, 2.0]  # >= the maximum
    assert laser[0].scan.range_max == 8.0 and laser[0].scan.range_min == 0.0
    assert read_carmen(path, pose="odometry")[1].pose == (0.1, 0.2, 0.3)
    # no PARAM line: the log's largest reading is the maximum (the scanner's no return)
    bare = read_carmen(write(tmp_path, lines[2:], "bare.log"))
    assert bare[0].scan.range_max == 9.5 and bare[0].scan.ranges.tolist()[2] == math.inf
    # gzip by its bytes, whatever the name
    zipped = read_carmen(write(tmp_path, lines, "run.txt", compress=True))
    assert torch.equal(zipped[0].scan.ranges, laser[0].scan.ranges)


def test_robotlaser1_geometry_and_preference(tmp_path):
    readings = [1.0, 2.0, 30.0]
    rl = ("ROBOTLASER1 0 -1.0 2.0 1.0 30.0 0.01 0 3 " + " ".join(map(str, readings))
          + " 0 0.5 0.6 0.7 0.4 0.5 0.6 0 0 0.5 0.2 0.1 7.0 host 7.0")  # fmt: skip
    path = write(tmp_path, [flaser([1.0] * 180), rl])
    scan = read_carmen(path)[0]  # auto: ROBOTLASER1 where the log has it
    assert scan.scan.angle_min == -1.0 and scan.scan.angle_increment == 1.0
    assert scan.scan.ranges.tolist() == [1.0, 2.0, math.inf] and scan.scan.range_max == 30.0
    assert scan.pose == (0.5, 0.6, 0.7) and scan.stamp == 7.0
    assert read_carmen(path, pose="odometry")[0].pose == (0.4, 0.5, 0.6)
    assert read_carmen(path, message="FLASER")[0].scan.num_beams == 180


@pytest.mark.parametrize(
    "lines, match",
    [
        (["ODOM 0 0 0 0 0 0 1 host 1"], r"no FLASER message; its messages: ODOM \(1\)"),
        ([flaser([1.0, 2.0])[:-20]], r"run.log line 1: FLASER with 2 readings needs at least"),
        (["FLASER x 1 2"], r"line 1: expected a number of readings, got 'x'"),
        (["FLASER 0 1 2 3 4 5 6 7 host 8"], "at least one reading"),
        ([flaser([1.0, 2.5]).replace(" 2.5 ", " x ", 1)], r"a reading must be a number"),
        ([flaser([1.0, -2.0])], r"negative"),
    ],
)
def test_what_cannot_be_read_is_named(tmp_path, lines, match):
    with pytest.raises(InvalidValueError, match=match):
        read_carmen(write(tmp_path, lines))


def test_bad_files_and_arguments(tmp_path):
    with pytest.raises(MapFileError, match="no CARMEN log"):
        read_carmen(tmp_path / "missing.log")
    broken = tmp_path / "broken.gz"
    broken.write_bytes(gzip.compress(b"FLASER 1 2\n")[:-6])
    with pytest.raises(MapFileError, match="cannot read"):
        read_carmen(broken)
    good = write(tmp_path, [flaser([1.0] * 4)])
    with pytest.raises(InvalidValueError, match="pose must be one of laser, odometry"):
        read_carmen(good, pose="tf")
    with pytest.raises(InvalidValueError, match="message must be one of"):
        read_carmen(good, message="LASER")
    assert is_carmen_log(good) and not is_carmen_log(tmp_path) and not is_carmen_log(broken)
    assert not is_carmen_log(write(tmp_path, ["hello"], "other.log"))


@pytest.mark.parametrize("name, scans, beams, inf", [("aces", 440, 180, 620),
                                                      ("csail", 406, 361, 3907)])  # fmt: skip
def test_the_shared_logs_of_real_robots(name, scans, beams, inf):
    path = LOGS / f"{name}-corrected.log.gz"
    if not path.exists():
        pytest.skip(f"shared CARMEN logs not found at {LOGS}")
    got = read_carmen(path)
    assert len(got) == scans and {s.scan.num_beams for s in got} == {beams}
    ranges = torch.stack([s.scan.ranges for s in got])
    # ACES: no PARAM line, its no-return reading is 50; CSAIL: PARAM 50, no returns at 81.91
    assert {s.scan.range_max for s in got} == {50.0}
    assert int(torch.isinf(ranges).sum()) == inf
    assert float(ranges[torch.isfinite(ranges)].max()) < 50.0
    assert all(s.pose is not None and all(map(math.isfinite, s.pose)) for s in got)


def test_replay_reads_a_carmen_log(tmp_path):
    """``torch-explore replay LOG`` on a small log of a 180-degree scanner in a box: the map,
    the usable range capping what the long readings clear."""
    world = te.maze(seed=0)
    sensor = te.RangeSensor(num_beams=180, fov=math.pi, max_range=3.0)
    starts = world.random_free_positions(6, seed=1)
    lines = []
    for i, p in enumerate(starts.double()):
        yaw = 0.7 * i
        ranges = te.cast_rays(world.occupied, torch.tensor([[[*p.tolist(), yaw + 1e-9]]],
                              dtype=torch.float64), sensor, world.resolution)[0, 0]  # fmt: skip
        lines.append(flaser(ranges.tolist(), laser=(*p.tolist(), yaw), t=float(i)))
    path = write(tmp_path, lines)
    out = tmp_path / "out"
    argv = ["replay", str(path), "--every", "3", "--strategy", "da", "--resolution", "0.05",
            "--max-range", "1.0", "--out", str(out), "--quiet"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scans"] == 6 and summary["decisions"] == 2
    assert summary["sensor"]["range_max"] == 1.0 and summary["sensor"]["beams"] == 180
    assert main(["replay", str(path), "--pose", "tf", "--out", str(tmp_path / "o2")]) == 2
