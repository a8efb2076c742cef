"""The fused path (Numba kernels) against the eager torch reference, and its switch.

The fused MI sums in another order than the eager tensor program, so the two agree to rounding
(1e-5 relative, the bound the fused path promises), not bit for bit; the fused kernel computes
each pose on its own, so its batched calls equal its per-item calls stacked, bit for bit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import subprocess
import sys
import warnings

import numpy as np
import pytest
import torch

import torch_explore as te
from torch_explore import fused
from torch_explore.decision.information import predict_information_unchecked
from torch_explore.world.scans import centred_scans

pytestmark = pytest.mark.skipif(
    not (fused.fused_available() and fused.fused_enabled()),
    reason="the fused path is off (TORCH_EXPLORE_FUSED=0) or Numba cannot run here",
)


def covers(*operations: str):
    """Mark a test as one that checks these fused operations (names in
    ``fused.OPERATIONS``) against their eager references."""

    def mark(fn):
        fn.fused_operations = operations
        return fn

    return mark


RES = 0.05
SENSORS = {
    "360": te.RangeSensor(num_beams=120, max_range=0.7),
    "90": te.RangeSensor(num_beams=45, max_range=0.7, fov=math.pi / 2),
    "2rad": te.RangeSensor(num_beams=60, max_range=0.5, fov=2.0),
    "sharp": te.RangeSensor(num_beams=90, max_range=0.6, prob_hit=0.9, prob_miss=0.2),
}


def belief(batch: int, h: int, w: int, seed: int, dtype=torch.float64) -> torch.Tensor:
    """Random partial beliefs: unknown cells (exactly 0), free and occupied ones at a few
    repeated log-odds (as integrated scans make them) and arbitrary values."""
    g = torch.Generator().manual_seed(seed)
    s = te.RangeSensor()
    lo = (torch.randn(batch, h, w, generator=g, dtype=torch.float64) * 1.5).clamp(
        s.logodds_min, s.logodds_max
    )
    kind = torch.rand(batch, h, w, generator=g)
    lo = torch.where(kind < 0.35, 0.0, lo)
    lo = torch.where((kind > 0.35) & (kind < 0.55), s.logodds_miss * 2, lo)
    lo = torch.where((kind > 0.55) & (kind < 0.62), s.logodds_hit * 2, lo)
    return lo.to(dtype)


def cell_poses(batch: int, n: int, h: int, w: int, seed: int, headings: int = 0) -> torch.Tensor:
    """`batch x n x 2` (or x 3 with ``headings`` distinct headings) cell-centre poses, some on
    the map's border rows and columns (beams leaving the map)."""
    g = torch.Generator().manual_seed(seed)
    rows = torch.randint(h, (batch, n), generator=g)
    cols = torch.randint(w, (batch, n), generator=g)
    rows[:, 0], cols[:, 1] = 0, w - 1
    p = te.cell_to_world(torch.stack((rows, cols), -1), RES, (0.0, 0.0), torch.float64)
    if headings:
        k = torch.randint(headings, (batch, n, 1), generator=g).double()
        p = torch.cat((p, k * (2 * math.pi / headings) - 0.3), -1)
    return p


def continuous_poses(
    batch: int, n: int, h: int, w: int, seed: int, headings: int = 0, dtype=torch.float64
) -> torch.Tensor:
    """`batch x n x 2` (or x 3) poses anywhere in their cells, some exactly on cell
    boundaries and corners (crossings at distance 0, beams through grid corners)."""
    g = torch.Generator().manual_seed(seed)
    p = torch.rand(batch, n, 2, generator=g, dtype=torch.float64)
    p = p * torch.tensor([w * RES, h * RES], dtype=torch.float64) * (1 - 1e-9)
    p[:, 0] = torch.tensor([5 * RES, 7 * RES])  # a grid corner
    p[:, 1, 1] = 3 * RES  # on a horizontal boundary
    p[:, 2, 0] = 0.0  # on the map's left edge
    if headings:
        k = torch.randint(headings, (batch, n, 1), generator=g).double()
        p = torch.cat((p, k * (2 * math.pi / headings) + 0.1), -1)
    return p.to(dtype)


def both_paths(grid, poses, sensor, model):
    with fused.use_fused(False):
        eager = te.predict_information(grid, poses, sensor, model)
    with fused.use_fused(True):
        got = te.predict_information(grid, poses, sensor, model)
    return got, eager


@covers("mi.centred_information")
@pytest.mark.parametrize("model", ["deterministic", "expected"])
@pytest.mark.parametrize("sensor", sorted(SENSORS))
@pytest.mark.parametrize("headings", [0, 1, 5])
@pytest.mark.parametrize("seed", [0, 1])
def test_mi_matches_eager_float64(model, sensor, headings, seed):
    h, w = 24 + 7 * seed, 30
    lo = belief(3, h, w, seed)
    poses = cell_poses(3, 9, h, w, seed + 5, headings)
    got, eager = both_paths(te.OccupancyGrid(lo, RES), poses, SENSORS[sensor], model)
    torch.testing.assert_close(got, eager, rtol=1e-5, atol=1e-9)
    assert got.dtype == torch.float64


@covers("mi.general_information")
@pytest.mark.parametrize("model", ["deterministic", "expected"])
@pytest.mark.parametrize("sensor", sorted(SENSORS))
@pytest.mark.parametrize("headings", [0, 3])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_continuous_poses_match_eager(model, sensor, headings, dtype):
    """Poses anywhere (boundaries, corners, map edges, inside obstacles): the kernel's
    traversal meets the eager traversal's cells, so the values agree to rounding."""
    h, w = 27, 31
    lo = belief(2, h, w, 21)
    poses = continuous_poses(2, 10, h, w, 22, headings, dtype)
    got, eager = both_paths(te.OccupancyGrid(lo.to(dtype), RES), poses, SENSORS[sensor], model)
    assert got.dtype == dtype
    tol = 1e-9 if dtype == torch.float64 else 1e-5
    torch.testing.assert_close(got, eager, rtol=1e-5, atol=tol)


@covers("mi.centred_information")
@pytest.mark.parametrize("model", ["deterministic", "expected"])
@pytest.mark.parametrize("headings", [0, 4])
def test_mi_matches_eager_float32(model, headings):
    """float32 beliefs: the kernel works in float64 inside, so it sits closer to the float64
    truth than eager float32 does; both within 1e-5 relative of each other."""
    lo = belief(2, 28, 33, 7)
    poses = cell_poses(2, 12, 28, 33, 8, headings)
    sensor = SENSORS["360"]
    got, eager = both_paths(te.OccupancyGrid(lo.float(), RES), poses.float(), sensor, model)
    assert got.dtype == torch.float32
    torch.testing.assert_close(got, eager, rtol=1e-5, atol=1e-5)
    with fused.use_fused(False):
        truth = te.predict_information(te.OccupancyGrid(lo, RES), poses, sensor, model)
    err_fused = (got.double() - truth).abs().max()
    err_eager = (eager.double() - truth).abs().max()
    assert err_fused <= err_eager + 1e-6


@pytest.mark.parametrize("model", ["deterministic", "expected"])
@pytest.mark.parametrize("sensor, headings", [("90", 3), ("360", 0)])
def test_batched_equals_stacked_bit_for_bit(model, sensor, headings):
    """Batched calls equal per-item calls and per-pose calls bit for bit (with one heading,
    the deterministic walk takes the poses two at a time; one pose alone walks by itself)."""
    lo = belief(4, 26, 26, 3)
    poses = cell_poses(4, 10, 26, 26, 4, headings=headings)
    sensor = SENSORS[sensor]
    grid = te.OccupancyGrid(lo, RES)
    batched = te.predict_information(grid, poses, sensor, model)
    singles = torch.stack(
        [te.predict_information(te.OccupancyGrid(lo[b], RES), poses[b], sensor, model)
         for b in range(4)]
    )  # fmt: skip
    assert torch.equal(batched, singles)
    one_by_one = torch.stack(
        [te.predict_information(te.OccupancyGrid(lo[0], RES), poses[0, i : i + 1], sensor,
                                model)[0] for i in range(10)]
    )  # fmt: skip
    assert torch.equal(batched[0], one_by_one)


