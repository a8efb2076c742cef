"""The Gymnasium environments: the API contract, the MDP against slow references, the vector
environment against SyncVectorEnv, and the Planner as a policy against run_trial."""

from __future__ import annotations

import copy
import math
import subprocess
import sys

import numpy as np
import pytest
import torch

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import torch_explore as te  # noqa: E402
from torch_explore.envs import (  # noqa: E402
    ENV_IDS,
    ExplorationEnv,
    ExplorationVectorEnv,
    PlannerPolicy,
    evaluate_planner,
)
from torch_explore.exceptions import (  # noqa: E402
    ConfigurationError,
    InvalidShapeError,
    InvalidValueError,
    OutOfMapError,
)

FLOATS = ("entropy", "entropy_drop")  # sums of many float terms: equal to ~1e-12 relative


def assert_same(a, b, key=""):
    """Observations / infos / arrays equal; entropy sums to 1e-6 bits (their float terms are
    summed by vectorised kernels whose lanes depend on the batch size)."""
    if isinstance(a, tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same(x, y, key)
        return
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            assert_same(a[k], b[k], k)
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape, key
    if key.lstrip("_") in FLOATS or key == "reward":
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6 if key != "reward" else 1e-8)
    else:
        np.testing.assert_array_equal(a, b, err_msg=key)


# ---------------------------------------------------------------------- API


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_registered_ids_pass_the_checker(env_id):
    env = gym.make(env_id, max_steps=20)
    assert isinstance(env.unwrapped, ExplorationEnv)
    check_env(env.unwrapped, skip_render_check=False)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert set(info) == {"coverage", "path_length", "backtrack", "entropy", "entropy_drop",
                         "steps", "moved"}  # fmt: skip


def test_floor_plan_id_takes_a_plan_or_a_map():
    env = gym.make("torch_explore/FloorPlan-v0", world="train_5")
    assert env.unwrapped.world.name == "train_5" and env.unwrapped.world.shape == (480, 640)
    world = te.maze(seed=3)
    env = gym.make("torch_explore/FloorPlan-v0", world=world)
    assert env.unwrapped.world is world
    with pytest.raises(te.MapFileError, match="train_9"):
        gym.make("torch_explore/FloorPlan-v0", world="train_9")


def test_make_vec_builds_the_lockstep_vector_env():
    envs = gym.make_vec("torch_explore/Unstructured-v0", num_envs=3)
    assert isinstance(envs, ExplorationVectorEnv) and envs.num_envs == 3
    obs, _ = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


