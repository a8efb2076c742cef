"""The team environment (PettingZoo ParallelEnv): the API test, a TeamPlanner policy that
retraces the team driver step for step, rewards, and bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("pettingzoo")
from pettingzoo.test import parallel_api_test

import torch_explore as te
from torch_explore.envs.team import TeamExplorationEnv, TeamPlannerPolicy
from torch_explore.simulation.teams import run_team_trial


def test_the_parallel_api_test_passes():
    env = TeamExplorationEnv("maze", robots=3, max_steps=30)
    parallel_api_test(env, num_cycles=40)


@pytest.mark.parametrize("coordination", ["sequential", "independent"])
def test_a_team_planner_policy_retraces_the_driver(coordination):
    config = te.ExplorationConfig(strategy="gp", samples=10, max_steps=40)
    world = te.maze(seed=0)
    starts = torch.tensor([[0.425, 0.425], [0.525, 0.425], [0.425, 0.525]])
    team = te.TeamConfig(3, coordination)
    want = run_team_trial(world, starts, config, team, seed=5)
    env = TeamExplorationEnv(world, config, 3)
    env.reset(options={"starts": starts.numpy()})
    policy = TeamPlannerPolicy(env, team, seed=5)
    entropy = [env.state.entropy[0].item()]
    while env.agents:
        env.step(policy())
        entropy.append(env.state.entropy[0].item())
    for j in range(3):
        got = torch.tensor(env.trajectories[j])
        assert torch.equal(got, want.trajectories[j][: len(got)].float()), j
    assert len(entropy) == want.rounds + 1 and entropy == want.entropy.tolist()


def test_rewards_shared_and_own():
    starts = np.array([[0.425, 0.425], [2.025, 0.425]])
    shared = TeamExplorationEnv("maze", robots=2, reward="shared")
    own = TeamExplorationEnv("maze", robots=2, reward="own")
    for env in (shared, own):
        env.reset(options={"starts": starts})
    acts = {"robot_0": np.array([0.3, 0.2]), "robot_1": np.array([0.0, 0.3])}
    before = shared.state.entropy[0].item()
    _, rs, *_ = shared.step(acts)
    _, ro, *_ = own.step(acts)
    drop = (before - shared.state.entropy[0].item()) * 0.01
    assert rs["robot_0"] == rs["robot_1"] == pytest.approx(drop)
    assert ro["robot_0"] + ro["robot_1"] == pytest.approx(drop) and ro["robot_0"] > 0
    obs, *_ = shared.step({"robot_0": np.zeros(2), "robot_1": np.zeros(2)})  # both stay
    assert obs["robot_0"]["teammates"].shape == (1, 2)
    assert np.allclose(obs["robot_0"]["teammates"][0], shared.poses[1].numpy())


def test_bad_input_is_refused():
    env = TeamExplorationEnv("maze", robots=2)
    with pytest.raises(te.ConfigurationError, match="reset"):
        env.step({})
    with pytest.raises(te.InvalidValueError, match="one cell"):
        env.reset(options={"starts": [[0.425, 0.425], [0.43, 0.43]]})
    with pytest.raises(te.InvalidShapeError, match="k x 2"):
        env.reset(options={"starts": [[0.425, 0.425]]})
    env.reset(seed=0)
    with pytest.raises(te.InvalidValueError, match="no action for live agent 'robot_1'"):
        env.step({"robot_0": np.zeros(2)})
    with pytest.raises(te.ConfigurationError, match="reward"):
        TeamExplorationEnv("maze", robots=2, reward="mine")