def test_batch_shapes_layouts_and_dtypes_of_the_public_call():
    """``predict_information`` on the fused path hands the kernel NumPy views of the beliefs
    and poses as given: a `2 x 3` batch, poses as a strided view, in another dtype than the
    beliefs or requiring gradients, each equal to the per-item calls and to the eager path."""
    lo = belief(6, 22, 22, 21, dtype=torch.float32).view(2, 3, 22, 22)
    xy = cell_poses(6, 5, 22, 22, 22).view(2, 3, 5, 2)
    grid = te.OccupancyGrid(lo, RES)
    sensor = SENSORS["360"]
    strided = xy.transpose(0, 1).contiguous().transpose(0, 1)  # the same values, strided
    assert not strided.is_contiguous()
    ref = te.predict_information(grid, xy.float(), sensor)
    assert ref.shape == (2, 3, 5)
    for poses in (strided, xy, xy.float().requires_grad_()):  # float64, float32 with grad
        got = te.predict_information(grid, poses, sensor)
        assert got.dtype == torch.float32 and not got.requires_grad
        assert torch.equal(got, ref)
    singles = torch.stack([te.predict_information(te.OccupancyGrid(lo[i, j], RES),
                                                  xy[i, j].float(), sensor)
                           for i in range(2) for j in range(3)]).view(2, 3, 5)  # fmt: skip
    assert torch.equal(ref, singles)
    with fused.use_fused(False):
        eager = te.predict_information(grid, xy.float(), sensor)
    torch.testing.assert_close(ref, eager, rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("resolution, origin", [(RES, (0.0, 0.0)), (0.037, (-50.31, 33.7)),
                                                (0.1, (1.3, -0.77))])  # fmt: skip
def test_off_centre_positions_take_the_torch_coordinates(dtype, resolution, origin):
    """Off-centre positions go from the centred kernel's test straight to the exact
    traversal with grid coordinates computed in NumPy: the same values, bit for bit, as the
    route through torch's :func:`floor_coordinates` (poses in another dtype, centred poses
    mixed in, a `2 x 3` batch, selected belief rows)."""
    from torch_explore._geometry import floor_coordinates

    h, w = 24, 29
    lo = belief(6, h, w, 31, dtype=dtype).view(2, 3, h, w)
    g = torch.Generator().manual_seed(32)
    size = torch.tensor([w * resolution, h * resolution], dtype=torch.float64)
    unit = torch.rand(2, 3, 9, 2, generator=g, dtype=torch.float64)
    poses = torch.tensor(origin, dtype=torch.float64) + unit * size * 0.999
    cells = te.world_to_cell(poses[..., :3, :], resolution, origin)
    poses[..., :3, :] = te.cell_to_world(cells, resolution, origin, torch.float64)  # centred
    grid = te.OccupancyGrid(lo, resolution, origin)
    sensor = SENSORS["sharp"]
    for model in ("deterministic", "expected"):
        for given in (poses, poses.to(dtype)):
            got = te.predict_information(grid, given, sensor, model)
            p = given.to(dtype)
            ref = predict_information_unchecked(
                grid, p, sensor, model, coords=floor_coordinates(p, resolution, origin)
            )
            assert got.dtype == dtype and got.shape == (2, 3, 9)
            assert torch.equal(got, ref)
        rows = torch.tensor([4, 0])
        flat = te.OccupancyGrid(lo.view(6, h, w), resolution, origin)
        p = poses[0].to(dtype)[:2]
        got = predict_information_unchecked(flat, p, sensor, model, rows=rows)
        ref = predict_information_unchecked(
            flat, p, sensor, model, rows=rows, coords=floor_coordinates(p, resolution, origin)
        )
        assert torch.equal(got, ref)


def test_rows_select_beliefs_without_copying():
    """``rows`` (the lockstep's live trials) gives the values of the selected beliefs."""
    lo = belief(5, 25, 25, 11)
    poses = cell_poses(2, 6, 25, 25, 12)
    rows = torch.tensor([3, 1])
    grid = te.OccupancyGrid(lo, RES)
    sensor = SENSORS["360"]
    for model in ("deterministic", "expected"):
        got = predict_information_unchecked(grid, poses, sensor, model, rows=rows)
        with fused.use_fused(False):
            eager = predict_information_unchecked(grid, poses, sensor, model, rows=rows)
        ref = te.predict_information(te.OccupancyGrid(lo[rows], RES), poses, sensor, model)
        torch.testing.assert_close(got, eager, rtol=1e-5, atol=1e-9)
        assert torch.equal(got, ref)


def test_known_values():
    """An unknown map: every cell in range seen free once (the doctest's 38.5 bits)."""
    grid = te.OccupancyGrid.unknown((40, 40), RES, dtype=torch.float64)
    mi = te.predict_information(grid, torch.tensor([[1.025, 1.025]], dtype=torch.float64),
                                te.RangeSensor())  # fmt: skip
    with fused.use_fused(False):
        eager = te.predict_information(grid, torch.tensor([[1.025, 1.025]],
                                       dtype=torch.float64), te.RangeSensor())  # fmt: skip
    torch.testing.assert_close(mi, eager, rtol=1e-12, atol=0)


def test_tries_cover_every_beam_cell():
    """The trie holds each beam's cells in order: rebuilding the beams from it gives the
    stencil's, and a node's beam count is the number of beams through its prefix."""
    sensor = te.RangeSensor(num_beams=40, max_range=0.4)
    tr = te.sensing.stencil_tries(sensor, RES, torch.float64, (0.0,))
    n = len(tr.node_row)
    leaves = set(range(n)) - set(tr.node_parent.tolist())
    paths = []
    for leaf in leaves:
        path, q = [], leaf
        while q != n:
            path.append((int(tr.node_row[q]), int(tr.node_col[q])))
            q = int(tr.node_parent[q])
        paths.append(tuple(reversed(path)))
    beams = _beam_paths(sensor)
    # every beam ends in a leaf unless it is a prefix of another beam
    assert set(paths) <= set(beams)
    assert all(any(p[: len(b)] == b for p in paths) for b in beams)
    assert float(tr.node_beams[tr.node_parent == n].sum()) == sensor.num_beams
    assert all(int(tr.node_parent[q]) < q or int(tr.node_parent[q]) == n for q in range(n))


def _beam_paths(sensor, heading=0.0):
    st = te.sensing.stencil(te.sensing.turned(sensor, heading), RES, torch.float64,
                            torch.device("cpu"))  # fmt: skip
    ww = st.width
    return [tuple((int(v) // ww - st.half, int(v) % ww - st.half) for v in b if v < ww * ww)
            for b in st.beams.numpy()]  # fmt: skip


@pytest.mark.parametrize("sensor", [te.RangeSensor(num_beams=40, max_range=0.4),
                                    te.RangeSensor(num_beams=130, max_range=0.7),
                                    te.RangeSensor(num_beams=90, fov=math.pi / 2)])  # fmt: skip
def test_beam_order_and_word_entries(sensor):
    """The deterministic kernel's cell lists: each heading's cells in an order that every
    beam follows; each cell's entries (one per 64-beam word) hold exactly the beams through
    it, each word's entries in that order with its reset at the first; the pair and the
    extra rows name every entry of a cell."""
    headings = (0.0, 0.7)
    tr = te.sensing.stencil_tries(sensor, RES, torch.float64, headings)
    words = -(-sensor.num_beams // 64)
    for g, h in enumerate(headings):
        paths = _beam_paths(sensor, h)
        c0, c1 = int(tr.cell_start[g]), int(tr.cell_start[g + 1])
        cells = list(zip(tr.cell_row[c0:c1].tolist(), tr.cell_col[c0:c1].tolist(),
                         strict=True))  # fmt: skip
        assert set(cells) == {c for p in paths for c in p} and len(set(cells)) == len(cells)
        at = {c: i for i, c in enumerate(cells)}
        for p in paths:  # every beam meets its cells in the list's order
            assert [at[c] for c in p] == sorted(at[c] for c in p)
        through = [0] * len(cells)
        entries: list[list[int]] = [[] for _ in cells]
        e0, e1 = int(tr.word_start[g]), int(tr.word_start[g + 1])
        word = -1
        for e in range(e0, e1):
            c = int(tr.word_cell[e]) - c0
            if int(tr.word_reset[e]):
                word += 1
            else:  # within a word: the cells in the list's order
                assert int(tr.word_cell[e]) > int(tr.word_cell[e - 1])
            through[c] |= int(tr.word_mask[e]) << (64 * word)
            entries[c].append(e)
            ww = 2 * tr.half + 1  # the entry's cell in the window around the pose
            assert int(tr.word_window[e]) == (cells[c][0] + tr.half) * ww + cells[c][1] + tr.half
        assert word == words - 1
        for c, cell in enumerate(cells):
            assert through[c] == sum(1 << r for r, p in enumerate(paths) if cell in p)
            assert tuple(tr.cell_pair[c0 + c]) == (entries[c][0], entries[c][-1])
        x0, x1 = int(tr.extra_start[g]), int(tr.extra_start[g + 1])
        extra = sorted(zip((tr.extra_cell[x0:x1] - c0).tolist(), tr.extra_entry[x0:x1].tolist(),
                           strict=True))  # fmt: skip
        assert extra == sorted((c, e) for c, es in enumerate(entries) for e in es[1:-1])


def test_beam_order_refuses_beams_in_opposite_orders():
    """No order follows two beams that meet two cells in opposite orders: a clear error."""
    from torch_explore.exceptions import InvalidValueError
    from torch_explore.sensing.stencils import beam_order

    assert beam_order([((0, 1), (0, 2)), ((0, 1), (1, 1), (0, 2))]) == [(0, 1), (1, 1), (0, 2)]
    with pytest.raises(InvalidValueError, match="opposite orders"):
        beam_order([((0, 1), (0, 2)), ((0, 2), (0, 1))])


def test_switch_and_eager_fallback(monkeypatch):
    """Off, or where the kernels cannot import, the eager path runs: with one warning."""
    grid = te.OccupancyGrid(belief(1, 20, 20, 2)[0], RES)
    poses = cell_poses(1, 4, 20, 20, 3)[0]
    with fused.use_fused(False):
        assert not fused.fused_enabled()
        eager = te.predict_information(grid, poses, SENSORS["360"])
    assert fused.fused_enabled()
    monkeypatch.setattr(fused.registry, "_module", [])
    monkeypatch.setattr(fused.registry, "_failed", [])
    monkeypatch.setitem(sys.modules, "torch_explore.fused.kernels", None)  # import fails
    with pytest.warns(fused.FusedPathWarning, match="eager torch path") as record:
        first = te.predict_information(grid, poses, SENSORS["360"])
        second = te.predict_information(grid, poses, SENSORS["360"])
    assert len(record) == 1
    assert torch.equal(first, eager) and torch.equal(second, eager)
    assert not fused.fused_available()


def test_a_kernel_failure_falls_back_once(monkeypatch):
    """A Numba typing failure inside a kernel call: the eager result, one warning."""
    from numba.core.errors import TypingError

    class Broken:
        def stencil_mi(self, *args):
            raise TypingError("simulated")

    monkeypatch.setattr(fused.registry, "_module", [Broken()])
    monkeypatch.setattr(fused.registry, "_failed", [])
    grid = te.OccupancyGrid(belief(1, 20, 20, 4)[0], RES)
    poses = cell_poses(1, 3, 20, 20, 5)[0]
    with fused.use_fused(False):
        eager = te.predict_information(grid, poses, SENSORS["360"])
    with pytest.warns(fused.FusedPathWarning, match="TypingError"):
        got = te.predict_information(grid, poses, SENSORS["360"])
    assert torch.equal(got, eager)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        te.predict_information(grid, poses, SENSORS["360"])  # no second warning


def test_only_cpu_tensors_without_grad_take_the_fused_path():
    cpu = torch.zeros(2, 2)
    assert fused.runs_fused(cpu)
    assert not fused.runs_fused(torch.zeros(2, 2, device="meta"))
    assert not fused.runs_fused(torch.zeros(2, 2, requires_grad=True))
    with fused.use_fused(False):
        assert not fused.runs_fused(cpu)


@pytest.mark.parametrize("value, enabled", [("0", False), ("false", False), ("1", True)])
def test_environment_switch(value, enabled):
    code = "import torch_explore.fused as f; print(f.fused_enabled())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={"TORCH_EXPLORE_FUSED": value, "PATH": ""}, check=True)  # fmt: skip
    assert out.stdout.strip() == str(enabled)


def test_kernel_alone_on_numpy():
    """The kernel's contract on plain arrays: one pose on an unknown map equals the eager
    value; out-of-map cells add nothing."""
    sensor = te.RangeSensor(num_beams=36, max_range=0.3)
    lo = np.zeros((1, 10, 10))
    tr = te.sensing.stencil_tries(sensor, RES, torch.float64, (0.0,))
    out = np.empty((1, 2))
    p = te.cell_to_world(torch.tensor([[5, 5], [0, 0]]), RES, (0.0, 0.0), torch.float64)
    args = (lo, np.zeros(1, dtype=np.int64), p.unsqueeze(0).numpy(),
            fused.kernel_geometry(RES, (0.0, 0.0)), np.zeros((1, 2), dtype=np.int32),
            *tr.mi_arrays, True, *fused.sensor_constants(sensor, torch.float64), out)  # fmt: skip
    assert fused.launch("stencil_mi", args) == (True, 1)
    # a pose off its cell's centre (0), outside the map or not finite (-1): nothing written
    for shift, status in ((0.2 * RES, 0), (10 * RES, -1), (-0.6 * RES, -1), (math.nan, -1)):
        off = p.unsqueeze(0).numpy().copy()
        off[0, 1, 0] += shift
        out_off = np.full((1, 2), -1.0)
        args_off = (*args[:2], off, *args[3:-1], out_off)
        assert fused.launch("stencil_mi", args_off) == (True, status)
        assert (out_off == -1.0).all()
    grid = te.OccupancyGrid(torch.zeros(10, 10, dtype=torch.float64), RES)
    with fused.use_fused(False):
        eager = te.predict_information(grid, p, sensor)
    np.testing.assert_allclose(out[0], eager.numpy(), rtol=1e-12)
    assert out[0, 1] < out[0, 0]  # the corner pose sees a quarter of the disk


@covers("regression.gp_fit", "regression.posterior")
@pytest.mark.parametrize("nu", [0.5, 1.5, 2.5])
@pytest.mark.parametrize("dims", [2, 3])
def test_gp_matches_eager(nu, dims):
    """Fit and predict (mean and variance), masked samples, a batch: the eager Cholesky
    backend's values to rounding; float32 inputs nearer the float64 truth than eager's."""
    from torch_explore.models import GPSurrogate, MaternHyperparameters

    g = torch.Generator().manual_seed(int(nu * 10) + dims)
    hp = MaternHyperparameters(nu=nu, lengthscale=0.3, outputscale=20.0, noise=0.05,
                               heading_lengthscale=0.8 if dims == 3 else None)  # fmt: skip
    X = torch.rand(3, 10, dims, generator=g, dtype=torch.float64)
    y = torch.rand(3, 10, generator=g, dtype=torch.float64) * 40
    mask = torch.rand(3, 10, generator=g) > 0.2
    Xs = torch.rand(3, 200, dims, generator=g, dtype=torch.float64)
    with fused.use_fused(False):
        mean_e, var_e = GPSurrogate(hp).fit(X, y, mask).predict(Xs)
        mean_32e, _ = GPSurrogate(hp).fit(X.float(), y.float(), mask).predict(Xs.float())
        # the float64 truth of the float32 inputs
        r = [t.float().double() for t in (X, y, Xs)]
        truth = GPSurrogate(hp).fit(r[0], r[1], mask).predict(r[2])[0]
    mean_f, var_f = GPSurrogate(hp).fit(X, y, mask).predict(Xs)
    torch.testing.assert_close(mean_f, mean_e, rtol=1e-5, atol=1e-9)
    torch.testing.assert_close(var_f, var_e, rtol=1e-5, atol=1e-9)
    mean_32f, var_32f = GPSurrogate(hp).fit(X.float(), y.float(), mask).predict(Xs.float())
    assert mean_32f.dtype == var_32f.dtype == torch.float32
    torch.testing.assert_close(mean_32f.double(), truth, rtol=1e-5, atol=1e-5)
    assert (mean_32f.double() - truth).abs().max() <= (mean_32e.double() - truth).abs().max()
    # batched equals its items stacked, bit for bit
    one = GPSurrogate(hp).fit(X[1:2], y[1:2], mask[1:2]).predict(Xs[1:2])
    assert torch.equal(one[0], mean_f[1:2]) and torch.equal(one[1], var_f[1:2])


@covers("regression.gp_fit")
@pytest.mark.parametrize("dims", [2, 3])
@pytest.mark.parametrize("batch", [1, 3, fused.PARALLEL_MIN_BATCH + 1])
def test_gp_fit_predict_equals_fit_then_predict(dims, batch):
    """``fit_predict`` (one kernel call) gives ``fit(...).predict(...)``'s mean bit for bit,
    with masks, poses and batches (the parallel variant included), leaves the surrogate
    fitted as ``fit`` does, and takes the two calls for float32 inputs and on the eager
    path; a matrix that is not positive definite raises as ``fit`` does."""
    from torch_explore.models import GPSurrogate, MaternHyperparameters

    g = torch.Generator().manual_seed(dims * 10 + batch)
    hp = MaternHyperparameters(nu=1.5, lengthscale=0.3, outputscale=20.0, noise=0.05,
                               heading_lengthscale=0.8 if dims == 3 else None)  # fmt: skip
    X = torch.rand(batch, 10, dims, generator=g, dtype=torch.float64)
    y = torch.rand(batch, 10, generator=g, dtype=torch.float64) * 40
    mask = torch.rand(batch, 10, generator=g) > 0.2
    Xs = torch.rand(batch, 123, dims, generator=g, dtype=torch.float64)
    for threads in (1, 2):
        with torch_threads(threads):
            two = GPSurrogate(hp).fit(X, y, mask)
            want_mean, want_var = two.predict(Xs)
            one = GPSurrogate(hp)
            assert torch.equal(one.fit_predict(X, y, mask, Xs), want_mean)
            got_mean, got_var = one.predict(Xs)  # fitted as fit leaves it
            assert torch.equal(got_mean, want_mean) and torch.equal(got_var, want_var)
    low = GPSurrogate(hp).fit_predict(X.float(), y.float(), mask, Xs.float())
    assert torch.equal(low, GPSurrogate(hp).fit(X.float(), y.float(), mask).predict(Xs.float())[0])
    with fused.use_fused(False):
        eager = GPSurrogate(hp).fit_predict(X, y, mask, Xs)
    torch.testing.assert_close(eager, want_mean, rtol=1e-9, atol=1e-9)
    Xn = X.clone()
    Xn[0, 0, 0] = float("nan")  # a kernel matrix no jitter repairs
    with pytest.raises(te.InvalidValueError, match="positive definite"):
        GPSurrogate(hp).fit(Xn, y, torch.ones_like(mask), validate=False)
    with pytest.raises(te.InvalidValueError, match="positive definite"):
        GPSurrogate(hp).fit_predict(Xn, y, torch.ones_like(mask), Xs, validate=False)


@covers("decision.gp_space_values")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("batch", [1, 3, fused.PARALLEL_MIN_BATCH + 1])
def test_gp_space_values_equal_the_regression_values(dtype, batch):
    """``GPSurrogate.fit_predict_values`` (one kernel: fit, mean, the samples' own MI, the
    padding) gives ``regression_values``' values from ``fit_predict`` bit for bit: masked
    samples, samples sharing an action (the last one written wins, as ``scatter`` writes),
    padded action slots, both dtypes, batches (the parallel variant included); the eager
    path and a matrix that is not positive definite as before."""
    from torch_explore.decision.space import ActionSample, ActionSpace
    from torch_explore.models import GPSurrogate, MaternHyperparameters
    from torch_explore.strategies.acquisition import regression_values
    from torch_explore.strategies.base import DecisionProblem

    g = torch.Generator().manual_seed(batch * 7 + (dtype == torch.float32))
    hp = MaternHyperparameters(nu=2.5, lengthscale=0.25, outputscale=30.0, noise=0.1)
    a, n = 57, 10
    cells = torch.randint(0, 40, (batch, a, 2), generator=g)
    space = ActionSpace(positions=te.cell_to_world(cells, 0.05, (0.3, -1.1), dtype),
                        cells=cells, mask=torch.rand(batch, a, generator=g) > 0.1,
                        robot=torch.zeros(batch, 2, dtype=dtype), radius=1.0)  # fmt: skip
    index = torch.randint(0, a, (batch, n), generator=g)
    index[:, 3] = index[:, 1]  # two samples on one action (one masked below, in some rows)
    mask = torch.rand(batch, n, generator=g) > 0.25
    sample = ActionSample(positions=torch.gather(space.positions, 1,
                                                 index.unsqueeze(-1).expand(-1, -1, 2)),
                          mask=mask, index=index,
                          exhausted=torch.zeros(batch, dtype=torch.bool))  # fmt: skip
    mi = (torch.rand(batch, n, generator=g, dtype=torch.float64) * 40).to(dtype)
    grid = te.OccupancyGrid.unknown((40, 40), 0.05, dtype=dtype)
    problem = DecisionProblem(grid, space.robot, space, sample, mi, te.RangeSensor(),
                              "deterministic", hp, 0.1, (0,) * batch, 0.0)  # fmt: skip

    class TwoCalls(GPSurrogate):  # the path through fit_predict
        fit_predict_values = None

    for threads in (1, 2):
        with torch_threads(threads):
            got = regression_values(problem, GPSurrogate(hp))
            want = regression_values(problem, TwoCalls(hp))
            assert torch.equal(got.values, want.values) and got.values.dtype == dtype
            assert torch.equal(got.positions, want.positions)
    assert bool(torch.isinf(got.values).any()) and bool((got.values > 0).any())
    with fused.use_fused(False):
        assert (
            GPSurrogate(hp).fit_predict_values(
                sample.positions, mi, mask, index, space.positions, space.mask
            )
            is None
        )
    bad = sample.positions.clone()
    bad[0, 0, 0] = float("nan")
    with pytest.raises(te.InvalidValueError, match="positive definite"):
        GPSurrogate(hp).fit_predict_values(bad, mi, torch.ones_like(mask), index,
                                           space.positions, space.mask)  # fmt: skip


@covers("decision.choose_best")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_choice_kernel_equals_torchs_choice(dtype):
    """The planner's choice by ``choose_best``: ``torch.max``'s value and first index (ties,
    rows of -inf), the candidate's position, ``best > threshold`` as torch compares with a
    Python number (in the values' dtype: a value of exactly 0.1 in float32 does not exceed
    0.1), waypoints outside the space; a NaN hands the choice back to torch."""
    from torch_explore.fused.decision import choose_best

    g = torch.Generator().manual_seed(3)
    b, c = 40, 17
    v = (torch.rand(b, c, generator=g, dtype=torch.float64) * 4).round().to(dtype)  # ties
    v[0] = -math.inf
    v[1, 5] = torch.tensor(0.1, dtype=dtype)  # at the threshold in the values' dtype
    v[1, v[1] > 0.1] = 0.0
    positions = torch.rand(b, c, 3, generator=g, dtype=dtype)
    index = torch.randint(0, c, (b, c), generator=g)
    index[torch.rand(b, c, generator=g) < 0.3] = -1  # waypoints
    for idx in (None, index):
        best, target, ok, frontier = choose_best(v, positions, idx, 0.1)
        want, j = v.max(dim=-1)
        assert torch.equal(best, want)
        assert torch.equal(target, positions[torch.arange(b), j])
        assert torch.equal(ok, want > 0.1) and not bool(ok[0]) and not bool(ok[1])
        far = ok & (index[torch.arange(b), j] < 0) if idx is not None else torch.zeros_like(ok)
        assert torch.equal(frontier, far)
    assert bool(ok.any()) and bool(frontier.any()) and bool((ok & ~frontier).any())
    v[7, 3] = math.nan
    assert choose_best(v, positions, None, 0.1) is None


@covers("decision.cells_blocked")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_cells_blocked_kernel_equals_torch(dtype):
    """The test of a target's or backtracking pose's cell against a team's blocked cells
    (``world.cells_set``, the ``cells_blocked`` kernel): ``world_to_cell``'s cells, off-map
    poses not blocked, poses on cell boundaries and with headings, equal to the torch test; a
    NaN pose hands it back."""
    from torch_explore.world import cells_set

    def _in_blocked(blocked, xy, grid):
        return cells_set(blocked, xy, grid.resolution, grid.origin)

    g = torch.Generator().manual_seed(11)
    n, h, w, res, origin = 300, 23, 31, 0.05, (-0.4, 0.7)
    grid = te.OccupancyGrid(torch.zeros(n, h, w, dtype=dtype), res, origin)
    blocked = torch.rand(n, h, w, generator=g) < 0.5
    xy = torch.rand(n, 3, generator=g, dtype=torch.float64) * 2 - 0.5
    xy[:, :2] = xy[:, :2] * torch.tensor([w * res, h * res], dtype=torch.float64) + torch.tensor(
        origin, dtype=torch.float64
    )
    xy[:40, :2] = torch.round((xy[:40, :2] - torch.tensor(origin, dtype=torch.float64)) / res) * res
    xy[:40, :2] += torch.tensor(origin, dtype=torch.float64)  # on cell boundaries
    xy = xy.to(dtype)
    got = _in_blocked(blocked, xy, grid)
    with fused.use_fused(False):
        want = _in_blocked(blocked, xy, grid)
    assert torch.equal(got, want) and bool(want.any()) and bool((~want).any())
    rc = te.world_to_cell(xy[:, :2], res, origin)
    off = (rc[:, 0] < 0) | (rc[:, 0] >= h) | (rc[:, 1] < 0) | (rc[:, 1] >= w)
    assert bool(off.any()) and not bool(got[off].any())
    bad = xy.clone()
    bad[5, 0] = math.nan
    with fused.use_fused(False):
        want = _in_blocked(blocked, bad, grid)
    assert torch.equal(_in_blocked(blocked, bad, grid), want)


@contextlib.contextmanager
def torch_threads(n: int):
    """torch's intra-op threads set to ``n`` inside the block."""
    before = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def test_vectorisable_exp_within_one_ulp_of_libm():
    """The GP prediction's branch-free ``exp`` on ``x <= 0``: within 1 ulp of NumPy's (libm's)
    over the whole range, equal to it in most inputs, exactly 1 at 0, 0 below -708 (libm's
    subnormals) and at -inf, NaN kept."""
    from numba import njit

    from torch_explore.fused.kernels.regression import _exp_nonpositive

    @njit
    def run(x, out):
        for i in range(x.shape[0]):
            out[i] = _exp_nonpositive(x[i])

    rng = np.random.default_rng(0)
    x = np.concatenate([-rng.random(200_000) * s for s in (1.0, 40.0, 708.0)])
    x = np.concatenate([x, -np.arange(0, 708, 0.125), [-0.0, -1e-300, -5e-324]])
    out = np.empty_like(x)
    run(x, out)
    ref = np.exp(x)
    assert (np.abs(out - ref) <= np.spacing(ref)).all()
    assert (out == ref).mean() > 0.8
    edge = np.array([0.0, -708.5, -745.0, -1e300, -np.inf, np.nan])
    got = np.empty_like(edge)
    run(edge, got)
    assert got[0] == 1.0 and (got[1:5] == 0.0).all() and np.isnan(got[5])


def test_gp_prediction_in_query_blocks():
    """Queries beyond the kernel's block (512) give the values the same queries give in
    pieces, bit for bit, mean and variance, and the eager values to rounding."""
    from torch_explore.models import GPSurrogate, MaternHyperparameters

    g = torch.Generator().manual_seed(5)
    hp = MaternHyperparameters(nu=1.5, lengthscale=0.3, outputscale=20.0, noise=0.05)
    X = torch.rand(2, 10, 2, generator=g, dtype=torch.float64)
    y = torch.rand(2, 10, generator=g, dtype=torch.float64) * 40
    Xs = torch.rand(2, 1300, 2, generator=g, dtype=torch.float64)
    gp = GPSurrogate(hp).fit(X, y)
    mean, var = gp.predict(Xs)
    pieces = [gp.predict(Xs[:, i : i + 300]) for i in range(0, 1300, 300)]
    assert torch.equal(mean, torch.cat([p[0] for p in pieces], dim=1))
    assert torch.equal(var, torch.cat([p[1] for p in pieces], dim=1))
    with fused.use_fused(False):
        mean_e, var_e = GPSurrogate(hp).fit(X, y).predict(Xs)
    torch.testing.assert_close(mean, mean_e, rtol=1e-5, atol=1e-9)
    torch.testing.assert_close(var, var_e, rtol=1e-5, atol=1e-9)
    empty = gp.predict(Xs[:, :0])  # no query at all
    assert empty[0].shape == empty[1].shape == (2, 0)


def test_gp_jitter_and_failure_like_eager():
    """Repeated samples without noise need jitter (same values as eager); a matrix no jitter
    can save raises the eager path's error."""
    from torch_explore.exceptions import InvalidValueError
    from torch_explore.models import GPSurrogate, MaternHyperparameters

    hp = MaternHyperparameters(nu=2.5, lengthscale=0.3, outputscale=4.0, noise=1e-12)
    X = torch.tensor([[[0.0, 0.0], [0.0, 0.0], [0.1, 0.2]]], dtype=torch.float64)
    y = torch.tensor([[1.0, 1.0, 3.0]], dtype=torch.float64)
    Xs = torch.rand(1, 20, 2, dtype=torch.float64)
    with fused.use_fused(False):
        eager = GPSurrogate(hp).fit(X, y).predict(Xs)[0]
    torch.testing.assert_close(GPSurrogate(hp).fit(X, y).predict(Xs)[0], eager, rtol=1e-5,
                               atol=1e-6)  # fmt: skip
    nan = MaternHyperparameters(nu=2.5, lengthscale=0.3, outputscale=4.0, noise=1e-12)
    bad = X.clone()
    bad[0, 2, 0] = float("nan")
    for f in (False, True):
        with fused.use_fused(f), pytest.raises(InvalidValueError):
            GPSurrogate(nan).fit(bad, y, validate=False)


@covers("scans.TrueScans")
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
@pytest.mark.parametrize("headings", [0, 3])
@pytest.mark.parametrize("sensor", ["360", "90"])
def test_true_scans_match_eager(dtype, headings, sensor):
    """The simulation's true scans: the beliefs updated bit for bit as the eager path does,
    the coverage counts equal, the entropy drops equal to rounding."""
    from torch_explore.simulation.scans import observe_true_scans

    g = torch.Generator().manual_seed(31 + headings)
    h, w = 30, 34
    lo = belief(5, h, w, 40, dtype)
    occ = torch.rand(2, h, w, generator=g) < 0.15
    obs = torch.rand(3, h, w, generator=g) < 0.8
    trials = torch.tensor([4, 0, 2, 3])
    maps = torch.tensor([1, 0, 1, 0])
    poses = cell_poses(1, 4, h, w, 41, headings)[0].to(dtype)
    out = {}
    flags0 = torch.rand(8, h, w, generator=g) < 0.3  # a team's records, partly set
    rows = torch.tensor([[0, 4], [1, 5], [2, 6], [3, 7]])  # scans share no row
    for f in (False, True):
        x, flags = lo.clone(), flags0.clone()
        with fused.use_fused(f):
            drop, gained, new = observe_true_scans(
                x,
                occ,
                trials,
                maps,
                poses,
                SENSORS[sensor],
                RES,
                (0.0, 0.0),
                obs,
                torch.tensor([2, 0, 1, 1]),
                marks=(flags, rows),
            )
        out[f] = (x, drop, gained, flags, new)
    assert torch.equal(out[True][0], out[False][0])
    assert torch.equal(out[True][2], out[False][2])
    torch.testing.assert_close(out[True][1], out[False][1], rtol=1e-5, atol=1e-5)
    assert torch.equal(out[True][3], out[False][3]) and torch.equal(out[True][4], out[False][4])
    assert not torch.equal(out[True][0], lo)  # something was observed
    # the flags: the observable cells each scan observed; the counts: those new to a row
    win = centred_scans(lo.clone(), occ, trials, maps, poses, SENSORS[sensor], RES, (0.0, 0.0))
    want, counts = flags0.clone().view(8, -1), torch.zeros(4, 2, dtype=torch.long)
    for i, m in enumerate([2, 0, 1, 1]):
        seen = torch.zeros(h * w, dtype=torch.bool)
        seen[win.cells[i][win.observed[i]]] = True
        seen &= obs[m].view(-1)
        for q, r in enumerate(rows[i].tolist()):
            counts[i, q] = (seen & ~want[r]).sum()
            want[r] |= seen
    assert torch.equal(out[True][3], want.view(8, h, w)) and torch.equal(out[True][4], counts)
    assert int((counts > 0).sum()) >= 6  # cells were flagged


@pytest.mark.parametrize("dims", [2, 3])
def test_trial_state_move_records_in_the_kernel_bit_for_bit(dims, monkeypatch):
    """``TrialState.move`` with its records (entropy, coverage, path, pose) updated inside the
    scan kernel: every record and belief equal to the torch bookkeeping after the same moves
    (the kernel's step length is torch's 2-norm bit for bit), for trials moving in any order,
    cell-centred and continuous targets mixed across calls."""
    from torch_explore.simulation import state as state_module
    from torch_explore.simulation.state import TrialState

    worlds = [te.maze(seed=1), te.maze(seed=2), te.maze(seed=1)]
    starts = torch.stack([w.random_free_position(seed=i) for i, w in enumerate(worlds)])
    sensor = te.RangeSensor(num_beams=90, fov=math.pi) if dims == 3 else te.RangeSensor()
    g = torch.Generator().manual_seed(5)
    moves = []
    for k in range(12):  # free cells of each world, as cell centres (one call off-centre)
        ids = torch.randperm(3, generator=g)[: 1 + k % 3]
        t = torch.stack([worlds[i].random_free_position(seed=100 * k + i) for i in ids.tolist()])
        if k == 7:
            t = t + 0.011  # continuous targets: the whole-map update
        if dims == 3:
            t = torch.cat((t, torch.rand(len(ids), 1, generator=g) * 6 - 3), dim=1)
        moves.append((ids, t.to(torch.float32)))
    got = {}
    for book in (True, False):
        monkeypatch.setattr(state_module, "norm_rounding_matches", lambda b=book: b)
        st = TrialState(worlds, starts, sensor, 0.9, dims=dims)
        for ids, t in moves:
            st.move(ids, t)
        got[book] = (st.logodds, st.entropy, st.covered, st.path, st.pose)
    for a, b in zip(got[True], got[False], strict=True):
        assert torch.equal(a, b)
    assert float(got[True][3].min()) > 0.0  # every trial moved


def test_bound_scans_equal_the_call_and_rebind_on_new_tensors():
    """``FusedScans`` (the scan kernel bound to a state's persistent tensors) gives
    ``fused_centred_scans``' beliefs and counts bit for bit; it binds only the very tensors
    it was made with, and ``TrialState`` rebinds when its observable masks are replaced (a
    restart in a new free component), its moves still equal to a fresh state's."""
    from torch_explore.simulation.state import TrialState
    from torch_explore.world.scans import FusedScans, fused_centred_scans

    g = torch.Generator().manual_seed(4)
    h, w = 30, 34
    occ = torch.rand(2, h, w, generator=g) < 0.15
    obs = torch.rand(2, h, w, generator=g) < 0.8
    trials, maps = torch.tensor([3, 0, 1]), torch.tensor([1, 0, 1])
    poses = cell_poses(1, 3, h, w, 5)[0].float()
    a, b = belief(4, h, w, 6, torch.float32), belief(4, h, w, 6, torch.float32)
    sensor = te.RangeSensor()
    bound = FusedScans(a, occ, sensor, RES, (0.0, 0.0), obs, 0.4)
    got = bound(trials, maps, poses, maps)
    want = fused_centred_scans(b, occ, trials, maps, poses, sensor, RES, (0.0, 0.0), obs, maps,
                               0.4)  # fmt: skip
    assert torch.equal(a, b) and all(torch.equal(x, y) for x, y in zip(got, want, strict=True))
    assert bound.binds(a, occ, obs, None) and not bound.binds(b, occ, obs, None)
    assert not bound.binds(a, occ, obs.clone(), None)

    occupied = torch.zeros(40, 40, dtype=torch.bool)
    occupied[:, 20] = True  # two free components: a restart across the wall adds a mask
    occupied[[0, -1], :] = True
    occupied[:, [0, -1]] = True
    world = te.GridMap(occupied, RES)
    left, right = te.cell_to_world(torch.tensor([[10, 10], [10, 30]]), RES)
    state = TrialState([world], left.view(1, 2), sensor, 0.9)
    fresh = TrialState([world], right.view(1, 2), sensor, 0.9)
    state.move(torch.tensor([0]), te.cell_to_world(torch.tensor([[12, 9]]), RES))
    masks, bound = state.masks, state._scans
    state.restart(torch.tensor([0]), right.view(1, 2))
    assert state.masks is not masks  # the new component's mask joined: new tensor
    for cell in ([10, 32], [14, 33], [20, 25]):
        t = te.cell_to_world(torch.tensor([cell]), RES)
        state.move(torch.tensor([0]), t)
        fresh.move(torch.tensor([0]), t)
    assert state._scans is not bound
    for name in ("logodds", "entropy", "covered", "path", "pose"):
        assert torch.equal(getattr(state, name), getattr(fresh, name)), name
    assert float(state.coverage()[0]) > 0


def test_scan_records_step_length_is_torchs_norm():
    """The scan kernel's records at float64 poses on a grid with an odd origin (where the
    step's 2-norm with and without an fma differ in about one step in ten): the path grows
    by torch's norm of each step bit for bit, the entropy falls by the drop, the coverage
    grows by the gained cells and the poses are written."""
    from torch_explore.world.scans import fused_centred_scans

    if not fused.norm_rounding_matches():
        pytest.skip("this torch's 2-norm does not round with an fma")
    h, w, res, origin = 40, 44, 0.0517, (-3.217, 1.093)
    g = torch.Generator().manual_seed(9)
    occ = torch.rand(1, h, w, generator=g) < 0.1
    n = 300
    lo = torch.zeros(n, h, w, dtype=torch.float64)
    cells = torch.stack((torch.randint(0, h, (n,), generator=g),
                         torch.randint(0, w, (n,), generator=g)), dim=1)  # fmt: skip
    poses = te.cell_to_world(cells, res, origin, torch.float64)
    start = torch.rand(n, 2, generator=g, dtype=torch.float64) * 2
    entropy = torch.rand(n, generator=g, dtype=torch.float64) * 1e3
    records = (entropy.clone(), torch.arange(n), torch.ones(n, dtype=torch.float64),
               start.clone())  # fmt: skip
    trials, maps = torch.arange(n), torch.zeros(n, dtype=torch.long)
    obs = torch.ones(1, h, w, dtype=torch.bool)
    out = fused_centred_scans(lo, occ, trials, maps, poses, te.RangeSensor(), res, origin, obs,
                              maps, 0.5, None, records)  # fmt: skip
    drop, gained, _ = out
    step = torch.linalg.vector_norm(poses - start, dim=1)
    plain = (poses - start).pow(2).sum(dim=1).sqrt()
    assert int((step != plain).sum()) > 10  # the roundings differ on these steps
    assert torch.equal(records[2], 1.0 + step)
    assert torch.equal(records[0], entropy - drop) and float(drop.min()) > 0
    assert torch.equal(records[1], torch.arange(n) + gained)
    assert torch.equal(records[3], poses)


def test_norm_rounding_probe_matches_the_kernels():
    """``norm_rounding_matches`` holds here (x86-64 torch, whose 2-norm over a last dimension
    of 2 is ``sqrt(fma(y, y, x * x))``), and then ``pair_norms`` is torch's norm on fresh
    random pairs of both dtypes, one row and many; plain ``sqrt(x * x + y * y)`` is not."""
    if not fused.norm_rounding_matches():
        pytest.skip("this torch's 2-norm does not round with an fma: the kernels that need it "
                    "take the eager path")  # fmt: skip
    from torch_explore.fused import kernels

    g = torch.Generator().manual_seed(77)
    for dtype in (torch.float32, torch.float64):
        xy = ((torch.rand(20000, 2, generator=g, dtype=torch.float64) - 0.5) * 1e3).to(dtype)
        ours = np.empty(20000, dtype=xy.numpy().dtype)
        kernels.pair_norms(xy.numpy(), ours)
        assert np.array_equal(ours, torch.linalg.vector_norm(xy, dim=1).numpy())
        assert np.array_equal(ours[:1], torch.linalg.vector_norm(xy[:1], dim=1).numpy())
        plain = np.sqrt(xy[:, 0].numpy() ** 2 + xy[:, 1].numpy() ** 2)
        assert not np.array_equal(ours, plain)  # the test can tell the two roundings apart


@covers(
    "actions.centred_action_space",
    "actions.stencil_centres",
    "actions.line_of_sight",
    "actions.compact_actions",
)
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize(
    ("radius", "robot_radius", "shift", "origin"),
    [(0.3, 0.0, 0.0, (0.0, 0.0)), (0.5, 0.0, 0.0, (-3.217, 1.5)), (0.5, 0.0, 0.013, (0.0, 0.0)),
     (0.5, 0.05, 0.0, (1.1, -0.7)), (2.5, 0.0, 0.0, (0.0, 0.0))],
)  # fmt: skip
def test_action_space_matches_eager_exactly(radius, robot_radius, shift, origin, dtype):
    """The fused candidates' centres, line of sight and compaction: the same action spaces,
    bit for bit, for cell-centred and off-centre robots, footprints, origins, a reach beyond
    the cached stencils, a batch shape of two dimensions."""
    lo = belief(6, 40, 44, 50).to(dtype)
    if robot_radius:  # sparse obstacles, so that the footprint leaves some actions
        lo = -lo.abs()
        lo[..., ::6, ::7] = 2.0
    grid = te.OccupancyGrid(lo.reshape(2, 3, 40, 44), RES, origin)
    robots = cell_poses(1, 6, 40, 44, 51)[0].to(dtype) + shift
    robots = (robots + torch.tensor(origin, dtype=dtype)).reshape(2, 3, 2)
    sensor = te.RangeSensor(max_range=max(1.0, radius))
    kw = dict(radius=radius, robot_radius=robot_radius)
    with fused.use_fused(False):
        eager = te.action_space(grid, robots, sensor, **kw)
    got = te.action_space(grid, robots, sensor, **kw)
    for name in ("mask", "cells", "positions", "robot"):
        assert torch.equal(getattr(got, name), getattr(eager, name))
        assert getattr(got, name).is_contiguous()
    assert int(got.mask.sum()) > 0 and not bool(got.mask.all())


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("threshold", [0.5, 0.3, 0.9, 1.0])
def test_action_space_free_test_at_the_sigmoid_boundary(threshold, dtype):
    """The kernel's free test (a log-odds below the sigmoid test's boundary in the dtype)
    decides the cells the eager ``sigmoid(l) < threshold`` decides, at the boundary too:
    beliefs within a few ulps of logit(threshold) (where sigmoid saturates for 1), of
    -1.8e-7 and of 0, on both sides."""
    g = torch.Generator().manual_seed(int(threshold * 100))
    saturates = 36.7368005696771 if dtype == torch.float64 else 16.635532  # sigmoid rounds to 1
    x = torch.tensor(math.log(threshold / (1 - threshold)) if threshold < 1 else saturates,
                     dtype=dtype)  # fmt: skip
    ints = torch.int32 if dtype == torch.float32 else torch.int64
    steps = torch.arange(-40, 41).to(ints)  # a few ulps either way (of positive values)
    near = [(c.abs().reshape(1).view(ints) + steps).view(dtype) * c.sign()
            for c in (x, torch.tensor(-1.8e-7, dtype=dtype)) if c != 0]  # fmt: skip
    tiny = torch.arange(0, 41).to(ints).view(dtype)  # 0 and the smallest subnormals
    pool = torch.cat([*near, tiny, -tiny, torch.tensor([-3.3e-16], dtype=dtype)])
    lo = pool[torch.randint(pool.numel(), (4, 30, 30), generator=g)]
    lo[:, ::5, ::5] = -2.0  # some cells free under any threshold
    grid = te.OccupancyGrid(lo, RES)
    robots = cell_poses(1, 4, 30, 30, 52)[0].to(dtype)
    rc = te.world_to_cell(robots, RES, (0.0, 0.0))
    lo[torch.arange(4), rc[:, 0], rc[:, 1]] = -2.0
    kw = dict(radius=0.5, free_threshold=threshold)
    with fused.use_fused(False):
        eager = te.action_space(grid, robots, te.RangeSensor(), **kw)
    got = te.action_space(grid, robots, te.RangeSensor(), **kw)
    for name in ("mask", "cells", "positions"):
        assert torch.equal(getattr(got, name), getattr(eager, name))
    free = torch.sigmoid(lo) < threshold
    assert bool(free.any()) and not bool(free.all())
    if threshold == 0.5:  # the boundary is not 0: the test sees beliefs between them
        assert not torch.equal(free, lo < 0)


@covers("scans.ray_march")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("seed", range(6))
def test_ray_caster_equals_eager_bit_for_bit(seed, dtype):
    """The fused RayCaster marches the eager caster's jumps with its expressions: the same
    ranges bit for bit (and cast_rays'), over random maps and sensors, poses on cell centres,
    on boundaries and corners and inside obstacles, with headings, against several maps."""
    g = torch.Generator().manual_seed(seed)
    h, w = 24 + 3 * seed, 30
    res = (0.05, 0.1, 0.07)[seed % 3]
    sensor = (te.RangeSensor(num_beams=360, max_range=1.0),
              te.RangeSensor(num_beams=45, max_range=0.8, fov=math.pi / 2),
              te.RangeSensor(num_beams=17, max_range=1.5))[seed % 3]  # fmt: skip
    occ = torch.rand(2, h, w, generator=g) < 0.05 + 0.04 * seed
    occ[:, h // 2, w // 2] = True
    size = torch.tensor([w * res, h * res], dtype=torch.float64)
    anywhere = torch.rand(2, 40, 2, generator=g, dtype=torch.float64) * size * 0.98 + 1e-3
    cells = torch.floor(anywhere / res)
    on_grid = torch.cat((cells[:, :10] * res, (cells[:, 10:20] + 0.5) * res,
                         torch.stack(((cells[:, 20:30, 0] + 0.5) * res,
                                      cells[:, 20:30, 1] * res), -1)), 1)  # fmt: skip
    poses = torch.cat((anywhere, on_grid, torch.full((2, 1, 2), 0.0)), 1)
    poses[:, -1] = torch.tensor([w // 2 + 0.3, h // 2 + 0.6]) * res  # inside an obstacle
    origin = (0.0, 0.0) if seed % 2 else (-1.37, 2.113)
    poses = (poses + torch.tensor(origin, dtype=torch.float64)).to(dtype)
    turned = torch.cat((poses, torch.rand(2, poses.shape[1], 1, generator=g).to(dtype) * 7), -1)
    caster = te.RayCaster(occ, sensor, res, origin)
    for p in (poses, turned, poses[:, 10:20]):
        got = caster.cast(p)
        with fused.use_fused(False):
            eager = caster.cast(p)
        assert torch.equal(got, eager)
        assert torch.equal(got, te.cast_rays(occ, p, sensor, res, origin))
    assert float(got.min()) < sensor.max_range  # some beams were stopped
    one = caster.cast(poses[:, :1])
    assert torch.equal(one, caster.cast(poses)[:, :1])  # batched == stacked
    assert float(caster.cast(poses)[:, -1].abs().max()) == 0.0  # a pose inside an obstacle


@covers("sampling.sobol_draw", "sampling.sobol_points")
@pytest.mark.parametrize("default", [torch.float32, torch.float64])
def test_sobol_points_equal_the_engine_bit_for_bit(default):
    """The fused Sobol points: SobolEngine(2, scramble=True, seed).draw(n) per seed, bit for
    bit (and the eager batched product's), at both default dtypes (the engine's first point
    goes through the default dtype)."""
    from torch_explore.decision.sampling import _sobol_points

    before = torch.get_default_dtype()
    torch.set_default_dtype(default)
    try:
        for n in (1, 2, 10, 33, 64):
            seeds = [0, 7, n, 2**31 - 1, 123456789]
            engines = [torch.quasirandom.SobolEngine(2, True, s) for s in seeds]
            want = torch.stack([e.draw(n, dtype=torch.float64) for e in engines])
            for dtype in (torch.float32, torch.float64):
                got = _sobol_points(n, seeds, dtype)
                with fused.use_fused(False):
                    assert torch.equal(got, _sobol_points(n, seeds, dtype))
                assert torch.equal(got, want.to(dtype))
    finally:
        torch.set_default_dtype(before)


@covers("sampling.sobol_polar")
@pytest.mark.parametrize("default", [torch.float32, torch.float64])
def test_sobol_polar_map_equals_the_torch_expressions(default):
    """The points' polar map drawn in planes by one kernel (``theta`` formed in it, the square
    root and cosines by torch on the planes): ``radius * u[..., 0].sqrt()`` and the cosine and
    sine of ``2 pi * u[..., 1]`` on ``_sobol_points``, bit for bit, serial and parallel
    (64 seeds on two threads), at both default dtypes; the eager path too."""
    from torch_explore.decision.sampling import _sobol_points, polar_sobol_points

    rng = np.random.default_rng(11)
    before, threads = torch.get_default_dtype(), torch.get_num_threads()
    torch.set_default_dtype(default)
    try:
        for b, nthreads in ((1, 1), (5, 1), (64, 2)):
            torch.set_num_threads(nthreads)
            seeds = [int(v) for v in rng.integers(0, 2**63 - 1, b)]
            for n in (1, 10, 20):
                for dtype in (torch.float32, torch.float64):
                    for radius in (0.5, 1 / 3, 0.7123456789):
                        u = _sobol_points(n, seeds, dtype)
                        theta = 2.0 * math.pi * u[..., 1]
                        want = (radius * u[..., 0].sqrt(), theta.cos(), theta.sin())
                        got = polar_sobol_points(n, seeds, dtype, radius)
                        with fused.use_fused(False):
                            eager = polar_sobol_points(n, seeds, dtype, radius)
                        for g, e, w in zip(got, eager, want, strict=True):
                            assert g.dtype == dtype and g.shape == (b, n) and g.is_contiguous()
                            assert torch.equal(g, w) and torch.equal(e, w)
    finally:
        torch.set_default_dtype(before)
        torch.set_num_threads(threads)


@covers("sampling.sobol_random_bits")
def test_kernel_random_bits_are_torch_generators(monkeypatch):
    """The kernel's MT19937 draws torch's CPU generator's bits for random seeds in [0, 2^63)
    (the engine's shift, then its scrambling matrices); where the once-per-process check
    says otherwise, the samples take torch's own draws (the same points)."""
    from torch_explore.decision import sampling as actions
    from torch_explore.fused import kernels

    rng = np.random.default_rng(3)
    seeds = [int(v) for v in rng.integers(0, 2**63 - 1, 40)] + [0, 2**32 - 1, 2**32]
    shift = np.empty((len(seeds), 2, 1, 30), dtype=np.float32)
    ltm = np.empty((len(seeds), 2, 30, 30), dtype=np.float32)
    kernels.sobol_random_bits(np.array(seeds, dtype=np.int64), shift, ltm)
    g = torch.Generator()
    for i, s in enumerate(seeds):
        g.manual_seed(s)
        assert np.array_equal(shift[i], torch.randint(2, (2, 1, 30), generator=g).numpy())
        assert np.array_equal(ltm[i], torch.randint(2, (2, 30, 30), generator=g).numpy())
    assert actions._kernel_draws_like_torch()
    fast = actions._sobol_points(10, seeds, torch.float64)
    monkeypatch.setattr(actions, "_kernel_draws_like_torch", lambda: False)
    assert torch.equal(actions._sobol_points(10, seeds, torch.float64), fast)


@covers("sampling.sample_nearest")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_sample_actions_match_eager_bit_for_bit(dtype):
    """The fused snapping of Sobol points to actions makes the eager choices: the same
    samples, over small and large spaces, exhausted items and items whose points' nearest
    actions clash (the sequential greedy), on and off the cell centres."""
    from torch_explore.decision.sampling import _sobol_points

    world = te.maze(seed=1)
    g = torch.Generator().manual_seed(5)
    clashes = exhausted = 0
    for radius, n, shift in ((0.15, 5, 0.0), (0.25, 10, 0.013), (0.5, 20, 0.0), (0.1, 30, 0.0)):
        lo = (torch.rand(6, *world.shape, generator=g) * 6 - 4).to(dtype)
        grid = te.OccupancyGrid(lo, world.resolution)
        robots = world.random_free_positions(6, seed=int(n)).to(dtype) + shift
        space = te.action_space(grid, robots, te.RangeSensor(), radius=radius)
        seeds = list(range(n, n + 6))
        got = te.sample_actions(space, n, seeds)
        with fused.use_fused(False):
            want = te.sample_actions(space, n, seeds)
        for name in ("index", "positions", "mask", "exhausted"):
            assert torch.equal(getattr(got, name), getattr(want, name))
        exhausted += int(want.exhausted.sum())
        # rows where the points' own nearest actions are not distinct: the greedy ran
        u = _sobol_points(n, seeds, dtype)
        r, th = radius * u[..., 0].sqrt(), 2.0 * math.pi * u[..., 1]
        t = space.robot.unsqueeze(1) + torch.stack((r * th.cos(), r * th.sin()), -1)
        d2 = ((t.unsqueeze(2) - space.positions.unsqueeze(1)) ** 2).sum(-1)
        near = torch.where(space.mask.unsqueeze(1), d2, math.inf).argmin(-1)[
            :, : min(n, d2.shape[-1])
        ]
        distinct = torch.tensor([len(set(row.tolist())) == len(row) for row in near])
        clashes += int((~distinct & ~want.exhausted).sum())
    assert clashes > 0 and exhausted > 0


@covers("regression.posterior")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize(("nu", "dims"), [(0.5, 2), (1.5, 3), (2.5, 2), (2.5, 3)])
def test_weighted_kernel_sum_matches_eager(nu, dims, dtype):
    """The SVR's prediction core, sum_i k(x_i, x_j) w_i, by the fused kernel: the eager value
    within 1e-5 relative, for positions and poses (the heading kernel), batched."""
    from torch_explore.models.kernels import weighted_kernel_sum

    g = torch.Generator().manual_seed(7)
    x1 = torch.rand(3, 12, dims, generator=g, dtype=torch.float64).to(dtype)
    x2 = torch.rand(3, 40, dims, generator=g, dtype=torch.float64).to(dtype)
    w = (torch.randn(3, 12, generator=g, dtype=torch.float64) * 4).to(dtype)
    hl = 0.7 if dims == 3 else None
    got = weighted_kernel_sum(x1, w, x2, nu, 0.3, 10.0, hl)
    with fused.use_fused(False):
        want = weighted_kernel_sum(x1, w, x2, nu, 0.3, 10.0, hl)
    assert got.dtype == dtype and got.shape == (3, 40)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5 * float(want.abs().max()))


@covers("regression.svr_dual")
@pytest.mark.parametrize("seed", range(4))
def test_svr_dual_matches_eager(seed):
    """The fused SVR dual: the eager interior-point method item by item. One item: the same
    iterations, beta and bias to 1e-9 (the linear solves round differently); a batch: each
    item stops at its own convergence (the eager loop runs until all have), so the
    predictions agree to the method's tolerance; batched == stacked, bit for bit."""
    from torch_explore.models import solve_svr_dual
    from torch_explore.models.kernels import matern_kernel

    g = torch.Generator().manual_seed(seed)
    b, n = 12, (10, 20, 5, 2)[seed]
    X = torch.rand(b, n, 2, generator=g, dtype=torch.float64)
    y = torch.rand(b, n, generator=g, dtype=torch.float64) * torch.tensor([30.0, 3.0, 0.05])[
        torch.arange(b) % 3].unsqueeze(1)  # fmt: skip
    mask = torch.rand(b, n, generator=g) > 0.2
    K = matern_kernel(X, X, 2.5, 0.3, 10.0)
    beta, bias = solve_svr_dual(K, y, 10.0, 0.1, mask)
    with fused.use_fused(False):
        e_beta, e_bias = solve_svr_dual(K, y, 10.0, 0.1, mask)
        one = [solve_svr_dual(K[i : i + 1], y[i : i + 1], 10.0, 0.1, mask[i : i + 1])
               for i in range(b)]  # fmt: skip
    for i in range(b):  # single items: the same method
        got = solve_svr_dual(K[i : i + 1], y[i : i + 1], 10.0, 0.1, mask[i : i + 1])
        assert torch.equal(got[0], beta[i : i + 1]) and torch.equal(got[1], bias[i : i + 1])
        # (targets inside the tube, every third item: beta = 0 and any bias in an interval
        # is optimal; the ill-conditioned last Newton steps round apart)
        close = 1e-9 if i % 3 < 2 else 1e-3
        torch.testing.assert_close(got[0], one[i][0], rtol=close, atol=close)
        torch.testing.assert_close(got[1], one[i][1], rtol=close, atol=close)
    Ks = matern_kernel(X, torch.rand(b, 50, 2, generator=g, dtype=torch.float64), 2.5, 0.3, 10.0)
    pred = (Ks * beta.unsqueeze(-1)).sum(1) + bias.unsqueeze(-1)
    e_pred = (Ks * e_beta.unsqueeze(-1)).sum(1) + e_bias.unsqueeze(-1)
    tol = 1e-5 * (1.0 + y.abs().amax(1, keepdim=True))
    posed = torch.arange(b) % 3 < 2  # (the eager batch had NaNs there: now guarded)
    assert bool(((pred - e_pred).abs() <= tol)[posed].all())
    # targets inside the tube: beta = 0, and both biases are optimal (every target within
    # epsilon of it; masked targets do not count)
    for bb in (bias, e_bias):
        off = ((y - bb.unsqueeze(1)).abs() - 0.1).where(mask, -1.0)[~posed]
        assert float(off.max()) <= 1e-6
    assert bool((beta.abs() <= 10.0 + 1e-9).all()) and float(beta.sum(1).abs().max()) < 1e-6
    assert not bool(beta[~mask].any())


@covers("decision.space_sample_mi")
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("model", ["deterministic", "expected"])
@pytest.mark.parametrize("batch", [1, 3, fused.PARALLEL_MIN_BATCH + 1])
def test_space_sample_mi_equals_the_three_calls(dtype, model, batch, monkeypatch):
    """``sampled_space_information`` (the space, its sample and their MI in one kernel call):
    the action space, the sample and the masked MI of ``action_space_unchecked``,
    ``sample_actions`` and ``predict_information_unchecked`` bit for bit, serial and parallel;
    robots off their centres, spaces with fewer actions than samples and a batch without any
    action take the calls themselves; a team's (the space on its own beliefs, its blocked
    cells masked, the MI on another belief) too; the eager path equals it to rounding."""
    from torch_explore.decision.candidates import sampled_space_information
    from torch_explore.decision.sampling import sample_actions
    from torch_explore.decision.space import action_space_unchecked
    from torch_explore.planning.config import FREE_THRESHOLD

    calls = []
    real = fused.launch
    for family in (fused.actions, fused.decision, fused.mi, fused.sampling):
        monkeypatch.setattr(
            family, "launch", lambda name, *a, **k: calls.append(name) or real(name, *a, **k)
        )
    h, w = 30, 34
    lo = belief(batch, h, w, 70 + batch, dtype)
    robots = cell_poses(1, batch + 2, h, w, 71)[0, 2:].to(dtype)  # (not on the border)
    sensor = te.RangeSensor()
    seeds = [3 * i + 5 for i in range(batch)]
    g = torch.Generator().manual_seed(batch)
    blocked = torch.rand(batch, h, w, generator=g) < 0.2  # a team's cells and targets
    known = belief(batch, h, w, 90 + batch, dtype)  # the space's beliefs (a team's own)
    first = action_space_unchecked(te.OccupancyGrid(known, RES), robots, sensor, 0.5,
                                   FREE_THRESHOLD).cells[:, 0]  # fmt: skip
    blocked[torch.arange(batch), first[:, 0], first[:, 1]] = True  # one action each, at least
    cases = {"centred": (lo, robots, None, None), "off-centre": (lo, robots + 0.01, None, None),
             "enclosed": (torch.full_like(lo, 5.0), robots, None, None),
             "a team's": (lo, robots, known, blocked)}  # fmt: skip
    for name, (beliefs, rob, own, cut) in cases.items():
        grid = te.OccupancyGrid(beliefs, RES)
        base = grid if own is None else te.OccupancyGrid(own, RES)
        for threads in (1, 2):
            with torch_threads(threads):
                calls.clear()
                space, sample, mi = sampled_space_information(
                    grid, rob, sensor, 0.5, FREE_THRESHOLD, 10, seeds, model,
                    None if own is None else base, cut,
                )  # fmt: skip
                if name in ("centred", "a team's"):  # one call did it all
                    assert calls[-2:] == ["sobol_polar", "space_sample_mi"]
                    assert not {"centred_action_space", "stencil_mi"} & set(calls)
                want_space = action_space_unchecked(base, rob, sensor, 0.5, FREE_THRESHOLD)
                if cut is not None:
                    want_space = want_space.without_cells(cut)
                want_sample = sample_actions(want_space, 10, seeds)
                want_mi = predict_information_unchecked(grid, want_sample.positions, sensor, model)
                want_mi = torch.where(want_sample.mask, want_mi, torch.zeros_like(want_mi))
            for a, b in ((space.positions, want_space.positions), (space.cells, want_space.cells),
                         (space.mask, want_space.mask), (sample.index, want_sample.index),
                         (sample.positions, want_sample.positions), (mi, want_mi),
                         (sample.mask, want_sample.mask),
                         (sample.exhausted, want_sample.exhausted)):  # fmt: skip
                assert torch.equal(a, b), name
            assert space.robot is rob and space.radius == 0.5
        if cut is not None:  # some actions were blocked, others sampled
            free = action_space_unchecked(base, rob, sensor, 0.5, FREE_THRESHOLD).mask
            assert bool((free & ~space.mask).any()) and bool(sample.mask.any())
        if name == "centred":
            assert bool(sample.mask.any()) and float(mi.max()) > 0
            with fused.use_fused(False):
                eager = sampled_space_information(grid, rob, sensor, 0.5, FREE_THRESHOLD, 10,
                                                  seeds, model)  # fmt: skip
            assert torch.equal(eager[0].positions, space.positions)
            assert torch.equal(eager[1].positions, sample.positions)
            torch.testing.assert_close(eager[2], mi, rtol=1e-5, atol=1e-5)
        if name == "enclosed":
            assert space.mask.shape[-1] == 0 and not bool(sample.mask.any())


def _space_and_sample(grid, trials):
    """An action space (line of sight), a Sobol sample (polar points, snapping) of robots at
    cell centres of ``grid``'s beliefs, and the samples' Sobol points (random bits)."""
    robots = cell_poses(1, len(trials), *grid.shape, 65)[0]
    space = te.action_space(grid, robots, te.RangeSensor())
    from torch_explore.decision.sampling import _sobol_points

    seeds = [int(t) * 7 + 1 for t in trials]
    smp = te.sample_actions(space, 10, seeds)
    return (
        space.mask,
        space.positions,
        smp.index,
        smp.positions,
        _sobol_points(10, seeds, torch.float64),
    )


def test_parallel_variants_equal_the_serial_kernels_bit_for_bit(monkeypatch):
    """Batches of PARALLEL_MIN_BATCH trials or more take the kernels' parallel variants when
    torch runs two threads or more: each trial is computed as the serial loop does it."""
    from torch_explore.fused import kernels
    from torch_explore.models import GPSurrogate, MaternHyperparameters, solve_svr_dual
    from torch_explore.models.kernels import matern_kernel
    from torch_explore.simulation.scans import observe_true_scans

    b = fused.PARALLEL_MIN_BATCH + 2
    lo = belief(b, 26, 30, 60)
    grid = te.OccupancyGrid(lo, RES)
    centred = cell_poses(b, 6, 26, 30, 61, headings=2)
    anywhere = continuous_poses(b, 6, 26, 30, 62)
    hp = MaternHyperparameters(nu=2.5, lengthscale=0.3, outputscale=10.0, noise=0.05)
    g = torch.Generator().manual_seed(63)
    X, y = torch.rand(b, 10, 2, generator=g, dtype=torch.float64), torch.rand(b, 10, generator=g)
    Xs = torch.rand(b, 50, 2, generator=g, dtype=torch.float64)
    at, picked = torch.randint(0, 50, (b, 10), generator=g), torch.rand(b, 10, generator=g) > 0.2
    valid = torch.rand(b, 50, generator=g) > 0.1
    occ = torch.rand(1, 26, 30, generator=g) < 0.2
    obs = torch.ones(1, 26, 30, dtype=torch.bool)
    caster = te.RayCaster(occ, SENSORS["360"], RES)
    trials = torch.arange(b)
    out = {}
    before = torch.get_num_threads()
    calls = []

    def record():  # (after a first run: kernels that call a parallel variant are compiled)
        for name in ("stencil_mi", "general_mi", "gp_predict", "true_scans", "ray_march",
                     "svr_dual", "centred_action_space", "sample_nearest", "sobol_draw",
                     "sobol_polar", "gp_space_values"):  # fmt: skip
            real = getattr(kernels, name + "_parallel")
            rec = lambda *a, _r=real, _n=name: calls.append(_n) or _r(*a)  # noqa: E731
            monkeypatch.setattr(kernels, name + "_parallel", rec)

    try:
        for threads in (2, 1, 2):
            if threads == 1:
                record()
            torch.set_num_threads(threads)
            beliefs, flags = lo.clone(), torch.zeros(2 * b, 26, 30, dtype=torch.bool)
            zero = torch.zeros(b, dtype=torch.long)
            marks = (flags, torch.stack((trials, b + trials), 1))
            scans = observe_true_scans(beliefs, occ, trials, zero, cell_poses(1, b, 26, 30, 64)[0],
                                       SENSORS["360"], RES, (0.0, 0.0), obs, zero,
                                       marks=marks)  # fmt: skip
            out[threads] = (
                flags,
                te.predict_information(grid, centred, SENSORS["90"], "expected"),
                te.predict_information(grid, anywhere, SENSORS["360"]),
                GPSurrogate(hp).fit(X, y.double()).predict(Xs)[0],
                GPSurrogate(hp).fit_predict_values(X, y, picked, at, Xs, valid),
                beliefs,
                *scans,
                caster.cast(anywhere),
                *solve_svr_dual(matern_kernel(X, X, 2.5, 0.3, 10.0), y.double(), 10.0, 0.1),
                *_space_and_sample(grid, trials),
            )
    finally:
        torch.set_num_threads(before)
    assert sorted(set(calls)) == ["centred_action_space", "general_mi", "gp_predict",
                                  "gp_space_values", "ray_march", "sample_nearest", "sobol_draw",
                                  "sobol_polar", "stencil_mi", "svr_dual",
                                  "true_scans"]  # fmt: skip
    for one, two in zip(out[1], out[2], strict=True):
        assert torch.equal(one, two)


def test_warm_up_runs_the_kernels_before_timed_steps_only_on_the_fused_path(monkeypatch):
    from torch_explore.fused import kernels
    from torch_explore.simulation import warm_up

    calls = []
    real = kernels.space_sample_mi  # the decision's space, sample and MI
    monkeypatch.setattr(kernels, "space_sample_mi", lambda *a: calls.append(1) or real(*a))
    world = te.maze(seed=0)
    start = world.random_free_position(seed=0)
    config = te.ExplorationConfig(strategy="gp", samples=10)
    with fused.use_fused(False):
        warm_up(world, start, config)
    assert calls == []
    warm_up(world, start, config)
    assert calls


@covers("decision.history_previous", "decision.history_commit")
@pytest.mark.parametrize("dims", [2, 3])
def test_history_kernels_equal_the_eager_history(dims, monkeypatch):
    """``ActionHistory.previous`` and ``commit`` (begin, then update) on the fused path: the
    same poses, lengths and capacity (grown at the eager rule) as the eager methods, over a
    random run of pushes, backtracks, waits and restarts of 5 robots."""
    from torch_explore.fused import kernels
    from torch_explore.planning.history import ActionHistory

    calls = []
    for name in ("history_previous", "history_commit"):
        real = getattr(kernels, name)
        monkeypatch.setattr(kernels, name, lambda *a, _r=real, _n=name: calls.append(_n) or _r(*a))
    g = torch.Generator().manual_seed(70 + dims)
    hist = {True: ActionHistory(5, dims, capacity=2), False: ActionHistory(5, dims, capacity=2)}
    for step in range(60):
        rows = torch.randperm(5, generator=g)[: int(torch.randint(1, 6, (1,), generator=g))]
        poses = torch.rand(rows.numel(), dims, generator=g)
        targets = torch.rand(rows.numel(), dims, generator=g)
        kind = torch.randint(3, (rows.numel(),), generator=g)  # 0 push, 1 back, 2 stay
        out = {}
        for on, h in hist.items():
            with fused.use_fused(on):
                if step % 17 == 16:
                    h.clear(rows[:1])
                prev, can = h.previous(rows, poses)
                back = (kind == 1) & can
                h.commit(rows, poses, targets, kind == 0, back)
                out[on] = (prev, can)
        assert torch.equal(out[True][1], out[False][1])
        can = out[True][1]
        assert torch.equal(out[True][0][can], out[False][0][can])
        assert torch.equal(hist[True].length, hist[False].length)
        assert torch.equal(hist[True].poses, hist[False].poses)
    assert hist[True].poses.shape[1] > 2  # the slots grew
    assert {"history_previous", "history_commit"} <= set(calls)


@covers("decision.history_decide")
@pytest.mark.parametrize("dims,team", [(2, False), (3, False), (2, True), (3, True)])
def test_history_decide_is_previous_then_commit(dims, team, monkeypatch):
    """``ActionHistory.move`` (the planner's move and its record, one kernel on CPU) gives
    the moves, backtracks and stuck flags of the composition it replaces (``previous``, the
    choice between target, previous pose and staying, with a team's blocked cells the waits
    for a target or previous pose in a teammate's cell, then ``commit``) and leaves the same
    histories, fused and eager, over a random run of 5 robots with restarts, strategies that
    do not backtrack, slots that grow, targets of another dtype and NaN targets (the eager
    path)."""
    from torch_explore.fused import kernels
    from torch_explore.planning.history import ActionHistory
    from torch_explore.world import cells_set

    calls = []
    real = kernels.history_decide
    monkeypatch.setattr(kernels, "history_decide", lambda *a: calls.append(1) or real(*a))
    grid = te.OccupancyGrid(torch.zeros(5, 20, 20), RES, (0.0, 0.0))

    def composed(h, rows, poses, targets, go, backtracks, blocked):  # the planner's code before
        prev, has_prev = h.previous(rows, poses)
        can_back = has_prev & backtracks
        wait = torch.zeros_like(go)
        if blocked is not None:
            in_cell = cells_set(blocked, targets, RES)
            wait = go & in_cell
            go = go & ~in_cell
            back_blocked = ~go & ~wait & can_back & cells_set(blocked, prev, RES)
            wait = wait | back_blocked
            can_back = can_back & ~back_blocked
        back, stuck = ~go & can_back & ~wait, ~go & ~can_back & ~wait
        new = torch.where(go.unsqueeze(1), targets, torch.where(back.unsqueeze(1), prev, poses))
        h.commit(rows, poses, new, go, back)
        return new, go, back, stuck

    g = torch.Generator().manual_seed(80 + dims + 10 * team)
    hists = [ActionHistory(5, dims, capacity=2) for _ in range(3)]
    seen = torch.zeros(3, dtype=torch.long)  # backtracks, stuck robots, waits over the run
    for step in range(80):
        rows = torch.randperm(5, generator=g)[: int(torch.randint(1, 6, (1,), generator=g))]
        k = rows.numel()
        poses = torch.rand(k, dims, generator=g)
        targets = torch.rand(k, dims, generator=g) * 1.2 - 0.1  # some off the map
        if step % 11 == 10:
            targets = targets.double()
        if step % 13 == 12:
            targets[0, 0] = math.nan
        go = torch.rand(k, generator=g) < (0.7 if step < 40 else 0.3)
        blocked = torch.rand(k, 20, 20, generator=g) < 0.3 if team else None
        backtracks = step % 7 != 3
        out = []
        for i, h in enumerate(hists):
            if step % 17 == 16:
                h.clear(rows[:1])
            with fused.use_fused(i != 1):
                if i < 2:
                    out.append(h.move(rows, poses, targets, go, backtracks, blocked, grid))
                else:
                    out.append(composed(h, rows, poses, targets, go, backtracks, blocked))
        for got in out[:2]:
            for a, b in zip(got, out[2], strict=True):
                assert a.dtype == b.dtype
                torch.testing.assert_close(a, b, rtol=0, atol=0, equal_nan=True)
        for h in hists[:2]:
            assert torch.equal(h.length, hists[2].length)
            torch.testing.assert_close(h.poses, hists[2].poses, rtol=0, atol=0, equal_nan=True)
        _, moved, back, stuck = out[2]
        seen += torch.stack((back.sum(), stuck.sum(), (~(moved | back | stuck)).sum()))
    assert hists[0].poses.shape[1] > 2 and calls  # the slots grew; the kernel ran
    assert bool((seen[:2] > 0).all()) and bool(seen[2] > 0) == team
    with pytest.raises(te.InvalidValueError, match="grid"):
        hists[0].move(rows, poses, targets, go, True, torch.zeros(k, 20, 20, dtype=torch.bool))


@covers("decision.sample_target_mi")
@pytest.mark.parametrize("moved,headings", [(False, None), (True, None), (True, 4)])
def test_computed_mi_of_the_targets_equals_the_eager_look_up(moved, headings):
    """The lockstep's computed MI at each informative target (a sample's MI where the target
    is a sample, the MI computed where it is not, NaN where not informative): the kernel's
    look-up gives the eager path's values, for targets among the samples (DA) and targets
    moved to actions that are no sample (as a regression's best action), with headings too."""
    import dataclasses

    from torch_explore.simulation.lockstep import _computed_mi

    b = 6
    lo = belief(b, 40, 44, 90 + b).float()
    g = torch.Generator().manual_seed(92)
    lo[torch.rand(lo.shape, generator=g) < 0.7] = te.RangeSensor().logodds_miss * 2  # free
    grid = te.OccupancyGrid(lo, RES)
    robots = cell_poses(1, b, 40, 44, 91)[0].float()
    if headings:
        robots = torch.cat((robots, torch.zeros(b, 1)), dim=1)
    config = te.ExplorationConfig(strategy="da", samples=10, headings=headings,
                                  info_threshold=0.5)  # fmt: skip
    dec = te.Planner(config, batch_shape=(b,), seed=1).decide(grid, robots)
    if moved:  # every other informative row to an action of its space no sample took
        target, count = dec.target.clone(), 0
        for r in torch.nonzero(dec.informative)[::2, 0].tolist():
            free = dec.space.mask[r].clone()
            free[dec.sample.index[r]] = False
            if bool(free.any()):
                target[r] = dec.space.positions[r, int(torch.nonzero(free)[0])]
                count += 1
        dec = dataclasses.replace(dec, target=target)
        assert count >= 2
    hit = (dec.sample.positions == dec.target.unsqueeze(1)).all(-1).any(-1)
    assert bool(dec.informative.sum() >= 3) and bool(hit.all()) == (not moved)
    computed = []
    for on in (True, False):
        with fused.use_fused(on):
            nan = torch.full((b,), math.nan, dtype=torch.float64)
            computed.append(_computed_mi(grid, dec, config, nan))
    got, want = computed
    assert torch.equal(got.isnan(), want.isnan()) and torch.equal(got.isnan(), ~dec.informative)
    looked_up = hit & dec.informative  # bit for bit; the others computed (each path's MI)
    assert torch.equal(got[looked_up], want[looked_up])
    assert torch.allclose(got[~got.isnan()], want[~want.isnan()], rtol=1e-5, atol=0)
    idx = torch.nonzero(dec.informative & ~hit).squeeze(1)
    mi = predict_information_unchecked(grid, dec.target[idx].unsqueeze(1), config.sensor,
                                       config.model, rows=idx)  # fmt: skip
    assert torch.equal(got[idx], mi.squeeze(1).double()) and (idx.numel() >= 2) == moved


def test_every_operation_is_declared_with_its_reference_and_tested():
    """The registry is the seam: every kernel entry point belongs to a declared operation
    (its ``_parallel`` twin with it; ``pair_norms`` is the launcher's probe of torch's norm),
    every operation names an eager reference that exists and its owner module, and a test
    here checks it against that reference."""
    import importlib

    from torch_explore.fused import kernels

    declared = {k for op in fused.OPERATIONS.values() for k in op.kernels}
    entries = {n for n in kernels.__all__ if not n.endswith("_parallel")}
    assert entries - declared == {"pair_norms"}
    assert declared <= entries
    for name in kernels.__all__:
        if name.endswith("_parallel"):
            assert name.removesuffix("_parallel") in declared, name
    tested = {op for fn in globals().values() for op in getattr(fn, "fused_operations", ())}
    assert tested == set(fused.OPERATIONS), set(fused.OPERATIONS) ^ tested
    for op in fused.OPERATIONS.values():
        module, _, qualname = op.reference.partition(":")
        target = importlib.import_module(module)
        for part in qualname.split("."):
            target = getattr(target, part)
        assert callable(target), op.reference
        assert importlib.import_module(op.owner)


@pytest.mark.parametrize("sensor", ["360", "90", "2rad"])
def test_stencil_tries_assembled_per_heading_equal_the_one_pass_build(sensor):
    """Each heading's part built once and assembled for any set of headings (the decision's
    sampled headings vary from call to call): every array equal to the one-pass construction
    (``reference.ref_stencil_tries``), for single headings, several, unsorted reuse of parts
    and both dtypes."""
    from reference import ref_stencil_tries

    s = SENSORS[sensor]
    for dtype in (torch.float64, torch.float32):
        for headings in [(0.0,), (0.0, 0.785398, 2.5), (2.5,), (-1.2, 0.0, 0.785398, 3.0)]:
            got = te.sensing.stencil_tries(s, RES, dtype, headings)
            want = ref_stencil_tries(s, RES, dtype, headings)
            for field in dataclasses.fields(want):
                a, b = getattr(got, field.name), getattr(want, field.name)
                if isinstance(b, np.ndarray):
                    assert a.dtype == b.dtype and np.array_equal(a, b), field.name
                else:
                    assert a == b, field.name