def test_bad_arguments_are_named():
    with pytest.raises(ConfigurationError, match="crop_cells"):
        ExplorationEnv(crop_cells=7)
    with pytest.raises(ConfigurationError, match="max_steps"):
        ExplorationEnv(max_steps=0)
    with pytest.raises(ConfigurationError, match="render_mode"):
        ExplorationEnv(render_mode="human")
    with pytest.raises(ConfigurationError, match="world"):
        ExplorationEnv(world=3)
    with pytest.raises(ConfigurationError, match="environments"):
        ExplorationVectorEnv(num_envs=0)
    env = ExplorationEnv()
    with pytest.raises(ConfigurationError, match="reset"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    with pytest.raises(OutOfMapError):
        env.reset(options={"start": (-1.0, 0.0)})
    with pytest.raises(InvalidShapeError, match="start"):
        env.reset(options={"start": (1.0, 2.0, 3.0)})


def test_a_bad_action_changes_nothing():
    env = ExplorationEnv()
    env.reset(seed=1)
    before = copy.deepcopy(env.episodes.state.__dict__)
    with pytest.raises(InvalidShapeError, match="action"):
        env.step(np.zeros(3))
    with pytest.raises(InvalidValueError, match="finite"):
        env.step(np.array([math.nan, 0.0]))
    for k, v in before.items():
        if isinstance(v, torch.Tensor):
            assert torch.equal(v, env.episodes.state.__dict__[k]), k
    assert int(env.episodes.steps[0]) == 0


def test_importing_without_gymnasium():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import torch_explore\n"
        "try:\n    import torch_explore.envs\nexcept ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert 'pip install "torch-explore[gym]"' in out.stdout


# ---------------------------------------------------------------------- the MDP


def legal_targets(env: ExplorationEnv) -> list[tuple[float, float]]:
    """Slow reference: C_action by the public action_space, then the history's previous pose."""
    eps = env.episodes
    grid = te.OccupancyGrid(env.belief.clone(), env.world.resolution, env.world.origin)
    space = te.action_space(grid, env.pose.clone(), env.config.sensor, env.config.action_radius)
    out = [tuple(p) for p, m in zip(space.positions.tolist(), space.mask.tolist(),
                                    strict=True) if m]  # fmt: skip
    k = int(eps.history.length[0])
    if k >= 2:
        out.append(tuple(eps.history.poses[0, k - 2].tolist()))
    return out


def test_actions_go_to_the_nearest_legal_target():
    env = ExplorationEnv(world=te.unstructured(seed=0))
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    backs = 0
    for _ in range(60):
        legal = legal_targets(env)
        pose = env.pose.double().numpy()
        offset = rng.uniform(-0.8, 0.8, 2)
        if (
            rng.random() < 0.2 and int(env.episodes.history.length[0]) >= 2
        ):  # aim at the previous pose
            offset = np.asarray(legal[-1]) - pose
        want = pose + offset
        dist = [float(np.sum((np.asarray(p, dtype=np.float64) - want) ** 2)) for p in legal]
        best = legal[int(np.argmin(dist))]
        prev = legal[-1] if int(env.episodes.history.length[0]) >= 2 else None
        _, reward, _, _, info = env.step(offset)
        assert tuple(env.pose.tolist()) == best
        assert info["backtrack"] == (prev is not None and best == prev)
        backs += info["backtrack"]
        assert reward == pytest.approx(info["entropy_drop"] * 0.01, abs=1e-12)
    assert backs >= 3


def test_backtracking_walks_the_history_back():
    env = ExplorationEnv()
    env.reset(seed=0)
    visited = [tuple(env.pose.tolist())]
    for off in ([0.3, 0.0], [0.0, 0.3], [0.2, 0.2]):
        env.step(np.asarray(off))
        visited.append(tuple(env.pose.tolist()))
    assert len(set(visited)) == 4
    for k in (2, 1, 0):  # each step back goes one pose further back
        target = np.asarray(visited[k]) - env.pose.double().numpy()
        _, _, _, _, info = env.step(target)
        assert info["backtrack"] and tuple(env.pose.tolist()) == visited[k]
    assert int(env.episodes.history.length[0]) == 1


def test_an_enclosed_robot_terminates():
    occ = torch.ones(30, 30, dtype=torch.bool)
    occ[15, 15] = False
    world = te.GridMap(occ, 0.05, (0.0, 0.0), "cell")
    env = ExplorationEnv(world=world)
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step(np.asarray([0.2, 0.0]))
    assert terminated and not truncated and not info["moved"] and reward == 0.0
    assert tuple(env.pose.tolist()) == pytest.approx((0.775, 0.775))


def test_observation_crop_against_a_loop():
    env = ExplorationEnv(world=te.maze(seed=0), crop_cells=40)
    env.reset(seed=0, options={"start": (0.3, 0.3)})  # near a corner: the crop leaves the map
    for _ in range(3):
        obs, *_ = env.step(np.asarray([0.05, 0.05]))
    h, w = env.world.shape
    row, col = (int(v) for v in te.world_to_cell(env.pose, 0.05, env.world.origin))
    prob = torch.sigmoid(env.belief).numpy()
    want = np.zeros((2, 40, 40), dtype=np.float32)
    for i in range(40):
        for j in range(40):
            r, c = row + i - 20, col + j - 20
            inside = 0 <= r < h and 0 <= c < w
            want[0, i, j] = prob[r, c] if inside else 0.5
            want[1, i, j] = float(inside)
    np.testing.assert_array_equal(obs["belief"], want)
    assert (want[1] == 0).any() and (want[1] == 1).any()
    np.testing.assert_array_equal(obs["pose"], env.pose.numpy())


def test_termination_truncation_and_info():
    cfg = te.ExplorationConfig(entropy_fraction=0.02)
    env = ExplorationEnv(config=cfg)
    _, info0 = env.reset(seed=2)
    assert info0["steps"] == 0 and info0["path_length"] == 0.0
    start = env.pose.double().clone()
    total, steps = 0.0, 0
    while True:
        *_, terminated, truncated, info = env.step(np.asarray([0.45, 0.1]))
        total += info["entropy_drop"]
        steps += 1
        assert not truncated
        if terminated:
            break
    st = env.episodes.state
    assert info["entropy"] <= float(st.thresholds[0])
    assert info0["entropy"] - info["entropy"] == pytest.approx(total, abs=1e-6)
    exact = float(te.binary_entropy(env.belief.double()).sum())  # a recount
    assert info["entropy"] == pytest.approx(exact, rel=1e-8)  # the per-cell terms are float32
    assert info["steps"] == steps and info["path_length"] >= float((env.pose - start).norm()) - 1e-6
    env = ExplorationEnv(max_steps=4)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[3] for _ in range(4)]
    assert flags == [False, False, False, True]


