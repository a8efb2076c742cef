"""Why the surrogates do not take the dense oracle's room (issue 25, item 3), on the trainer's maps.

    python experiments/surrogate_diagnostics.py runs/surrogates [--states 160]

For each inverse sensor model of ``experiments/settings/`` (OctoMap's 0.7 / 0.4 and the sharper
ones), exploration states are collected on the *trainer's* maps only
(:func:`~torch_explore.training.collect_training_data`, generator seeds >= 10000; collection
seed 1 is the *selection* set, seed 2 the *held-out* set, both disjoint from the fit's seed-0
states and from the reported maps, which are generator seed 0). At every state the dense
oracle's MI of every action is known, so each decision rule is scored by its **regret**: the
dense maximum minus the oracle MI of the action the rule picks (bits), the quantity that
decides the steps. The rules:

* ``DA``: the best of the state's 10 Sobol samples;
* ``GP (ML)``: the paper's zero-mean GP with the trainer's marginal-likelihood hyperparameters
  for that sensor, argmax of the posterior mean over the action space (the ``gp`` strategy);
* ``SVR (trainer)``: the ``svr`` strategy with the trainer's C, epsilon and kernel;
* ``GP (regret)``: the zero-mean GP with (nu, length scale, noise / output scale) chosen on the
  selection states by mean regret over a grid, scored on the held-out states (the posterior
  mean of a zero-mean GP depends on the noise only through noise / output scale);
* ``GP (ML), n``: the ML GP with ``n`` = 20 and 40 Sobol samples (the same states).

The roughness of the MI field around the robot: the empirical variogram of the dense oracle's
MI over the actions of a state, ``gamma(h) = 1/2 E[(I(x) - I(x'))^2]`` for pairs at distance
``h`` (bins of 0.1 m), relative to the field's variance (1 = no correlation left at ``h``).

Writes ``diagnostics.json`` and, for every sensor, ``hyperparameters_<sensor>_regret.json``
(the trainer's file with the regret-chosen GP) into the output folder, and prints markdown.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import statistics as st
import time
from pathlib import Path

import torch

from torch_explore.models import (
    Hyperparameters,
    MaternHyperparameters,
    default_hyperparameters,
    load_hyperparameters,
    make_surrogate,
    save_hyperparameters,
)
from torch_explore.sensing.model import RangeSensor
from torch_explore.training import TrainingData, collect_training_data

HERE = Path(__file__).parent
#: ``label -> (prob_hit, prob_miss, the trainer's hyperparameter file or None: packaged)``
SENSORS = {
    "0.7/0.4": (0.7, 0.4, None),
    "0.9/0.2": (0.9, 0.2, HERE / "settings" / "hyperparameters_hit0.9_miss0.2.json"),
    "0.9/0.12": (0.9, 0.12, HERE / "settings" / "hyperparameters_hit0.9_miss0.12.json"),
    "0.97/0.12": (0.97, 0.12, HERE / "settings" / "hyperparameters_hit0.97_miss0.12.json"),
}
GRID_NU = (0.5, 1.5, 2.5)
GRID_LENGTHSCALE = (0.1, 0.15, 0.2, 0.3, 0.5, 0.75, 1.0)
GRID_NOISE_RATIO = (1e-3, 1e-2, 3e-2, 0.1, 0.3, 1.0)
VARIOGRAM_BINS = tuple(round(0.1 * i, 1) for i in range(11))


def regret_of_choice(data: TrainingData, choice: torch.Tensor) -> torch.Tensor:
    """`S` regret (bits) of picking action ``choice`` (`S` indices into the dense actions)."""
    best = data.y_dense.masked_fill(~data.mask_dense, -math.inf).amax(-1)
    return best - data.y_dense.gather(-1, choice.unsqueeze(-1)).squeeze(-1)


def argmax_valid(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return values.masked_fill(~mask, -math.inf).argmax(-1)


def da_regret(data: TrainingData) -> torch.Tensor:
    """The best Sobol sample's regret: its MI is the oracle's at that action."""
    best = data.y_dense.masked_fill(~data.mask_dense, -math.inf).amax(-1)
    return best - data.y.masked_fill(~data.mask, -math.inf).amax(-1)


def surrogate_scores(name: str, hp: Hyperparameters, data: TrainingData) -> dict:
    """Regret and RMSE (against the dense oracle) of surrogate ``name``'s argmax choice."""
    mean, _ = make_surrogate(name, hp).fit(data.X, data.y, data.mask).predict(data.X_dense)
    regret = regret_of_choice(data, argmax_valid(mean, data.mask_dense))
    err = (mean - data.y_dense)[data.mask_dense]
    return {"regret": regret, "rmse": float(err.pow(2).mean().sqrt())}


