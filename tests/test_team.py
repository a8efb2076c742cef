"""Teams of robots sharing one belief (issue 23): the TeamPlanner against slow references
(conditional MI recomputed on beliefs built beam by beam), a team of one against the Planner
and run_trials bit for bit, batched = one by one, the cell rules, the metrics against a
recount, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from reference import ref_cast, ref_integrate

import torch_explore as te
from torch_explore.decision.information import integrate_predicted_scans
from torch_explore.fused import use_fused
from torch_explore.simulation.teams import run_team_trial, run_team_trials


def scanned(world, poses, sensor=None):
    """The belief after one true scan at each pose."""
    sensor = sensor or te.RangeSensor()
    grid = world.unknown_grid()
    for p in poses:
        r = te.cast_rays(world.occupied, p.view(1, -1), sensor, world.resolution)[0]
        grid = grid.integrate_scan(p, r, sensor)
    return grid


@pytest.fixture(scope="module")
def world():
    return te.maze(seed=0)


def test_a_team_of_one_is_the_planner(world):
    config = te.ExplorationConfig(strategy="gp", samples=10)
    team, alone = te.TeamPlanner(config, 1, (2,), seed=7), te.Planner(config, (2,), seed=7)
    poses = world.random_free_positions(2, seed=1)
    grid = te.OccupancyGrid(scanned(world, poses).logodds.expand(2, -1, -1).clone())
    for _ in range(4):
        t = team.decide(grid, poses.unsqueeze(1))
        a = alone.decide(grid, poses)
        assert torch.equal(t.target[:, 0], a.target) and torch.equal(t.value[:, 0], a.value)
        assert torch.equal(t.backtracked[:, 0], a.backtracked)
        poses = a.target
    for key, value in alone.state_dict().items():
        assert torch.equal(team.state_dict()[key], value), key


@pytest.mark.parametrize("fused", [False, True])
def test_a_team_of_one_runs_as_run_trials(world, fused):
    """Bit for bit on the eager path; on the fused one the team's scans (which need their
    windows) stay eager while run_trials' are fused: the same beliefs and trajectories, the
    entropies to rounding."""
    from torch_explore.fused import use_fused

    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=60)
    starts = world.random_free_positions(2, seed=2)
    with use_fused(fused):
        single = te.run_trials([world] * 2, starts, config, seeds=[4, 5])
        team = run_team_trials([world] * 2, starts.unsqueeze(1), config, 1, [4, 5])
    for s, t in zip(single, team, strict=True):
        assert torch.equal(s.trajectory, t.trajectories[0]) and torch.equal(s.belief, t.belief)
        assert s.termination == t.termination
        if fused:
            assert t.entropy[-1].item() == pytest.approx(s.final_entropy, rel=1e-7)
        else:
            assert t.entropy[-1].item() == s.final_entropy


def reference_conditioned(grid, targets, sensor):
    """Robot j's belief under ``sequential``: its predecessors' predicted scans integrated one
    by one, beam by beam (the slow references of casting and MapUpdate)."""
    lo = grid.logodds.reshape(-1, *grid.shape)[0].double().numpy()
    res, org = grid.resolution, grid.origin
    out = [lo.copy()]
    thr = math.log(sensor.occupied_threshold / (1 - sensor.occupied_threshold))
    for t in targets:
        pose = tuple(float(v) for v in t)
        ranges = ref_cast(lo > thr, pose, sensor, res, org)
        lo = ref_integrate(lo, pose, ranges, sensor, res, org)
        out.append(lo.copy())
    return out


@pytest.mark.parametrize("coordination", ["sequential", "independent"])
def test_each_robots_mi_is_conditioned_on_its_predecessors_targets(world, coordination):
    sensor = te.RangeSensor()
    poses = torch.tensor([[1.025, 0.725], [1.325, 0.725], [0.725, 1.025]])
    grid = scanned(world, poses, sensor)
    team = te.TeamPlanner(te.ExplorationConfig(strategy="gp", samples=10),
                          te.TeamConfig(3, coordination), seed=3)  # fmt: skip
    d = team.decide(grid, poses)
    beliefs = reference_conditioned(grid, d.target[:2].tolist(), sensor)
    for j in range(3):
        ref = beliefs[j] if coordination == "sequential" else beliefs[0]
        rgrid = te.OccupancyGrid(torch.from_numpy(ref).float(), grid.resolution, grid.origin)
        dj = d.robots[j]  # over the flattened trials: one here
        mask = dj.sample.mask[0]
        want = te.predict_information(rgrid, dj.sample.positions[0], sensor)
        torch.testing.assert_close(dj.sample_mi[0][mask], want[mask], rtol=1e-4, atol=1e-3)
    if coordination == "sequential":  # conditioning changes what the later robots see
        plain = te.predict_information(grid, d.robots[2].sample.positions[0], sensor)
        assert not torch.allclose(plain, d.robots[2].sample_mi[0])


def test_integrate_predicted_scans_equals_the_reference(world):
    sensor = te.RangeSensor()
    grid = scanned(world, world.random_free_positions(3, seed=4), sensor)
    target = world.random_free_positions(1, seed=9)
    got = integrate_predicted_scans(te.OccupancyGrid(grid.logodds.double()), target[0].double(),
                                    sensor)  # fmt: skip
    want = reference_conditioned(grid, target.tolist(), sensor)[1]
    np.testing.assert_allclose(got.logodds.numpy(), want, atol=1e-9)


@pytest.mark.parametrize("path", ["fused", "eager"])
@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("fov", [360.0, 90.0])
def test_predicted_scans_at_cell_centres_equal_casting_on_the_whole_map(dtype, fov, path):
    """Cell-centred poses take the stencil's window (the fused kernel, or ``centred_scans``);
    the values are the whole-map cast and MapUpdate's bit for bit, headings and windows off
    the map included."""
    with use_fused(path == "fused"):
        _predicted_scans_equal_casting(dtype, fov)


def _predicted_scans_equal_casting(dtype, fov):
    sensor = te.RangeSensor(num_beams=90 if fov < 360 else 360, fov=math.radians(fov))
    g = torch.Generator().manual_seed(3)
    h, w, origin = 40, 50, (0.3, -0.2)
    lo = (torch.randn(2, 3, h, w, generator=g, dtype=torch.float64) * 1.5).to(dtype)
    cells = torch.stack((torch.randint(h, (2, 3), generator=g),
                         torch.randint(w, (2, 3), generator=g)), -1)  # fmt: skip
    cells[0, 0] = torch.tensor([0, 0])
    cells[1, 2] = torch.tensor([h - 1, w - 2])
    poses = te.cell_to_world(cells, 0.05, origin, dtype)
    if fov < 360:
        heading = torch.rand(2, 3, 1, generator=g, dtype=torch.float64) * 2 * math.pi
        poses = torch.cat((poses, heading.to(dtype)), -1)
    grid = te.OccupancyGrid(lo, 0.05, origin)
    got = integrate_predicted_scans(grid, poses, sensor)
    blocked = (lo > sensor.logodds_threshold).reshape(-1, h, w)
    ranges = te.cast_rays(blocked, poses.reshape(6, 1, -1), sensor, 0.05, origin)[:, 0]
    want = grid.integrate_scan(poses, ranges.reshape(2, 3, -1), sensor)
    assert torch.equal(got.logodds, want.logodds) and got.logodds.dtype == dtype
    assert not torch.equal(got.logodds, lo) and torch.equal(grid.logodds, lo)  # a new grid
    off = poses.clone()
    off[..., 0] += 0.013  # continuous poses: the whole-map path
    ranges = te.cast_rays(blocked, off.reshape(6, 1, -1), sensor, 0.05, origin)[:, 0]
    want = grid.integrate_scan(off, ranges.reshape(2, 3, -1), sensor)
    assert torch.equal(integrate_predicted_scans(grid, off, sensor).logodds, want.logodds)
    with pytest.raises(te.OutOfMapError):
        integrate_predicted_scans(grid, poses + 10.0, sensor)


def test_targets_never_share_a_cell_nor_land_on_a_teammate(world):
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=40)
    starts = torch.tensor([[[0.425, 0.425], [0.525, 0.425], [0.425, 0.525], [0.525, 0.525]]])
    res = run_team_trials([world], starts, config, te.TeamConfig(4, "sequential"), [0])[0]
    cells = [te.world_to_cell(t[:, :2], 0.05, (0.0, 0.0)) for t in res.trajectories]
    for step in range(1, res.rounds + 1):
        now = [tuple(c[step].tolist()) for c in cells]
        assert len(set(now)) == 4, (step, now)  # four robots, four cells, every round


def test_batched_equals_one_by_one(world):
    config = te.ExplorationConfig(strategy="da", samples=10, max_steps=25)
    starts = torch.stack([world.random_free_positions(2, seed=s) for s in (1, 2, 3)])
    team = te.TeamConfig(2, "sequential")
    batch = run_team_trials([world] * 3, starts, config, team, [0, 1, 2])
    for b, r in enumerate(batch):
        alone = run_team_trial(world, starts[b], config, team, seed=b)
        for x, y in zip(r.trajectories, alone.trajectories, strict=True):
            assert torch.equal(x, y)
        assert torch.equal(r.entropy, alone.entropy) and r.termination == alone.termination


def test_the_metrics_against_a_recount(world):
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=30)
    starts = world.random_free_positions(2, seed=6)
    r = run_team_trial(world, starts, config, te.TeamConfig(2, "independent"), seed=1)
    sensor = config.sensor
    # recount: each robot's observed cells from its trajectory, scan by scan
    seen = []
    for traj in r.trajectories:
        cells = np.zeros(world.shape, dtype=bool)
        for p in traj.tolist():
            ranges = ref_cast(world.occupied.numpy(), p, sensor, world.resolution, world.origin)
            lo = ref_integrate(np.zeros(world.shape), p, ranges, sensor, world.resolution,
                               world.origin)  # fmt: skip
            cells |= lo != 0
        seen.append(cells)
    free = ~world.occupied.numpy()
    from scipy import ndimage

    labels, _ = ndimage.label(free)
    x, y = starts[0].tolist()
    reach = labels == labels[int(y / 0.05), int(x / 0.05)]
    # observable: the start's free component and the obstacle cells bordering it (8-connected)
    mask = reach | (ndimage.binary_dilation(reach, np.ones((3, 3), bool)) & ~free)
    per = [int((s & mask).sum()) for s in seen]
    union = int(((seen[0] | seen[1]) & mask).sum())
    assert r.observed_sum[-1].item() == sum(per) and r.observed_union[-1].item() == union
    assert r.overlap == pytest.approx(sum(per) / union - 1)
    assert r.robot_coverage.shape == (r.rounds + 1, 2)
    assert 0 <= r.rounds_to_coverage(0.0) <= r.rounds
    lengths = [float(t[1:, :2].sub(t[:-1, :2]).norm(dim=1).sum()) for t in r.trajectories]
    assert r.path_length.tolist() == pytest.approx(lengths)


def test_bad_input_is_refused_with_names(world):
    config = te.ExplorationConfig()
    grid = scanned(world, world.random_free_positions(1, seed=0))
    team = te.TeamPlanner(config, 2)
    p = torch.tensor([[1.025, 0.725], [1.325, 0.725]])
    with pytest.raises(te.InvalidShapeError, match="k = 2 robots"):
        team.decide(grid, p[:1])
    with pytest.raises(te.InvalidValueError, match="robots 0 and 1 of trial 0 stand in one cell"):
        team.decide(grid, torch.tensor([[1.025, 0.725], [1.03, 0.73]]))
    with pytest.raises(te.OutOfMapError):
        team.decide(grid, torch.tensor([[1.025, 0.725], [-1.0, 0.7]]))
    with pytest.raises(te.ConfigurationError, match="coordination must be one of"):
        te.TeamConfig(2, "telepathy")
    with pytest.raises(te.ConfigurationError, match="robots"):
        te.TeamConfig(0)
    with pytest.raises(te.InvalidShapeError, match="B x k x 2"):
        run_team_trials([world], p, config, 2, [0])
    with pytest.raises(te.OutOfMapError):  # a start in a wall
        run_team_trials([world], torch.tensor([[[0.025, 0.025], [1.025, 0.725]]]), config, 2, [0])
    with pytest.raises(te.InvalidValueError, match="one cell"):
        run_team_trials([world], torch.tensor([[[1.025, 0.725], [1.03, 0.73]]]), config, 2, [0])


def test_state_round_trip_and_a_state_of_another_team(world):
    config = te.ExplorationConfig(samples=10)
    poses = torch.tensor([[1.025, 0.725], [1.325, 0.725]])
    grid = scanned(world, poses)
    a = te.TeamPlanner(config, 2, seed=1)
    a.decide(grid, poses)
    b = te.TeamPlanner(config, 2, seed=1)
    b.load_state_dict(a.state_dict(), grid)
    assert torch.equal(a.decide(grid, poses).target, b.decide(grid, poses).target)
    with pytest.raises(te.InvalidValueError, match="team of 2 robots, this planner's has 3"):
        te.TeamPlanner(config, 3).load_state_dict(a.state_dict())


# ---------------------------------------------------------------- frontier assignment


def test_the_hungarian_assignment_is_the_brute_force_minimum():
    import itertools

    from torch_explore.planning.team import min_cost_assignment

    rng = np.random.default_rng(0)
    for k, f in [(2, 3), (3, 3), (3, 2), (4, 5), (1, 4)]:
        for _ in range(20):
            cost = rng.normal(size=(k, f))
            cost[rng.random((k, f)) < 0.2] = np.inf  # unreachable pairs
            got = min_cost_assignment(cost.copy())
            assert all(np.isfinite(cost[r, c]) for r, c in got.items())
            assert len(set(got.values())) == len(got)  # a frontier per robot at most
            best_n, best = -1, np.inf
            for perm in itertools.permutations(range(f), min(k, f)):
                for rows in itertools.combinations(range(k), min(k, f)):
                    pairs = [(r, c) for r, c in zip(rows, perm, strict=True)
                             if np.isfinite(cost[r, c])]  # fmt: skip
                    total = sum(cost[r, c] for r, c in pairs)
                    if len(pairs) > best_n or (len(pairs) == best_n and total < best - 1e-12):
                        best_n, best = len(pairs), total
            assert len(got) == best_n
            assert sum(cost[r, c] for r, c in got.items()) == pytest.approx(best)


def test_burgards_discount_lowers_the_gain_near_a_taken_frontier():
    from torch_explore.planning.team import discounted_assignment

    # two robots, three frontiers: 0 and 1 close together (0.2 m), 2 far; all equally far
    sizes = np.array([0, 20, 20, 10])  # label 0 is no frontier
    centres = np.array([[0.0, 0.0], [4.0, 0.0], [100.0, 0.0]])  # cells
    dist = np.array([[1.0, 1.1, 1.2], [1.0, 1.1, 1.2]])
    gains = sizes[1:] * 0.05
    cost = dist - gains
    hungarian = te.planning.team.min_cost_assignment(cost.copy())
    assert sorted(hungarian.values()) == [0, 1]  # the two big frontiers side by side
    chosen = discounted_assignment(cost.copy(), sizes, centres, np.array([True, True]), 0.05,
                                   1.0, 1.0)  # fmt: skip
    # robot 0 takes frontier 0; frontier 1, 0.2 m away, keeps 20 % of its gain, so robot 1
    # goes to frontier 2
    assert chosen == {0: 0, 1: 2}


def test_frontier_assign_sends_two_robots_to_two_ends_of_a_corridor():
    from torch_explore.planning.team import assign_frontiers

    lo = np.full((5, 40), 2.0)  # walls
    lo[2, 1:39] = -1.0  # a corridor, known free
    lo[2, 0] = lo[2, 39] = 0.0  # unknown at both ends: two frontiers
    plan = assign_frontiers(lo, [(2, 18), (2, 21)], 0.05, 0.0, 1.0, 0.0, 0.5, False, 1.0)
    (w0, c0), (w1, c1) = plan
    assert w0[1] < 18 and w1[1] > 21  # each to its nearer end, not both to one
    assert math.isfinite(c0) and math.isfinite(c1)
    lo[2, 0] = -1.0  # one frontier left: the nearer robot takes it, the other waits
    (w0, c0), (w1, c1) = assign_frontiers(lo, [(2, 18), (2, 21)], 0.05, 0.0, 1.0, 0.0, 0.5,
                                          False, 1.0)  # fmt: skip
    assert w0 is None and c0 == math.inf and w1[1] > 21
    lo[2, 39] = -1.0  # none: both exhausted
    assert assign_frontiers(lo, [(2, 18), (2, 21)], 0.05, 0.0, 1.0, 0.0, 0.5, False, 1.0) == [
        (None, None), (None, None)]  # fmt: skip


def test_frontier_assign_team_trial_runs_and_keeps_cells_distinct(world):
    config = te.ExplorationConfig(max_steps=40)
    starts = torch.tensor([[0.425, 0.425], [0.525, 0.425], [0.425, 0.525]])
    for discount in (False, True):
        team = te.TeamConfig(3, "frontier-assign", discount=discount)
        r = run_team_trial(world, starts, config, team, seed=0)
        cells = [te.world_to_cell(t[:, :2], 0.05, (0.0, 0.0)) for t in r.trajectories]
        for step in range(r.rounds + 1):
            assert len({tuple(c[step].tolist()) for c in cells}) == 3
        assert r.coverage[-1] > 3 * r.coverage[0]
    with pytest.raises(te.ConfigurationError, match="discount applies"):
        te.TeamConfig(2, "sequential", discount=True)


# ---------------------------------------------------------------- command line and experiments


def test_the_command_line_runs_a_team(tmp_path):
    import json

    from torch_explore.cli import main

    out = tmp_path / "team"
    argv = ["run", "--map", "maze", "--strategy", "da", "--robots", "3", "--coordination",
            "sequential", "--team-starts", "near", "--max-steps", "15", "--out", str(out),
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["robots"] == 3 and summary["rounds"] == 15 and len(summary["starts"]) == 3
    assert len(summary["coverage"]) == 16 and (out / "trajectory.png").stat().st_size > 0
    rows = (out / "steps.csv").read_text().splitlines()
    assert rows[0].startswith("round,entropy,coverage,overlap,robot0_x") and len(rows) == 17
    bad = ["run", "--robots", "2", "--start", "1", "1", "--out", str(tmp_path / "x")]
    assert main(bad) == 2


def test_a_team_experiment_resumes_and_its_starts_are_seeded(tmp_path):
    from torch_explore.cli import main
    from torch_explore.experiments import read_results
    from torch_explore.simulation.teams import team_starts

    config = tmp_path / "teams.yaml"
    config.write_text("maps: [maze]\nstrategies: [da]\nrobots: [1, 2]\ncoordinations: "
                      "[sequential, independent, frontier-assign]\nstarts: [near]\ntrials: 2\n"
                      "max_steps: 5\nbatch_size: 2\n")  # fmt: skip
    out = tmp_path / "out"
    args = ["experiment", "--config", str(config), "--out", str(out), "--quiet"]
    assert main(args) == 0
    rows = read_results(out)
    names = sorted({r["strategy"] for r in rows})
    assert names == ["da/independent/k1/near", "da/independent/k2/near",
                     "da/sequential/k2/near", "frontier/frontier-assign/k1/near",
                     "frontier/frontier-assign/k2/near"]  # fmt: skip
    assert len(rows) == 10
    assert main(args) == 0 and len(read_results(out)) == 10  # resumed: nothing repeated
    world = te.maze(seed=0)
    a, b = team_starts(world, 4, 3, "near"), team_starts(world, 4, 3, "near")
    assert torch.equal(a, b) and (a - a[0]).norm(dim=1).max() <= 0.5 + 1e-6
    config.write_text("maps: [maze]\nrobots: [2]\ncoordination: [sequential]\n")
    assert main(args) == 2  # "coordination (did you mean coordinations?)"


@pytest.mark.parametrize("strategy", ["svr", "dense", "random", "frontier", "bki-ucb"])
def test_every_strategy_works_for_every_robot(world, strategy):
    config = te.ExplorationConfig(strategy=strategy, samples=10, max_steps=6)
    starts = torch.tensor([[1.025, 0.725], [1.325, 0.725], [0.725, 1.025]])
    r = run_team_trial(world, starts, config, te.TeamConfig(3, "sequential"), seed=2)
    assert r.rounds == 6 and float(r.entropy[-1]) < float(r.entropy[0])
    cells = [te.world_to_cell(t[:, :2], 0.05, (0.0, 0.0)) for t in r.trajectories]
    for step in range(r.rounds + 1):
        assert len({tuple(c[step].tolist()) for c in cells}) == 3


def test_every_shipped_experiment_file_loads():
    """Each YAML of experiments/ loads with its loader (team experiments have ``robots``)."""
    from pathlib import Path

    import yaml

    from torch_explore.experiments import load_experiment_config
    from torch_explore.experiments.teams import load_team_config

    root = Path(__file__).resolve().parents[1] / "experiments"
    for path in sorted(root.glob("*.yaml")):
        team = "robots" in yaml.safe_load(path.read_text())
        config = load_team_config(path) if team else load_experiment_config(path)
        assert config.cases(), path


def test_sequential_teams_with_a_limited_field_of_view(world):
    """Poses (x, y, theta): teammates' predicted scans turn with their headings (the whole-map
    path used to refuse them)."""
    sensor = te.RangeSensor(num_beams=90, fov=math.pi / 2)
    hp = te.load_hyperparameters("experiments/hyperparameters_fov90.json")
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=6, sensor=sensor,
                                  hyperparameters=hp)  # fmt: skip
    starts = torch.stack([world.random_free_positions(2, seed=s) for s in (1, 2)])
    res = run_team_trials([world] * 2, starts, config, te.TeamConfig(2, "sequential"), [0, 1])
    assert all(r.rounds == 6 and r.trajectories[0].shape == (7, 3) for r in res)
    assert all(bool((r.entropy.diff() < 0).any()) for r in res)