def test_seeded_resets_reproduce_episodes():
    def episode(seed):
        env = ExplorationEnv(world=te.unstructured(seed=0))
        obs, _ = env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [obs]
        for _ in range(15):
            out.append(env.step(env.action_space.sample()))
        return out

    a, b, c = episode(4), episode(4), episode(5)
    assert repr(a) == repr(b)
    assert repr(a) != repr(c)


def test_render_draws_the_belief_and_the_robot():
    env = ExplorationEnv(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.asarray([0.3, 0.0]))
    frame = env.render()
    h, w = env.world.shape
    scale = 480 // max(h, w)
    assert frame.dtype == np.uint8 and frame.shape == (h * scale, w * scale, 3)
    # the robot: a red disc of 0.1 m (at least 4 pixels) radius around its pose
    red = (frame == (220, 30, 30)).all(axis=-1)
    radius = max(4.0, 0.1 * scale / env.world.resolution)
    # (the heading tick, drawn over it, takes part of the disc)
    assert 0.5 * math.pi * radius**2 < int(red.sum()) < math.pi * radius**2 + 2 * math.pi * radius
    x, y = env.unwrapped.episodes.state.pose[0, :2].double().tolist()
    rows, cols = red.nonzero()
    ox, oy = env.world.origin
    px = scale / env.world.resolution
    assert (
        abs(cols.mean() - (x - ox) * px) < 2.5
        and abs(rows.mean() - (h * scale - (y - oy) * px)) < 2.5
    )
    # the path from the start: blue pixels
    assert ((frame == (40, 90, 220)).all(axis=-1)).sum() > 0
    assert ExplorationEnv().render() is None


def test_render_draws_the_heading():
    """The robot's heading tick points along its last move (the environment's robot moves by
    offsets and has no heading of its own); none before the first move."""
    env = ExplorationEnv(render_mode="rgb_array")
    env.reset(seed=0)
    assert not (env.render() == (60, 0, 0)).all(axis=-1).any()
    before = env.unwrapped.episodes.state.pose[0, :2].double()
    env.step(np.asarray([0.3, 0.2]))
    frame = env.render()
    x, y = env.unwrapped.episodes.state.pose[0, :2].double().tolist()
    theta = math.atan2(y - float(before[1]), x - float(before[0]))
    rows, cols = (frame == (60, 0, 0)).all(axis=-1).nonzero()
    assert rows.size > 0
    ox, oy = env.world.origin
    px = frame.shape[0] / env.world.shape[0] / env.world.resolution
    dx, dy = cols.mean() - (x - ox) * px, (frame.shape[0] - (y - oy) * px) - rows.mean()
    assert math.cos(math.atan2(dy, dx) - theta) > 0.9


# ---------------------------------------------------------------------- the vector env


def test_vector_env_equals_sync_vector_env_with_autoresets():
    n = 5
    kwargs = {"world": te.maze(seed=0), "max_steps": 12}
    vec = ExplorationVectorEnv(n, **kwargs)
    sync = gym.vector.SyncVectorEnv([lambda: ExplorationEnv(**kwargs) for _ in range(n)])
    assert_same(vec.reset(seed=7), sync.reset(seed=7))
    rng = np.random.default_rng(0)
    resets = 0
    for t in range(40):
        a = rng.uniform(-0.6, 0.6, (n, 2)).astype(np.float32)
        resets += int(vec.pending_reset.sum())
        got, want = vec.step(a), sync.step(a)
        for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"), got, want,
                              strict=True):  # fmt: skip
            assert_same(x, y, name if name != "obs" else "")
        if t == 20:  # a partial reset, as Gymnasium's reset_mask
            mask = np.array([True, False, True, False, False])
            assert_same(vec.reset(options={"reset_mask": mask}),
                        sync.reset(options={"reset_mask": mask}))  # fmt: skip
    assert resets >= n


