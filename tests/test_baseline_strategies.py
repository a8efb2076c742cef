"""The field's baselines as strategies: random, GP-UCB, BKI and BKI-UCB, against direct formulas
and slow references; batched equals stacked."""

from __future__ import annotations

import math

import pytest
import torch

import torch_explore as te
from torch_explore.models import BKISurrogate, GPSurrogate, sparse_kernel
from torch_explore.strategies.acquisition import ucb_rounds


def ref_sparse(d: float, ls: float) -> float:
    r = d / ls
    if r >= 1.0:
        return 0.0
    return (2 + math.cos(2 * math.pi * r)) / 3 * (1 - r) + math.sin(2 * math.pi * r) / (2 * math.pi)


def test_sparse_kernel_equals_the_formula():
    g = torch.Generator().manual_seed(0)
    X = torch.rand(7, 2, generator=g, dtype=torch.float64)
    Y = torch.rand(9, 2, generator=g, dtype=torch.float64)
    k = sparse_kernel(X, Y, 0.6)
    for i in range(7):
        for j in range(9):
            assert float(k[i, j]) == pytest.approx(ref_sparse(float((X[i] - Y[j]).norm()), 0.6))
    assert bool((torch.linalg.eigvalsh(sparse_kernel(X, X, 0.6)) > -1e-10).all())  # PSD


def test_bki_equals_the_formula_and_batches():
    g = torch.Generator().manual_seed(1)
    X = torch.rand(3, 8, 2, generator=g, dtype=torch.float64)
    y = 40 * torch.rand(3, 8, generator=g, dtype=torch.float64)
    Xs = torch.rand(3, 11, 2, generator=g, dtype=torch.float64) * 2 - 0.5
    mask = torch.ones(3, 8, dtype=torch.bool)
    mask[2, 5:] = False
    mean, var = BKISurrogate(0.4, 9.0, prior_weight=0.01).fit(X, y, mask).predict(Xs)
    for b in range(3):
        for j in range(11):
            ks = [ref_sparse(float((X[b, i] - Xs[b, j]).norm()), 0.4) for i in range(8)
                  if mask[b, i]]  # fmt: skip
            ys = [float(y[b, i]) for i in range(8) if mask[b, i]]
            kappa = 0.01 + sum(ks)
            assert float(mean[b, j]) == pytest.approx(
                sum(k * v for k, v in zip(ks, ys, strict=True)) / kappa
            )
            assert float(var[b, j]) == pytest.approx(9.0 / kappa)
    one, _ = BKISurrogate(0.4, 9.0, 0.01).fit(X[2, :5], y[2, :5]).predict(Xs[2])
    torch.testing.assert_close(one, mean[2])
    with pytest.raises(te.ConfigurationError):
        BKISurrogate(0.0, 1.0)
    with pytest.raises(te.InvalidValueError, match="fit before"):
        BKISurrogate(0.4, 1.0).predict(Xs)


@pytest.fixture(scope="module")
def problems():
    """Decision problems of 3 robots on the maze after a few GP steps, and the planner."""
    world = te.maze(seed=0)
    sensor = te.RangeSensor()
    poses = world.random_free_positions(3, seed=7)
    occ = world.occupied.expand(3, -1, -1)
    ranges = te.cast_rays(occ, poses.unsqueeze(1), sensor, 0.05)[:, 0]
    belief = te.OccupancyGrid.unknown((3, *world.shape), 0.05).integrate_scan(poses, ranges, sensor)
    planner = te.Planner(te.ExplorationConfig(strategy="da", samples=10), (3,), seed=3)
    d = planner.decide(belief, poses)
    problem = te.DecisionProblem(
        belief, poses, d.space, d.sample, d.sample_mi, sensor, "deterministic",
        te.default_hyperparameters(), 1.0, (11, 12, 13),
    )  # fmt: skip
    return problem


def ref_ucb(problem, make, rounds, beta, b):
    """One robot, plain loops: the evaluated indices and their MI."""
    space = problem.space
    valid = [j for j in range(space.mask.shape[1]) if space.mask[b, j]]
    idx = [int(problem.sample.index[b, i]) for i in range(problem.sample.mask.shape[1])
           if problem.sample.mask[b, i]]  # fmt: skip
    mi = [float(problem.sample_mi[b, i]) for i in range(len(idx))]
    pos = space.positions[b].double()
    for _ in range(rounds):
        open_ = [j for j in valid if j not in idx]
        if not open_:
            break
        model = make().fit(pos[idx], torch.tensor(mi, dtype=torch.float64))
        mean, var = model.predict(pos[open_])
        ucb = mean.clamp_min(0) + beta * var.clamp_min(0).sqrt()
        j = open_[int(ucb.argmax())]
        one = te.OccupancyGrid(problem.belief.logodds[b], 0.05)
        mi.append(float(te.predict_information(one, pos[j].view(1, 2).float(), problem.sensor)[0]))
        idx.append(j)
    return idx, mi


@pytest.mark.parametrize("kind", ["gp", "bki"])
def test_ucb_rounds_equal_the_reference(problems, kind):
    hp = problems.hyperparameters
    make = (lambda: GPSurrogate(hp.gp)) if kind == "gp" else (
        lambda: BKISurrogate(hp.bki_lengthscale, hp.bki_variance))  # fmt: skip
    got = ucb_rounds(problems, make, rounds=6, beta=1.0)
    n = problems.sample.mask.shape[1]
    assert got.values.shape == (3, n + 6) and got.index.shape == (3, n + 6)
    for b in range(3):
        idx, mi = ref_ucb(problems, make, 6, 1.0, b)
        ok = torch.isfinite(got.values[b])
        assert got.index[b][ok].tolist() == idx
        torch.testing.assert_close(got.values[b][ok].double(), torch.tensor(mi).double(),
                                   rtol=1e-5, atol=1e-4)  # fmt: skip
        # positions are the evaluated actions'
        assert torch.equal(got.positions[b][ok], problems.space.positions[b][idx])
    # the strategies use the same rounds
    cls = te.strategies.GPUCBStrategy if kind == "gp" else te.strategies.BKIUCBStrategy
    mine = cls(rounds=6)(problems)
    assert torch.equal(mine.index, got.index)


