"""Saving a belief: map_saver's YAML + PGM in trinary, scale and raw modes, loaded back exactly
where the format allows, and beliefs and maps under torch.load's default weights_only."""

from __future__ import annotations

import io

import numpy as np
import pytest
import torch
import yaml
from PIL import Image

import torch_explore as te


def belief():
    world = te.maze(seed=0)
    sensor = te.RangeSensor()
    grid = world.unknown_grid()
    for s in range(6):
        p = world.random_free_position(seed=s)
        r = te.cast_rays(world.occupied, p.view(1, 2), sensor, world.resolution)[0]
        grid = grid.integrate_scan(p, r, sensor)
    return grid


def test_raw_mode_round_trips_the_percent_values_exactly(tmp_path):
    grid = belief()
    path = te.save_ros_map(grid, tmp_path / "map.yaml", mode="raw")
    back = te.load_ros_belief(path)
    want = te.OccupancyGrid.from_ros(grid.to_ros().data, grid.shape[1], grid.shape[0],
                                     grid.resolution, grid.origin)  # fmt: skip
    assert torch.equal(back.logodds, want.logodds)
    assert back.origin == grid.origin and back.resolution == grid.resolution


def test_trinary_mode_is_map_savers_and_loads_back_by_class(tmp_path):
    grid = belief()
    path = te.save_ros_map(grid, tmp_path / "map.yaml")
    meta = yaml.safe_load(path.read_text())
    assert meta["image"] == "map.pgm" and meta["mode"] == "trinary" and meta["negate"] == 0
    pixels = np.asarray(Image.open(tmp_path / "map.pgm"))[::-1]  # row 0 at the origin
    assert set(np.unique(pixels).tolist()) <= {0, 205, 254}
    p = grid.probability().numpy()
    unknown = grid.logodds.numpy() == 0
    pct = np.round(100 * p)
    assert (pixels[(pct >= 65) & ~unknown] == 0).all()
    assert (pixels[(pct <= 19.6) & ~unknown] == 254).all() and (pixels[unknown] == 205).all()
    back = te.load_ros_belief(path)
    lo = back.logodds.numpy()
    assert (lo[pixels == 0] > 0).all() and (lo[pixels == 254] < 0).all()
    assert (lo[pixels == 205] == 0).all()
    # the library's map_server loader reads the same file as a ground truth
    world = te.load_ros_map(path)
    assert torch.equal(world.occupied, torch.from_numpy(pixels != 254))


def test_scale_mode_round_trips_the_percent_values(tmp_path):
    grid = belief()
    path = te.save_ros_map(grid, tmp_path / "map.yaml", mode="scale")
    back = te.load_ros_belief(path, clamp=None)
    ros, again = grid.to_ros().data, back.to_ros().data
    assert torch.equal(ros, again)  # 2.55 p rounded and back: every percent value exactly


def test_bad_saves_are_refused(tmp_path):
    with pytest.raises(te.InvalidValueError, match="mode"):
        te.save_ros_map(belief(), tmp_path / "m.yaml", mode="fancy")
    batched = te.OccupancyGrid.unknown((2, 4, 4))
    with pytest.raises(te.InvalidShapeError, match="unbatched"):
        te.save_ros_map(batched, tmp_path / "m.yaml")


def test_beliefs_and_maps_load_under_weights_only():
    for obj in (belief(), te.maze(seed=1)):
        buf = io.BytesIO()
        torch.save(obj, buf)
        buf.seek(0)
        back = torch.load(buf)  # weights_only=True, PyTorch's default
        assert type(back) is type(obj)
        field = "logodds" if isinstance(obj, te.OccupancyGrid) else "occupied"
        assert torch.equal(getattr(back, field), getattr(obj, field))