def summary(regret: torch.Tensor, da: torch.Tensor, rmse: float = math.nan) -> dict:
    r = regret.tolist()
    half = 1.96 * st.stdev(r) / math.sqrt(len(r))
    return {
        "mean_regret": st.mean(r), "ci": [st.mean(r) - half, st.mean(r) + half],
        "beats_da": float((regret < da - 1e-9).double().mean()),
        "worse_than_da": float((regret > da + 1e-9).double().mean()),
        "rmse": rmse,
    }  # fmt: skip


def variogram(data: TrainingData) -> dict:
    """The dense oracle's empirical variogram over each state's actions, pooled over states,
    relative to the per-state variance."""
    num = torch.zeros(len(VARIOGRAM_BINS) - 1, dtype=torch.float64)
    den = torch.zeros_like(num)
    for s in range(data.num_states):
        m = data.mask_dense[s]
        x, y = data.X_dense[s][m][:, :2], data.y_dense[s][m]
        if y.numel() < 3 or float(y.var()) <= 0:
            continue
        d = torch.cdist(x, x)
        g = 0.5 * (y[:, None] - y[None, :]).pow(2) / y.var()
        iu = torch.triu_indices(y.numel(), y.numel(), 1)
        d, g = d[iu[0], iu[1]], g[iu[0], iu[1]]
        b = torch.bucketize(d, torch.tensor(VARIOGRAM_BINS[1:-1], dtype=d.dtype))
        num += torch.zeros_like(num).index_add_(0, b, g)
        den += torch.zeros_like(den).index_add_(0, b, torch.ones_like(g))
    return {f"{VARIOGRAM_BINS[i]:.1f}-{VARIOGRAM_BINS[i + 1]:.1f}": float(num[i] / den[i])
            for i in range(len(num)) if den[i] > 0}  # fmt: skip