def test_vector_env_seeds_and_starts():
    vec = ExplorationVectorEnv(4)
    obs, _ = vec.reset(seed=[3, 1, 4, 1])
    np.testing.assert_array_equal(obs["pose"][1], obs["pose"][3])
    obs, _ = vec.reset(options={"start": (5.025, 3.225)})
    assert (obs["pose"] == np.float32([5.025, 3.225])).all()
    with pytest.raises(InvalidValueError, match="seed"):
        vec.reset(seed=[1, 2])
    with pytest.raises(InvalidValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.zeros(4, dtype=bool)})


# ---------------------------------------------------------------------- the Planner as policy


@pytest.mark.parametrize(("strategy", "max_steps"), [("da", 120), ("gp", 1000), ("svr", 120)])
def test_planner_policy_retraces_run_trial(strategy, max_steps):
    world = te.maze(seed=0)
    cfg = te.ExplorationConfig(strategy=strategy, max_steps=max_steps)
    env = gym.make("torch_explore/Maze-v0", config=cfg)
    (ep,) = evaluate_planner(env, cfg, seeds=[11])
    start = torch.tensor(ep.trajectory[0])
    trial = te.run_trial(world, start, cfg, seed=11)
    assert [s.action for s in trial.steps] == list(ep.trajectory[1:])
    assert ep.length == len(trial.steps)
    assert ep.termination == trial.termination == ("entropy" if max_steps == 1000 else "max_steps")
    assert ep.entropy == pytest.approx(trial.final_entropy, abs=1e-6)
    assert ep.path_length == pytest.approx(trial.path_length, abs=1e-9)
    assert ep.coverage == pytest.approx(trial.final_coverage, abs=1e-12)
    drop = trial.initial_entropy - trial.final_entropy
    assert ep.episode_return == pytest.approx(0.01 * drop, abs=1e-6)
    assert len(ep.rewards) == ep.length and ep.discounted_return(1.0) == ep.episode_return
    assert ep.discounted_return(0.5) == pytest.approx(
        sum(r * 0.5**t for t, r in enumerate(ep.rewards))
    )


def test_planner_policy_flags_and_backtracks_like_run_trial():
    world = te.maze(seed=0)
    cfg = te.ExplorationConfig(strategy="da", info_threshold=15.0, max_steps=80)
    env = ExplorationEnv(world, cfg)
    env.reset(seed=3)
    start = env.pose.clone()
    policy = PlannerPolicy(cfg, seed=3)
    flags = []
    for _ in range(80):
        action = policy(env)
        if policy.exhausted[0]:
            break
        flags.append(env.step(action)[4]["backtrack"])
    trial = te.run_trial(world, start, cfg, seed=3)
    assert flags == [s.backtrack for s in trial.steps]
    assert sum(flags) >= 10 and policy.exhausted[0] and trial.termination == "exhausted"


def test_evaluate_planner_in_lockstep_equals_one_by_one():
    cfg = te.ExplorationConfig(strategy="gp", max_steps=25)
    single = evaluate_planner(ExplorationEnv(config=cfg), cfg, seeds=[0, 1, 2])
    batched = evaluate_planner(ExplorationVectorEnv(3, config=cfg), cfg, seeds=[0, 1, 2])
    for a, b in zip(single, batched, strict=True):
        assert a.trajectory == b.trajectory and a.length == b.length == 25
        assert a.termination == b.termination == "max_steps"
        assert a.episode_return == pytest.approx(b.episode_return, abs=1e-8)
    with pytest.raises(InvalidValueError, match="seeds"):
        evaluate_planner(ExplorationVectorEnv(2, config=cfg), cfg, seeds=[0, 1, 2])


def test_policy_restarts_its_history_on_autoreset():
    cfg = te.ExplorationConfig(strategy="da", max_steps=6)
    vec = ExplorationVectorEnv(2, config=cfg)
    vec.reset(seed=0)
    policy = PlannerPolicy(cfg, seed=[5, 6])
    for _ in range(7):  # the 7th step autoresets both
        vec.step(policy(vec))
    policy(vec)
    assert policy.planner.decisions.tolist() == [1, 1]
    with pytest.raises(ConfigurationError, match="sensor"):
        PlannerPolicy(te.ExplorationConfig(sensor=te.RangeSensor(max_range=2.0)))(vec)
    narrow = te.RangeSensor(num_beams=90, fov=1.5)
    with pytest.raises(ConfigurationError, match="headings=1"):
        PlannerPolicy(te.ExplorationConfig(sensor=narrow))(ExplorationVectorEnv(
            2, config=te.ExplorationConfig(sensor=narrow)))  # fmt: skip