def test_bki_strategy_is_the_bki_mean_with_samples_kept(problems):
    hp = problems.hyperparameters
    got = te.make_strategy("bki")(problems)
    s = problems.sample
    mean, _ = BKISurrogate(hp.bki_lengthscale, hp.bki_variance).fit(
        s.positions.double(), problems.sample_mi.double(), s.mask).predict(
        problems.space.positions.double())  # fmt: skip
    want = mean.float().scatter(
        1, s.index, torch.where(s.mask, problems.sample_mi, torch.gather(mean.float(), 1, s.index))
    )
    want = torch.where(problems.space.mask, want, -math.inf)
    torch.testing.assert_close(got.values, want)


def test_random_strategy_draws_uniformly_and_reproducibly(problems):
    strat = te.make_strategy("random")
    a = strat(problems)
    assert a.values.shape == (3, 1) and torch.equal(a.index, strat(problems).index)
    counts = problems.space.mask.sum(1)
    assert bool((a.index[:, 0] < counts).all())
    # its values are the drawn actions' MI
    pos = torch.gather(problems.space.positions, 1, a.index.unsqueeze(-1).expand(-1, -1, 2))
    torch.testing.assert_close(a.values, problems.information(pos))
    # uniform over the actions: over many seeds every action is drawn about equally often
    from torch_explore.strategies.random import draw_uniform

    k = 37
    idx = draw_uniform(tuple(range(5000)), torch.full((5000,), k))
    hits = torch.bincount(idx, minlength=k).double()
    assert hits.numel() == k
    expect = 5000 / k
    chi2 = float(((hits - expect) ** 2 / expect).sum())
    assert chi2 < hits.numel() + 5 * math.sqrt(2 * hits.numel())  # mean k, sd sqrt(2k)


@pytest.mark.parametrize("strategy", ["random", "gp-ucb", "bki", "bki-ucb"])
def test_baselines_explore_and_batch(strategy):
    world = te.unstructured(seed=0)
    starts = world.random_free_positions(2, seed=3)
    config = te.ExplorationConfig(strategy=strategy, samples=10, max_steps=12)
    batch = te.run_trials([world] * 2, starts, config, [5, 6])
    for i, res in enumerate(batch):
        alone = te.run_trial(world, starts[i], config, seed=5 + i)
        assert [s.action for s in alone.steps] == [s.action for s in res.steps]
        assert res.final_entropy < res.initial_entropy - 300


@pytest.mark.parametrize("name", sorted(te.models.SURROGATES))
def test_every_surrogate_is_built_and_asked_alike(name):
    """``from_hyperparameters`` and ``predict(Xs, variance=...)`` for every surrogate; the SVR
    says it has no variance."""
    hp = te.default_hyperparameters()
    g = torch.Generator().manual_seed(3)
    X = torch.rand(2, 6, 2, generator=g, dtype=torch.float64)
    y = 30 * torch.rand(2, 6, generator=g, dtype=torch.float64)
    Xs = torch.rand(2, 9, 2, generator=g, dtype=torch.float64)
    s = te.models.make_surrogate(name, hp).fit(X, y)
    assert isinstance(s, te.models.Surrogate)
    mean, none = s.predict(Xs, variance=False)
    assert mean.shape == (2, 9) and none is None
    if s.has_variance:
        m2, var = s.predict(Xs, variance=True)
        assert torch.equal(m2, mean) and var.shape == (2, 9) and bool((var >= 0).all())
    else:
        with pytest.raises(te.InvalidValueError, match="no predictive variance"):
            s.predict(Xs, variance=True)
    with pytest.raises(te.ConfigurationError, match="surrogate must be one of"):
        te.models.make_surrogate("kriging", hp)


def test_acquisitions_compose_with_any_surrogate(problems):
    """``gp-ucb`` is UCB over the GP and ``bki-ucb`` UCB over BKI: one composition, the same
    values; a new pair needs no class; UCB refuses a surrogate without a variance."""
    from torch_explore.strategies import PosteriorMean, SurrogateStrategy, UpperConfidenceBound

    for name, surrogate, acquisition in (
        ("gp", "gp", PosteriorMean()), ("svr", "svr", PosteriorMean()),
        ("bki", "bki", PosteriorMean()), ("gp-ucb", "gp", UpperConfidenceBound(1.0, 4)),
        ("bki-ucb", "bki", UpperConfidenceBound(1.0, 4)),
    ):  # fmt: skip
        composed = SurrogateStrategy(surrogate, acquisition)
        assert composed.name == name
        named = te.make_strategy(name)
        if acquisition.name == "ucb":
            named = type(named)(rounds=4)
        a, b = composed(problems), named(problems)
        assert torch.equal(a.values, b.values) and torch.equal(a.positions, b.positions)
    ucb_beta = SurrogateStrategy("gp", UpperConfidenceBound(beta=3.0, rounds=4))(problems)
    assert ucb_beta.values.shape == (3, problems.sample.mask.shape[1] + 4)
    with pytest.raises(te.ConfigurationError, match="needs a predictive variance"):
        SurrogateStrategy("svr", UpperConfidenceBound())
    with pytest.raises(te.ConfigurationError, match="rounds"):
        UpperConfidenceBound(rounds=-1)
