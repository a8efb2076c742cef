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
import json
import math
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import gpytorch
import torch

from torch_explore.actions import action_space, dense_information, sample_actions
from torch_explore.exceptions import ConfigurationError, HyperparameterFileError, InvalidValueError
from torch_explore.maps import BUILTIN_MAPS
from torch_explore.models.base import PRIOR_MEANS, MaternHyperparameters, check_positive_setting
from torch_explore.models.bki import BKISurrogate
from torch_explore.models.gp import GPSurrogate, MaternExactGP, make_likelihood
from torch_explore.models.kernels import NU_VALUES
from torch_explore.models.svr import SVRSurrogate
from torch_explore.sensor import RangeSensor, cast_rays

__all__ = [
    "FILE_FORMAT",
    "FILE_VERSION",
    "TRAINING_MAP_SEED_OFFSET",
    "FitResult",
    "Hyperparameters",
    "LegacyHyperparameterWarning",
    "TrainingData",
    "collect_training_data",
    "default_hyperparameters",
    "fit_gp",
    "fit_hyperparameters",
    "load_hyperparameters",
    "save_hyperparameters",
    "surrogate_rmse",
]

#: Training maps use generator seeds from here on; experiments use seeds below it.
TRAINING_MAP_SEED_OFFSET = 10_000
FILE_FORMAT = "torch_explore.hyperparameters"
#: Version 2 records the GP's prior mean; version 1 files (constant mean) still load.
FILE_VERSION = 2
_READABLE_VERSIONS = (1, 2)
#: Adam steps a marginal-likelihood fit may take at most (a safeguard; the stopping rule ends
#: the fits on the packaged training data after 500-2000).
MAX_ITERATIONS = 3000
_WARNED: set[str] = set()


