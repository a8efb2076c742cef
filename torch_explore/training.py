"""The trainer: collect representative data, fit the surrogates' hyperparameters, save/load.

Models don't fit themselves: the optimisation loop, its stopping rule and what is saved live
here.

1. :func:`collect_training_data` runs short random-walk explorations on training maps (both
   kinds, generator seeds disjoint from the experiments': :data:`TRAINING_MAP_SEED_OFFSET`),
   and at every state records the Sobol-sampled actions with their MI and the dense oracle
   (MI of every action).
2. :func:`fit_gp` maximises the exact marginal likelihood of the Sobol samples with GPyTorch
   (``ExactMarginalLogLikelihood``), one set of hyperparameters shared by all training states
   (a batch of data sets), Adam with a stopping rule. The GP's prior mean is zero by default,
   as eq. (4) of the paper; ``prior_mean="constant"`` fits a constant mean as well.
3. :func:`fit_hyperparameters` does that for each ``nu`` in (0.5, 1.5, 2.5), picks the one with
   the smallest held-out RMSE of the GP's prediction of the dense oracle from the samples, and
   chooses the SVR's ``C`` and ``epsilon`` on a grid by the same criterion (training states
   choose, held-out states report).
4. :func:`save_hyperparameters` / :func:`load_hyperparameters` write and read a versioned JSON
   file. The package ships one made by the trainer (:func:`default_hyperparameters`).

File versions: version 2 records the GP's ``prior_mean``; a version-1 file (written before
the prior mean could be zero) still loads, with the constant mean it holds, and a
:class:`LegacyHyperparameterWarning` naming the file says so once per file.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import gpytorch
import torch

from torch_explore.decision import action_space, dense_information, sample_actions
from torch_explore.exceptions import FitConvergenceWarning, InvalidValueError
from torch_explore.models.base import PRIOR_MEANS, MaternHyperparameters
from torch_explore.models.bki import BKISurrogate
from torch_explore.models.gp import GPSurrogate, MaternExactGP, make_likelihood
from torch_explore.models.hyperparameters import Hyperparameters
from torch_explore.models.kernels import NU_VALUES
from torch_explore.models.svr import SVRSurrogate
from torch_explore.sensing.casting import cast_rays
from torch_explore.sensing.model import RangeSensor
from torch_explore.world.maps import BUILTIN_MAPS

__all__ = [
    "TRAINING_MAP_SEED_OFFSET",
    "FitResult",
    "TrainingData",
    "collect_training_data",
    "fit_gp",
    "fit_hyperparameters",
    "surrogate_rmse",
]

#: Training maps use generator seeds from here on; experiments use seeds below it.
TRAINING_MAP_SEED_OFFSET = 10_000
#: Adam steps a marginal-likelihood fit may take at most (a safeguard; the stopping rule ends
#: the fits on the packaged training data after 500-2000).
MAX_ITERATIONS = 3000


@dataclass(frozen=True, eq=False)
class TrainingData:
    """Sobol samples and dense oracle MI at a set of exploration states.

    Attributes:
        X: `S x n x 2` Sobol-sampled action positions (metres; `S x n x 3` poses over headings).
        y: `S x n` their MI (bits).
        mask: `S x n` bool, valid samples.
        X_dense: `S x A x 2` every action of each state's action space.
        y_dense: `S x A` the dense oracle MI.
        mask_dense: `S x A` bool, valid actions.
        maps: the map of each state (``"maze:10003"``).
    """

    X: torch.Tensor
    y: torch.Tensor
    mask: torch.Tensor
    X_dense: torch.Tensor
    y_dense: torch.Tensor
    mask_dense: torch.Tensor
    maps: tuple[str, ...]

    @property
    def num_states(self) -> int:
        """``S``."""
        return int(self.y.shape[0])

    def subset(self, index: torch.Tensor) -> TrainingData:
        """The states at ``index``."""
        return TrainingData(
            self.X[index], self.y[index], self.mask[index], self.X_dense[index],
            self.y_dense[index], self.mask_dense[index],
            tuple(self.maps[int(i)] for i in index),
        )  # fmt: skip


@dataclass(frozen=True)
class FitResult:
    """The trainer's result.

    Attributes:
        hyperparameters: the chosen :class:`Hyperparameters`.
        loss_history: ``nu -> per-iteration negative marginal log likelihood per sample``.
        heldout_rmse: ``nu -> held-out RMSE (bits) of the GP's dense prediction``.
        svr_heldout_rmse: held-out RMSE of the SVR with the chosen C and epsilon.
        svr_grid_rmse: ``"C,epsilon" -> RMSE on the training states`` of every grid point.
        runtime_s: wall time of the fit in seconds (collection excluded).
        num_train_states: states used to fit.
        num_heldout_states: states used to choose and report.
        converged: ``nu -> True`` when the fit stopped by its rule, False when it ran out of
            iterations.
        bki_grid_rmse: ``"lengthscale" -> RMSE on the training states`` of the BKI estimate.
        bki_heldout_rmse: held-out RMSE of the BKI estimate with the chosen length.
    """

    hyperparameters: Hyperparameters
    loss_history: dict[float, tuple[float, ...]]
    heldout_rmse: dict[float, float]
    svr_heldout_rmse: float
    svr_grid_rmse: dict[str, float]
    runtime_s: float
    num_train_states: int
    num_heldout_states: int
    converged: dict[float, bool] = field(default_factory=dict)
    bki_grid_rmse: dict[str, float] = field(default_factory=dict)
    bki_heldout_rmse: float = math.nan

    def fit_record(self, command: str = "") -> dict:
        """The fit's diagnostics as :func:`~torch_explore.models.save_hyperparameters`
        records them (``command``: what produced it, for provenance)."""
        return {
            "command": command,
            "heldout_rmse_bits": {f"{k:g}": v for k, v in self.heldout_rmse.items()},
            "svr_heldout_rmse_bits": self.svr_heldout_rmse,
            "svr_grid_rmse_bits": self.svr_grid_rmse,
            "iterations": {f"{k:g}": len(v) for k, v in self.loss_history.items()},
            "final_loss": {f"{k:g}": v[-1] for k, v in self.loss_history.items() if v},
            "converged": {f"{k:g}": v for k, v in self.converged.items()},
            "bki_grid_rmse_bits": self.bki_grid_rmse,
            "bki_heldout_rmse_bits": self.bki_heldout_rmse,
            "runtime_s": self.runtime_s,
            "train_states": self.num_train_states,
            "heldout_states": self.num_heldout_states,
        }


# ---------------------------------------------------------------------- data


def collect_training_data(
    maps: Sequence[str] = ("maze", "unstructured"),
    states: int = 120,
    seed: int = 0,
    samples: int = 20,
    steps_per_episode: int = 15,
    sensor: RangeSensor | None = None,
    radius: float = 0.5,
    progress: Callable[[int], None] | None = None,
    headings: int = 1,
) -> TrainingData:
    """Record Sobol samples and the dense oracle along short random-walk explorations.

    Episodes cycle over ``maps``; episode ``e`` uses generator seed
    ``TRAINING_MAP_SEED_OFFSET + seed * 1000 + e`` (disjoint from the experiments' seeds), a
    seeded random free start, and moves to a uniformly random action at every step. States
    whose action space is empty end their episode.

    Args:
        maps: built-in map names.
        states: number of states to record.
        seed: the collection seed.
        samples: Sobol samples per state.
        steps_per_episode: states recorded per episode at most.
        sensor: the sensor (default :class:`RangeSensor`).
        radius: the action radius in metres.
        progress: called with 1 after each recorded state (a progress bar's ``update``).
        headings: headings per cell (> 1: states, samples and actions are poses
            ``(x, y, theta)``, the walk starts at heading 0, for a sensor with a limited field
            of view; :func:`~torch_explore.action_space`).

    Returns:
        The :class:`TrainingData` (float64; ``X`` and ``X_dense`` `... x 3` over headings).
    """
    for name in maps:
        if name not in BUILTIN_MAPS:
            raise InvalidValueError(
                f"maps must be built-in map names {sorted(BUILTIN_MAPS)}, got {name!r}"
            )
    sensor = sensor or RangeSensor()
    gen = torch.Generator().manual_seed(seed)
    rec: list[tuple] = []
    episode = 0
    while len(rec) < states:
        name = maps[episode % len(maps)]
        map_seed = TRAINING_MAP_SEED_OFFSET + seed * 1000 + episode
        world = BUILTIN_MAPS[name](seed=map_seed)
        pos = world.random_free_position(gen, dtype=torch.float64)
        if headings > 1:
            pos = torch.cat((pos, pos.new_zeros(1)))
        grid = world.unknown_grid(torch.float64)
        for _ in range(steps_per_episode):
            ranges = cast_rays(world.occupied, pos.view(1, -1), sensor, world.resolution)[0]
            grid = grid.integrate_scan(pos, ranges, sensor)
            space = action_space(grid, pos, sensor, radius, headings=headings)
            if bool(space.empty):
                break
            sample = sample_actions(
                space, samples, seed=int(torch.randint(2**31, (1,), generator=gen))
            )
            dense = dense_information(grid, space, sensor)
            rec.append((sample.positions, dense[sample.index], sample.mask, space.positions,
                        dense, space.mask, f"{name}:{map_seed}"))  # fmt: skip
            if progress is not None:
                progress(1)
            if len(rec) >= states:
                break
            valid = torch.nonzero(space.mask).squeeze(-1)
            pos = space.positions[valid[torch.randint(valid.numel(), (1,), generator=gen)]][0]
        episode += 1
    a = max(r[3].shape[0] for r in rec)

    def pad(t: torch.Tensor, fill: float | bool) -> torch.Tensor:
        extra = a - t.shape[0]
        return torch.cat((t, t.new_full((extra, *t.shape[1:]), fill))) if extra else t

    return TrainingData(
        X=torch.stack([r[0] for r in rec]),
        y=torch.stack([torch.where(r[2], r[1], 0.0) for r in rec]),
        mask=torch.stack([r[2] for r in rec]),
        X_dense=torch.stack([pad(r[3], 0.0) for r in rec]),
        y_dense=torch.stack([pad(r[4], 0.0) for r in rec]),
        mask_dense=torch.stack([pad(r[5], False) for r in rec]),
        maps=tuple(r[6] for r in rec),
    )


# ---------------------------------------------------------------------- fitting


def fit_gp(
    X: torch.Tensor,
    y: torch.Tensor,
    nu: float,
    max_iterations: int = MAX_ITERATIONS,
    lr: float = 0.05,
    rel_tol: float = 1e-5,
    patience: int = 10,
    init: MaternHyperparameters | None = None,
    prior_mean: str = "zero",
) -> tuple[MaternHyperparameters, tuple[float, ...]]:
    """Maximise the exact marginal likelihood of a batch of data sets, hyperparameters shared.

    Adam on GPyTorch's raw (softplus-constrained) parameters; it stops when the loss has not
    improved by more than ``rel_tol`` (relative) for ``patience`` iterations, or after
    ``max_iterations``.

    Args:
        X: `S x n x 2` inputs (all samples valid), or `S x n x 3` poses: the heading's length
            scale is fitted too (:class:`~torch_explore.models.gp.MaternExactGP` with
            ``heading=True``).
        y: `S x n` targets.
        nu: the Matérn smoothness (fixed).
        max_iterations: most Adam steps (a safeguard: the zero-mean fits on the packaged
            training data stop by the rule after about 500; at the former 300 they stopped
            unconverged).
        lr: Adam's learning rate.
        rel_tol: the stopping rule's relative improvement.
        patience: the stopping rule's window.
        init: initial hyperparameters (default: data-driven; their ``prior_mean`` must be
            ``prior_mean``).
        prior_mean: ``"zero"`` (eq. 4, default) or ``"constant"`` (the constant is fitted too).

    Returns:
        ``(hyperparameters, loss history)``; the loss is the negative log marginal likelihood
        per sample.
    """
    if prior_mean not in PRIOR_MEANS:
        raise InvalidValueError(f"prior_mean must be one of {PRIOR_MEANS}, got {prior_mean!r}")
    X = X.to(torch.float64)
    y = y.to(torch.float64)
    constant = prior_mean == "constant"
    # the kernel's initial variance: of the targets about the mean the model will have
    second = y.var() if constant else y.pow(2).mean()
    var = float(second) if y.numel() > 1 else 1.0
    var = var if var > 0 else 1.0
    init = init or MaternHyperparameters(
        nu=nu, lengthscale=0.2, outputscale=var, noise=max(var / 100.0, 1e-6),
        mean=float(y.mean()) if constant else 0.0, prior_mean=prior_mean,
    )  # fmt: skip
    heading = X.shape[-1] == 3
    if heading and init.heading_lengthscale is None:  # a turn of 60 degrees to start
        init = dataclasses.replace(init, heading_lengthscale=1.0)
    lik = make_likelihood()
    model = MaternExactGP(X, y, lik, nu, prior_mean=prior_mean,
                          heading=heading).to(torch.float64)  # fmt: skip
    model.set_hyperparameters(init)
    model.train()
    lik.train()
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    history: list[float] = []
    best, stale = math.inf, 0
    with gpytorch.settings.max_cholesky_size(10_000):
        for _ in range(max_iterations):
            opt.zero_grad()
            loss = -mll(model(X), y).mean()
            loss.backward()
            opt.step()
            value = float(loss.detach())
            history.append(value)
            if not math.isfinite(best) or value < best - rel_tol * abs(best):
                best, stale = value, 0
            else:
                stale += 1
                if stale >= patience:
                    break
    return model.hyperparameters(), tuple(history)


def surrogate_rmse(surrogate, data: TrainingData) -> float:
    """RMSE (bits) of a surrogate's prediction of the dense oracle from the samples."""
    mean, _ = surrogate.fit(data.X, data.y, data.mask).predict(data.X_dense)
    err = (mean - data.y_dense)[data.mask_dense]
    return float(err.pow(2).mean().sqrt())


def fit_hyperparameters(
    data: TrainingData,
    heldout_fraction: float = 0.25,
    seed: int = 0,
    nus: Sequence[float] = NU_VALUES,
    svr_C: Sequence[float] = (0.1, 1.0, 10.0, 100.0, 1000.0),
    svr_epsilon: Sequence[float] = (0.01, 0.1, 0.5, 2.0),
    bki_lengthscale: Sequence[float] = (0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5),
    bki_heading_lengthscale: Sequence[float] = (0.5, 1.0, 1.5, 2.0),
    progress: Callable[[int], None] | None = None,
    prior_mean: str = "zero",
    stage: Callable[[str], None] | None = None,
    **fit_kwargs,
) -> FitResult:
    """Fit the GP per ``nu``, choose ``nu`` on held-out states, then the SVR's C and epsilon and
    the BKI kernel's length (grids scored on the training states).

    Args:
        data: the :class:`TrainingData`.
        heldout_fraction: share of states held out for choosing ``nu`` and reporting.
        seed: the split's seed.
        nus: the smoothness values to try.
        svr_C: the SVR ``C`` grid (bits).
        svr_epsilon: the SVR ``epsilon`` grid (bits).
        bki_lengthscale: the BKI sparse kernel's length grid (metres).
        bki_heading_lengthscale: its heading length grid on the chord (data over poses only;
            the chord is at most 2).
        progress: called with 1 after each of the ``len(nus) + 2`` stages (a progress bar's
            ``update``): one GP fit per ``nu``, the SVR grid, the BKI grid.
        prior_mean: the GP's prior mean, ``"zero"`` (eq. 4, default) or ``"constant"``.
        stage: called with each stage's name as it starts (a progress bar's description).
        fit_kwargs: passed to :func:`fit_gp`.

    Returns:
        The :class:`FitResult`.
    """
    if data.num_states < 4:
        raise InvalidValueError(f"need at least 4 states to fit, got {data.num_states}")
    t0 = time.perf_counter()
    perm = torch.randperm(data.num_states, generator=torch.Generator().manual_seed(seed))
    n_held = max(1, round(heldout_fraction * data.num_states))
    held, train = data.subset(perm[:n_held]), data.subset(perm[n_held:])
    full = train.mask.all(dim=1)  # the marginal likelihood uses states with a full sample set
    Xf, yf = train.X[full], train.y[full]
    fits: dict[float, MaternHyperparameters] = {}
    history: dict[float, tuple[float, ...]] = {}
    rmse: dict[float, float] = {}
    converged: dict[float, bool] = {}
    budget = fit_kwargs.get("max_iterations", MAX_ITERATIONS)

    def starting(name: str) -> None:
        if stage is not None:
            stage(name)

    for nu in nus:
        starting(f"GP nu={nu:g}: marginal likelihood on {Xf.shape[0]} states")
        hp, hist = fit_gp(Xf, yf, nu, prior_mean=prior_mean, **fit_kwargs)
        fits[nu], history[nu] = hp, hist
        converged[nu] = len(hist) < budget
        rmse[nu] = surrogate_rmse(GPSurrogate(hp), held)
        if progress is not None:
            progress(1)
    best_nu = min(rmse, key=lambda v: rmse[v])
    gp_hp = fits[best_nu]
    grid: dict[str, float] = {}
    starting(f"SVR: C x epsilon grid ({len(svr_C) * len(svr_epsilon)} fits)")
    for c in svr_C:
        for eps in svr_epsilon:
            grid[f"{c:g},{eps:g}"] = surrogate_rmse(SVRSurrogate(gp_hp, c, eps), train)
    if progress is not None:
        progress(1)
    best = min(grid, key=lambda k: grid[k])
    c_best, eps_best = (float(v) for v in best.split(","))
    svr_held = surrogate_rmse(SVRSurrogate(gp_hp, c_best, eps_best), held)
    # BKI: the sparse kernel's length on a grid by the same criterion; its sample variance the
    # chosen estimate's mean squared error on the training states
    heads = bki_heading_lengthscale if data.X.shape[-1] == 3 else (None,)
    bki_grid, pairs = {}, {}
    starting(f"BKI: length grid ({len(bki_lengthscale) * len(heads)} fits)")
    for ls in bki_lengthscale:
        for hl in heads:
            key = f"{ls:g}" if hl is None else f"{ls:g},{hl:g}"
            pairs[key] = (ls, hl)
            bki_grid[key] = surrogate_rmse(BKISurrogate(ls, 1.0, heading_lengthscale=hl), train)
    bki_best = min(bki_grid, key=lambda k: bki_grid[k])
    bki_ls, bki_hl = pairs[bki_best]
    bki_var = max(bki_grid[bki_best] ** 2, 1e-6)
    bki_held = surrogate_rmse(BKISurrogate(bki_ls, bki_var, heading_lengthscale=bki_hl), held)
    if progress is not None:
        progress(1)
    for nu, ok in converged.items():
        if not ok:
            warnings.warn(
                f"the GP fit with nu = {nu:g} stopped at the iteration cap ({budget}) without "
                f"converging ({Xf.shape[0]} states; more states may help)",
                FitConvergenceWarning, stacklevel=2,
            )  # fmt: skip
    return FitResult(
        hyperparameters=Hyperparameters(gp_hp, c_best, eps_best, bki_ls, bki_var, bki_hl),
        loss_history=history,
        heldout_rmse=rmse,
        svr_heldout_rmse=svr_held,
        svr_grid_rmse=grid,
        runtime_s=time.perf_counter() - t0,
        num_train_states=train.num_states,
        num_heldout_states=held.num_states,
        converged=converged,
        bki_grid_rmse=bki_grid,
        bki_heldout_rmse=bki_held,
    )
