from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

import torch_explore as te
from torch_explore.world.maps import GridMap


def write_ros_map(tmp_path, pixels: np.ndarray, name="m", fmt="pgm", **meta):
    img = f"{name}.{fmt}"
    Image.fromarray(pixels.astype(np.uint8), mode="L").save(tmp_path / img)
    keys = {
        "image": img,
        "resolution": 0.1,
        "origin": [-1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    keys.update(meta)
    lines = [f"{k}: {v}" for k, v in keys.items() if v is not None]
    (tmp_path / f"{name}.yaml").write_text("\n".join(lines) + "\n")
    return tmp_path / f"{name}.yaml"


class TestGenerators:
    @pytest.mark.parametrize(
        ("gen", "size"), [(te.maze, (9.0, 6.0)), (te.unstructured, (9.0, 7.0))]
    )
    @pytest.mark.parametrize("seed", [0, 1, 7])
    def test_walled_connected_and_sized(self, gen, size, seed):
        m = gen(seed=seed)
        w, h = size
        assert m.shape == (round(h / 0.05), round(w / 0.05))
        assert m.resolution == 0.05
        occ = m.occupied
        assert bool(occ[0].all() and occ[-1].all() and occ[:, 0].all() and occ[:, -1].all())
        assert m.is_connected()
        assert 0.05 < float(occ.float().mean()) < 0.5
        assert int(m.free.sum()) > 1000

    @pytest.mark.parametrize("gen", [te.maze, te.unstructured])
    def test_seeded(self, gen):
        assert torch.equal(gen(seed=3).occupied, gen(seed=3).occupied)
        assert not torch.equal(gen(seed=3).occupied, gen(seed=4).occupied)

    def test_maze_has_corridors_and_unstructured_has_many_obstacles(self):
        from scipy import ndimage

        m = te.maze(seed=0)
        # an indoor maze is made of 0.1 m (2-cell) walls: a 3 x 3 erosion removes all of them
        assert not ndimage.binary_erosion(m.occupied.numpy(), np.ones((3, 3))).any()
        u = te.unstructured(seed=0)
        inner = u.occupied.numpy()[3:-3, 3:-3]
        _, count = ndimage.label(inner, structure=np.ones((3, 3)))
        assert count >= 20  # scattered, forest-like obstacles
        assert ndimage.binary_erosion(inner, np.ones((3, 3))).any()  # some of them bulky

    def test_random_free_positions(self):
        m = te.maze(seed=0)
        p = m.random_free_positions(50, seed=2)
        assert p.shape == (50, 2)
        assert bool(m.is_free(p).all())
        assert torch.equal(p, m.random_free_positions(50, seed=2))
        assert not torch.equal(p, m.random_free_positions(50, seed=3))
        # cell centres
        cells = te.world_to_cell(p, m.resolution, m.origin)
        assert torch.allclose(te.cell_to_world(cells, m.resolution, m.origin), p)

    def test_check_free(self):
        m = te.maze(seed=0)
        with pytest.raises(te.OutOfMapError, match="inside the map"):
            m.check_free("start", torch.tensor([100.0, 1.0]))
        with pytest.raises(te.OutOfMapError, match="free cell"):
            m.check_free("start", torch.tensor([0.01, 0.01]))

    def test_stack(self):
        a, b = te.maze(seed=0), te.maze(seed=1)
        assert GridMap.stack([a, b]).shape == (2, 120, 180)
        with pytest.raises(te.InvalidValueError, match="share shape"):
            GridMap.stack([a, te.unstructured(seed=0)])

    def test_bad_gridmap(self):
        with pytest.raises(te.InvalidDtypeError):
            GridMap(torch.zeros(4, 4))
        with pytest.raises(te.InvalidValueError):
            GridMap(torch.zeros(2, 4, 4, dtype=torch.bool))
        with pytest.raises(te.InvalidValueError):
            GridMap(torch.zeros(4, 4, dtype=torch.bool), resolution=0)


class TestLoaders:
    def test_dungeon_png(self, dungeon_png):
        m = te.load_image_map(
            dungeon_png, 0.05, occupied_thresh=0.45, free_thresh=0.45, start_color=(255, 216, 0)
        )
        img = np.asarray(Image.open(dungeon_png).convert("RGB"))
        assert m.shape == (480, 640)
        obstacle = np.all(img == 127, axis=-1)[::-1]  # row 0 of the grid = bottom of the image
        np.testing.assert_array_equal(m.occupied.numpy(), obstacle)
        assert m.start is not None and bool(m.is_free(torch.tensor(m.start)))
        ys, xs = np.nonzero(np.all(img == (255, 216, 0), axis=-1)[::-1])
        assert m.start == pytest.approx(((xs.mean() + 0.5) * 0.05, (ys.mean() + 0.5) * 0.05))
        assert m.is_connected()
        # with map_server's default thresholds both grey levels would be unknown -> occupied
        assert bool(te.load_image_map(dungeon_png, 0.05).occupied.all())

    def test_packaged_floor_plans_equal_the_shared_ones(self, dungeon_png):
        assert tuple(f"train_{i}" for i in range(1, 9)) == te.FLOOR_PLANS
        for name in te.FLOOR_PLANS:
            shared = dungeon_png.parent / f"{name}.png"
            want = te.load_image_map(shared, 0.05, occupied_thresh=0.45, free_thresh=0.45,
                                     start_color=(255, 216, 0))  # fmt: skip
            got = te.floor_plan(name)
            assert torch.equal(got.occupied, want.occupied) and got.start == want.start
            assert got.name == name and te.load_map(name).name == name
        with pytest.raises(te.MapFileError, match="train_1"):
            te.floor_plan("train_0")

    def test_ros_yaml_pgm_round_trip(self, tmp_path):
        g = np.random.default_rng(0)
        truth = g.random((15, 22)) < 0.3  # grid convention: row 0 = bottom
        pixels = np.where(truth, 0, 254)[::-1]  # map_server: black occupied, row 0 = top
        m = te.load_ros_map(write_ros_map(tmp_path, pixels))
        np.testing.assert_array_equal(m.occupied.numpy(), truth)
        assert m.resolution == 0.1 and m.origin == (-1.0, 2.0) and m.name == "m"
        # a point's cell: the cell in row 0, col 0 is the image's bottom-left pixel
        assert bool(m.is_free(torch.tensor([-0.95, 2.05]))) == (not truth[0, 0])

    def test_negate_trinary_png_and_unknown(self, tmp_path):
        pixels = np.array([[255, 0, 128], [200, 40, 128]], dtype=np.uint8)
        m = te.load_ros_map(write_ros_map(tmp_path, pixels, fmt="png", negate=1))
        # negate: p = x / 255 -> 255, 200 occupied; 0, 40 free; 128 unknown (-> occupied).
        # Grid row 0 is the image's bottom row [200, 40, 128].
        np.testing.assert_array_equal(
            m.occupied.numpy(), [[True, False, True], [True, False, True]]
        )
        m2 = te.load_ros_map(tmp_path / "m.yaml", unknown_as_occupied=False)
        np.testing.assert_array_equal(
            m2.occupied.numpy(), [[True, False, False], [True, False, False]]
        )

    def test_raw_mode(self, tmp_path):
        pixels = np.array([[0, 100, 255, 70]], dtype=np.uint8)
        m = te.load_ros_map(
            write_ros_map(tmp_path, pixels, mode="raw", occupied_thresh=0.65, free_thresh=0.2)
        )
        np.testing.assert_array_equal(m.occupied.numpy(), [[False, True, True, True]])

    def test_load_map_dispatch(self, tmp_path, dungeon_png):
        assert te.load_map("maze").name == "maze"
        assert te.load_map("unstructured", seed=2).shape == (140, 180)
        assert te.load_map(write_ros_map(tmp_path, np.full((4, 4), 254))).shape == (4, 4)
        assert te.load_map(dungeon_png, resolution=0.05).shape == (480, 640)
        with pytest.raises(te.MapFileError, match="resolution"):
            te.load_map(dungeon_png)
        with pytest.raises(te.MapFileError, match="no such map file"):
            te.load_map(tmp_path / "nope.png", resolution=0.05)

    @pytest.mark.parametrize(
        ("meta", "match"),
        [
            ({"resolution": None}, "missing key.*resolution"),
            ({"image": None, "origin": None}, "missing key.*image, origin"),
            ({"resolution": -0.1}, "resolution must be a positive"),
            ({"resolution": "abc"}, "resolution must be a positive"),
            ({"occupied_thresh": 1.5}, "must lie in"),
            ({"occupied_thresh": 0.1, "free_thresh": 0.5}, "must not exceed"),
            ({"free_thresh": "x"}, "must be numbers"),
            ({"origin": [0.0]}, "origin must be"),
            ({"origin": [0.0, 0.0, 0.5]}, "rotated"),
            ({"negate": 3}, "negate"),
            ({"mode": "fancy"}, "mode must be one of"),
            ({"image": "missing.pgm"}, "not found"),
        ],
    )
    def test_malformed_yaml(self, tmp_path, meta, match):
        path = write_ros_map(tmp_path, np.full((4, 4), 254), **meta)
        with pytest.raises(te.MapFileError, match=match) as info:
            te.load_ros_map(path)
        assert str(path.name) in str(info.value) or "missing.pgm" in str(info.value)

    def test_unreadable_files(self, tmp_path):
        with pytest.raises(te.MapFileError, match="not found"):
            te.load_ros_map(tmp_path / "absent.yaml")
        bad = tmp_path / "bad.yaml"
        bad.write_text("image: [unclosed\n")
        with pytest.raises(te.MapFileError, match="malformed YAML"):
            te.load_ros_map(bad)
        bad.write_text("- just\n- a list\n")
        with pytest.raises(te.MapFileError, match="mapping"):
            te.load_ros_map(bad)
        junk = tmp_path / "junk.png"
        junk.write_bytes(b"not an image at all")
        with pytest.raises(te.MapFileError, match="cannot read"):
            te.load_image_map(junk, 0.05)
        truncated = tmp_path / "trunc.png"
        Image.fromarray(np.zeros((50, 50), dtype=np.uint8)).save(tmp_path / "full.png")
        truncated.write_bytes((tmp_path / "full.png").read_bytes()[:60])
        with pytest.raises(te.MapFileError, match="cannot read"):
            te.load_image_map(truncated, 0.05)

    def test_image_loader_argument_errors(self, dungeon_png):
        with pytest.raises(te.InvalidValueError):
            te.load_image_map(dungeon_png, 0.0)
        with pytest.raises(te.MapFileError, match="start colour"):
            te.load_image_map(dungeon_png, 0.05, start_color=(1, 2, 3))


def test_reprs_summarise_instead_of_printing_tensors():
    world = te.maze(seed=0)
    text = repr(world)
    assert text.startswith("GridMap('maze', 120 x 180 cells = 9 x 6 m") and "tensor" not in text
    grid = te.OccupancyGrid.unknown((2, 3, 4))
    assert repr(grid) == ("OccupancyGrid(batch (2,), 3 x 4 cells, resolution=0.05, "
                          "origin=(0.0, 0.0), float32, cpu, known 0.0 %)")  # fmt: skip