class LegacyHyperparameterWarning(UserWarning):
    """A version-1 hyperparameter file was loaded: its GP keeps the constant prior mean it was
    fitted with, unlike eq. (4)'s zero mean; refit with ``torch-explore fit``."""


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
class Hyperparameters:
    """Everything the explorer's surrogates need: the GP's kernel, the SVR's C and epsilon,
    and the BKI surrogate's sparse-kernel length and sample variance (and its heading length
    over poses)."""

    gp: MaternHyperparameters = field(default_factory=MaternHyperparameters)
    svr_C: float = 10.0  # noqa: N815 (the SVR's C, as everywhere)
    svr_epsilon: float = 0.1
    bki_lengthscale: float = 0.5
    bki_variance: float = 25.0
    bki_heading_lengthscale: float | None = None

    def __post_init__(self) -> None:
        for name in ("bki_lengthscale", "bki_variance"):
            check_positive_setting(name, getattr(self, name))
        if self.bki_heading_lengthscale is not None:
            check_positive_setting("bki_heading_lengthscale", self.bki_heading_lengthscale)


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
        progress: called with 1 after each fit (a progress bar's ``update``).
        prior_mean: the GP's prior mean, ``"zero"`` (eq. 4, default) or ``"constant"``.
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
    for nu in nus:
        hp, hist = fit_gp(Xf, yf, nu, prior_mean=prior_mean, **fit_kwargs)
        fits[nu], history[nu] = hp, hist
        converged[nu] = len(hist) < budget
        rmse[nu] = surrogate_rmse(GPSurrogate(hp), held)
        if progress is not None:
            progress(1)
    best_nu = min(rmse, key=lambda v: rmse[v])
    gp_hp = fits[best_nu]
    grid: dict[str, float] = {}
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
    for ls in bki_lengthscale:
        for hl in heads:
            key = f"{ls:g}" if hl is None else f"{ls:g},{hl:g}"
            pairs[key] = (ls, hl)
            bki_grid[key] = surrogate_rmse(BKISurrogate(ls, 1.0, heading_lengthscale=hl), train)
    bki_best = min(bki_grid, key=lambda k: bki_grid[k])
    bki_ls, bki_hl = pairs[bki_best]
    bki_var = max(bki_grid[bki_best] ** 2, 1e-6)
    bki_held = surrogate_rmse(BKISurrogate(bki_ls, bki_var, heading_lengthscale=bki_hl), held)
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


# ---------------------------------------------------------------------- files


def save_hyperparameters(
    path: str | Path, result: FitResult | Hyperparameters, command: str = ""
) -> None:
    """Write a versioned JSON hyperparameter file.

    Args:
        path: the file to write.
        result: a :class:`FitResult` (its diagnostics are saved too) or bare
            :class:`Hyperparameters`.
        command: the command that produced it, recorded for provenance.
    """
    hp = result.hyperparameters if isinstance(result, FitResult) else result
    doc: dict = {
        "format": FILE_FORMAT,
        "version": FILE_VERSION,
        "gp": hp.gp.to_dict(),
        "svr": {"C": hp.svr_C, "epsilon": hp.svr_epsilon},
        "bki": {
            "lengthscale": hp.bki_lengthscale,
            "variance": hp.bki_variance,
            **(
                {}
                if hp.bki_heading_lengthscale is None
                else {"heading_lengthscale": hp.bki_heading_lengthscale}
            ),
        },
    }
    if isinstance(result, FitResult):
        doc["fit"] = {
            "command": command,
            "heldout_rmse_bits": {f"{k:g}": v for k, v in result.heldout_rmse.items()},
            "svr_heldout_rmse_bits": result.svr_heldout_rmse,
            "svr_grid_rmse_bits": result.svr_grid_rmse,
            "iterations": {f"{k:g}": len(v) for k, v in result.loss_history.items()},
            "final_loss": {f"{k:g}": v[-1] for k, v in result.loss_history.items() if v},
            "converged": {f"{k:g}": v for k, v in result.converged.items()},
            "bki_grid_rmse_bits": result.bki_grid_rmse,
            "bki_heldout_rmse_bits": result.bki_heldout_rmse,
            "runtime_s": result.runtime_s,
            "train_states": result.num_train_states,
            "heldout_states": result.num_heldout_states,
        }
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")


def load_hyperparameters(path: str | Path) -> Hyperparameters:
    """Read a hyperparameter file written by :func:`save_hyperparameters`.

    Raises:
        HyperparameterFileError: the file is missing, unreadable, not JSON (e.g. truncated),
            of another format or version, or holds missing or invalid values (an unknown
            ``prior_mean`` among them); the message names the file and the problem.

    Warns:
        LegacyHyperparameterWarning: once per file, when a version-1 file is loaded (its GP
            keeps its constant prior mean).
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as err:
        raise HyperparameterFileError(
            f"{p}: cannot read the hyperparameter file ({err.strerror or err})"
        ) from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise HyperparameterFileError(
            f"{p}: not valid JSON (truncated or corrupted?): {err}"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
        raise HyperparameterFileError(
            f"{p}: not a torch_explore hyperparameter file (format must be {FILE_FORMAT!r})"
        )
    version = doc.get("version")
    if isinstance(version, bool) or version not in _READABLE_VERSIONS:
        raise HyperparameterFileError(
            f"{p}: unsupported version {version!r} "
            f"(this library reads versions {', '.join(map(str, _READABLE_VERSIONS))})"
        )
    try:
        gp = doc["gp"]
        svr = doc["svr"]
        # version 1 predates the zero prior mean: every such file has a constant mean
        prior = "constant" if version == 1 else gp["prior_mean"]
        heading = gp.get("heading_lengthscale")  # optional: fits over poses (x, y, theta)
        hp = MaternHyperparameters(
            nu=float(gp["nu"]), lengthscale=float(gp["lengthscale"]),
            outputscale=float(gp["outputscale"]), noise=float(gp["noise"]),
            mean=float(gp["mean"]), prior_mean=prior,
            heading_lengthscale=None if heading is None else float(heading),
        )  # fmt: skip
        c, eps = float(svr["C"]), float(svr["epsilon"])
        bki = doc.get("bki", {})  # optional: files without it get the documented defaults
        if not isinstance(bki, dict):
            raise HyperparameterFileError(f"{p}: bki must be a mapping, got {bki!r}")
        bki_ls = float(bki.get("lengthscale", Hyperparameters.bki_lengthscale))
        bki_var = float(bki.get("variance", Hyperparameters.bki_variance))
        bki_hl = bki.get("heading_lengthscale")
        bki_hl = None if bki_hl is None else float(bki_hl)
    except KeyError as err:
        raise HyperparameterFileError(f"{p}: missing key {err}") from None
    except ConfigurationError as err:
        raise HyperparameterFileError(f"{p}: invalid gp hyperparameters: {err}") from None
    except (TypeError, ValueError) as err:
        raise HyperparameterFileError(f"{p}: invalid value ({err})") from None
    if not (math.isfinite(c) and c > 0 and math.isfinite(eps) and eps >= 0):
        raise HyperparameterFileError(f"{p}: svr C must be > 0 and epsilon >= 0, got {c}, {eps}")
    key = str(p.resolve())
    if version == 1 and key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(
            f"{p}: a version-1 hyperparameter file; its GP keeps the constant prior mean of "
            f"{hp.mean:g} bits it was fitted with (eq. 4 of the paper, and this library's "
            "default since version 2, is a zero mean): refit with `torch-explore fit`",
            LegacyHyperparameterWarning,
            stacklevel=2,
        )
    try:
        return Hyperparameters(hp, c, eps, bki_ls, bki_var, bki_hl)
    except ConfigurationError as err:
        raise HyperparameterFileError(f"{p}: invalid bki hyperparameters: {err}") from None


def default_hyperparameters() -> Hyperparameters:
    """The hyperparameters shipped with the package (made by ``torch-explore fit``; the file
    records the command)."""
    with resources.as_file(resources.files("torch_explore") / "data" / "hyperparameters.json") as f:
        return load_hyperparameters(f)
