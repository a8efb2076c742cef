"""Real robots' scans: REP 117 and sensor_msgs/LaserScan readings (+inf, -inf, NaN, below
range_min, at and past range_max, past the usable range) integrated as documented, against a
per-beam reference; clean scans give the same map as before; LaserScan's beams, sensor and
pose match the scan's angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from reference import ref_integrate

import torch_explore as te


@pytest.fixture()
def setting():
    g = torch.Generator().manual_seed(0)
    h, w, res, origin = 40, 50, 0.05, (0.3, -0.2)
    occ = torch.rand(h, w, generator=g) < 0.08
    sensor = te.RangeSensor(num_beams=64, max_range=0.8, min_range=0.12)
    pose = torch.tensor([1.52, 0.83], dtype=torch.float64)
    occ[te.world_to_cell(pose, res, origin).tolist()[0], te.world_to_cell(pose, res, origin)
        .tolist()[1]] = False  # fmt: skip
    ranges = te.cast_rays(occ, pose.view(1, 2), sensor, res, origin)[0]
    return occ, sensor, pose, ranges, res, origin


def test_rep117_readings_equal_integrating_only_the_used_beams(setting):
    _, sensor, pose, ranges, res, origin = setting
    raw = ranges.clone()
    raw[3], raw[7], raw[11] = math.inf, -math.inf, math.nan
    raw[15] = 0.05  # below min_range: skipped
    raw[19] = 5.0  # past range_max (max_range here): discarded, as the message defines
    raw[23] = sensor.max_range  # at range_max: no hit, free to max_range
    grid = te.OccupancyGrid.unknown((40, 50), res, origin, dtype=torch.float64)
    got = grid.integrate_scan(pose, raw, sensor).logodds
    # the reference: beam by beam, the skipped ones left out, the far ones at max_range
    top = sensor.max_range
    skipped = {j for j, v in enumerate(raw.tolist())
               if math.isnan(v) or v < sensor.min_range or top < v < math.inf}  # fmt: skip
    assert {7, 11, 15, 19} <= skipped and not {3, 23} & skipped
    clean = raw.clone()
    clean[3] = sensor.max_range
    ref = ref_integrate(np.zeros((40, 50)), pose.tolist(), clean.tolist(), sensor, res, origin,
                        skipped)  # fmt: skip
    np.testing.assert_allclose(got.numpy(), ref, rtol=0, atol=1e-12)
    # the skipped beams observed nothing of their own: removing them changes nothing
    assert not torch.equal(got, grid.integrate_scan(pose, ranges, sensor).logodds)


@pytest.mark.parametrize("usable", [0.45, 0.8])
def test_the_usable_range_caps_clearing_and_hits(setting, usable):
    """A scanner whose readings reach 3 m (``range_max``) with a usable range: the sensor's
    ``max_range`` is the usable range and ``max_reading`` the scan's ``range_max``; returns
    past the usable range clear free space to it and mark no hit, readings up to
    ``range_max`` and ``+inf`` too, finite readings past ``range_max`` observe nothing; beam
    by beam against the reference."""
    _, _, pose, ranges, res, origin = setting
    g = torch.Generator().manual_seed(4)
    raw = (torch.rand(64, generator=g, dtype=torch.float64) * 3.4).clone()
    raw[:8] = ranges[:8]
    raw[8], raw[9], raw[10], raw[11] = math.inf, 3.0, 3.2, usable  # no return; range_max
    scan = te.LaserScan(raw, 0.0, 2 * math.pi / 64, 0.12, 3.0)
    sensor = scan.sensor(te.RangeSensor(), max_usable_range=usable)
    assert sensor.max_range == min(usable, 3.0) and sensor.max_reading == 3.0
    grid = te.OccupancyGrid.unknown((40, 50), res, origin, dtype=torch.float64)
    got = grid.integrate_scan(pose, raw, sensor).logodds
    values = raw.tolist()
    skipped = {j for j, v in enumerate(values) if v < 0.12 or 3.0 < v < math.inf}
    assert 10 in skipped and not {8, 9, 11} & skipped
    clean = [min(v, usable) for v in values]
    ref = ref_integrate(np.zeros((40, 50)), pose.tolist(), clean, sensor, res, origin, skipped)
    np.testing.assert_allclose(got.numpy(), ref, rtol=0, atol=1e-12)
    far = [j for j, v in enumerate(values) if j not in skipped and v >= usable]
    assert len(far) > 5  # several returns past the usable range: free to it, no hit


def test_a_usable_range_at_range_max_is_the_scan_sensor():
    scan = te.LaserScan(torch.ones(10), -0.5, 0.1, 0.05, 4.0)
    assert scan.sensor(max_usable_range=9.0) == scan.sensor() == scan.sensor(max_usable_range=4)
    assert scan.sensor().max_reading is None
    with pytest.raises(te.InvalidValueError, match="max_usable_range"):
        scan.sensor(max_usable_range=0.01)
    with pytest.raises(te.ConfigurationError, match="max_reading"):
        te.RangeSensor(max_range=2.0, max_reading=1.0)


def test_clean_scans_give_the_same_map_as_before(setting):
    """A scan with every reading in [min_range, max_range] takes the path it always took."""
    occ, _, pose, _, res, origin = setting
    sensor = te.RangeSensor(num_beams=64, max_range=0.8)
    ranges = te.cast_rays(occ, pose.view(1, 2), sensor, res, origin)[0]
    lo = np.random.default_rng(1).normal(0, 1, (40, 50))
    grid = te.OccupancyGrid(torch.tensor(lo), res, origin)
    got = grid.integrate_scan(pose, ranges, sensor).logodds.numpy()
    ref = ref_integrate(lo, pose.tolist(), ranges.tolist(), sensor, res, origin)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_a_negative_reading_names_the_beam():
    grid = te.OccupancyGrid.unknown((10, 10), 0.05)
    ranges = torch.full((360,), 0.3)
    ranges[42] = -0.2
    with pytest.raises(te.InvalidValueError, match=r"first beam 42 \(-0.2 m\)"):
        grid.integrate_scan(torch.tensor([0.25, 0.25]), ranges, te.RangeSensor())


def test_a_scan_maps_onto_the_sensor_and_pose_of_its_beams():
    # a 90-degree scan from -30 degrees, counter-clockwise, and the same scan clockwise
    r = torch.linspace(0.2, 0.9, 91, dtype=torch.float64)
    inc = math.radians(1.0)
    ccw = te.LaserScan(r, math.radians(-30), inc, 0.05, 4.0)
    cw = te.LaserScan(r.flip(0), math.radians(60), -inc, 0.05, 4.0)
    for scan in (ccw, cw):
        sensor = scan.sensor()
        assert sensor.num_beams == 91 and sensor.fov == pytest.approx(math.radians(91))
        assert sensor.min_range == 0.05 and sensor.max_range == 4.0
        pose = scan.pose(torch.tensor([1.0, 2.0, 0.5], dtype=torch.float64))
        angles = sensor.beam_angles() + pose[2]
        want = 0.5 + math.radians(-30) + inc * torch.arange(91, dtype=torch.float64)
        torch.testing.assert_close(torch.remainder(angles - want + 1, 2 * math.pi) - 1,
                                   torch.zeros(91, dtype=torch.float64))  # fmt: skip
        torch.testing.assert_close(scan.beam_ranges(), r)
    # a full circle from angle_min = -pi: the library's beam j at angle_min + 2 pi j / R
    full = te.LaserScan(torch.ones(360), -math.pi, 2 * math.pi / 360, 0.0, 1.0)
    assert full.full_circle and full.sensor().full_circle
    assert float(full.pose(torch.tensor([0.0, 0.0]))[2]) == pytest.approx(math.pi)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"angle_increment": 0.1, "ranges": torch.ones(70)}, "more than a full circle"),
        ({"range_min": 2.0, "range_max": 1.0}, "range_max"),
        ({"ranges": torch.tensor([0.3, -1.0])}, "first beam 1"),
        ({"ranges": torch.ones(2, 2)}, "1-D"),
    ],
)
def test_bad_scans_are_refused(kwargs, match):
    base = {"ranges": torch.ones(4), "angle_min": 0.0, "angle_increment": 0.1,
            "range_min": 0.1, "range_max": 4.0}  # fmt: skip
    with pytest.raises(te.TorchExploreError, match=match):
        te.LaserScan(**{**base, **kwargs})


def test_from_msg_reads_any_object_with_the_fields():
    class Msg:
        def __init__(self):
            self.ranges = [1.0, float("inf"), float("nan")]
            self.angle_min, self.angle_increment = -0.1, 0.1
            self.range_min, self.range_max = 0.05, 3.0

    scan = te.LaserScan.from_msg(Msg())
    assert scan.num_beams == 3 and scan.range_max == 3.0
    with pytest.raises(te.InvalidValueError, match="LaserScan's fields"):
        te.LaserScan.from_msg(object())


def test_min_range_is_checked():
    with pytest.raises(te.ConfigurationError, match="min_range must be below max_range"):
        te.RangeSensor(max_range=1.0, min_range=1.0)