def regret_grid(data: TrainingData) -> dict[tuple[float, float, float], float]:
    """Mean regret of the zero-mean GP's argmax for every grid point."""
    out = {}
    for nu, ls, ratio in itertools.product(GRID_NU, GRID_LENGTHSCALE, GRID_NOISE_RATIO):
        gp = MaternHyperparameters(nu=nu, lengthscale=ls, outputscale=1.0, noise=ratio)
        s = surrogate_scores("gp", Hyperparameters(gp=gp), data)
        out[(nu, ls, ratio)] = float(s["regret"].mean())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("--states", type=int, default=160)
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report: dict = {"states": args.states, "sensors": {}}
    for label, (hit, miss, hp_file) in SENSORS.items():
        t0 = time.perf_counter()
        sensor = RangeSensor(prob_hit=hit, prob_miss=miss)
        hp = load_hyperparameters(hp_file) if hp_file else default_hyperparameters()
        sets = {}
        for seed, n in itertools.product((1, 2), (10, 20, 40)):
            sets[(seed, n)] = collect_training_data(states=args.states, seed=seed, samples=n,
                                                    sensor=sensor)  # fmt: skip
        select, held = sets[(1, 10)], sets[(2, 10)]
        assert torch.equal(sets[(2, 10)].X_dense, sets[(2, 40)].X_dense)  # the same states
        grid = regret_grid(select)
        nu, ls, ratio = min(grid, key=grid.get)
        chosen = MaternHyperparameters(nu=nu, lengthscale=ls, outputscale=hp.gp.outputscale,
                                       noise=ratio * hp.gp.outputscale)  # fmt: skip
        hp_regret = dataclasses.replace(hp, gp=chosen)
        tag = label.replace("/", "_")
        save_hyperparameters(
            out / f"hyperparameters_{tag}_regret.json", hp_regret,
            command=f"python experiments/surrogate_diagnostics.py {out} --states {args.states} "
                    f"(sensor {label}: the GP's nu, length scale and noise ratio chosen by mean "
                    f"regret on trainer states, collection seed 1)",
        )  # fmt: skip
        da = da_regret(held)
        rows = {"DA": summary(da, da)}
        for name, key in (("GP (ML)", "gp"), ("SVR (trainer)", "svr")):
            s = surrogate_scores(key, hp, held)
            rows[name] = summary(s["regret"], da, s["rmse"])
        s = surrogate_scores("gp", hp_regret, held)
        rows["GP (regret)"] = summary(s["regret"], da, s["rmse"])
        for n in (20, 40):
            d = sets[(2, n)]
            s = surrogate_scores("gp", hp, d)
            rows[f"GP (ML), {n}"] = summary(s["regret"], da_regret(d), s["rmse"])
            rows[f"DA, {n}"] = summary(da_regret(d), da_regret(d))
        best_mi = held.y_dense.masked_fill(~held.mask_dense, -math.inf).amax(-1)
        report["sensors"][label] = {
            "trainer_gp": dataclasses.asdict(hp.gp),
            "noise_over_outputscale": hp.gp.noise / hp.gp.outputscale,
            "regret_gp": {
                "nu": nu,
                "lengthscale": ls,
                "noise_over_outputscale": ratio,
                "selection_regret": grid[(nu, ls, ratio)],
                "ml_selection_regret": float(surrogate_scores("gp", hp, select)["regret"].mean()),
            },
            "mean_best_mi": float(best_mi.mean()),
            "mean_dense_mi": float(held.y_dense[held.mask_dense].mean()),
            "rules": rows,
            "variogram": variogram(held),
            "seconds": time.perf_counter() - t0,
        }
        print(f"{label}: {time.perf_counter() - t0:.0f} s", flush=True)
    (out / "diagnostics.json").write_text(json.dumps(report, indent=1))
    print_markdown(report)


def print_markdown(report: dict) -> None:
    sensors = report["sensors"]
    print("\n| rule | " + " | ".join(sensors) + " |")
    print("|---|" + "---|" * len(sensors))
    rules = list(next(iter(sensors.values()))["rules"])
    for rule in rules:
        cells = []
        for s in sensors.values():
            r = s["rules"][rule]
            rm = "" if math.isnan(r["rmse"]) else f", RMSE {r['rmse']:.1f}"
            beats, worse = 100 * r["beats_da"], 100 * r["worse_than_da"]
            cells.append(f"{r['mean_regret']:.2f} [{r['ci'][0]:.2f}, {r['ci'][1]:.2f}]; "
                         f"beats DA {beats:.0f} %, worse {worse:.0f} %{rm}")  # fmt: skip
        print(f"| {rule} | " + " | ".join(cells) + " |")
    print("\n| sensor | ML GP (nu, l, noise/scale) | regret GP (nu, l, noise/scale) | best MI | "
          "variogram 0-0.1 / 0.1-0.2 / 0.2-0.3 / 0.4-0.5 m |")  # fmt: skip
    print("|---|---|---|---|---|")
    for label, s in sensors.items():
        g, r, v = s["trainer_gp"], s["regret_gp"], s["variogram"]
        vg = " / ".join(f"{v[k]:.2f}" for k in ("0.0-0.1", "0.1-0.2", "0.2-0.3", "0.4-0.5"))
        print(f"| {label} | {g['nu']:g}, {g['lengthscale']:.2f}, {s['noise_over_outputscale']:.4f} "
              f"| {r['nu']:g}, {r['lengthscale']:g}, {r['noise_over_outputscale']:g} | "
              f"{s['mean_best_mi']:.1f} | {vg} |")  # fmt: skip


if __name__ == "__main__":
    main()
