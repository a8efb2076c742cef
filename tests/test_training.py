from __future__ import annotations

import json
import math

import pytest
import torch

import torch_explore as te
from torch_explore.cli import main
from torch_explore.models import GPSurrogate, MaternHyperparameters, matern_kernel
from torch_explore.training import (
    TRAINING_MAP_SEED_OFFSET,
    FitResult,
    Hyperparameters,
    collect_training_data,
    default_hyperparameters,
    fit_gp,
    fit_hyperparameters,
    load_hyperparameters,
    save_hyperparameters,
)


@pytest.fixture(scope="module")
def small_data():
    return collect_training_data(states=16, seed=3, samples=10, steps_per_episode=4)


def test_recovers_known_hyperparameters_from_gp_prior_samples():
    true = MaternHyperparameters(nu=2.5, lengthscale=0.15, outputscale=4.0, noise=0.01, mean=1.0)
    g = torch.Generator().manual_seed(0)
    X = torch.rand(40, 30, 2, generator=g, dtype=torch.float64)
    K = matern_kernel(X, X, true.nu, true.lengthscale, true.outputscale)
    K = K + true.noise * torch.eye(30, dtype=torch.float64)
    L = torch.linalg.cholesky(K)
    y = true.mean + (L @ torch.randn(40, 30, 1, generator=g, dtype=torch.float64)).squeeze(-1)
    hp, history = fit_gp(X, y, nu=2.5, max_iterations=500)
    assert abs(hp.lengthscale - true.lengthscale) <= 0.2 * true.lengthscale
    assert abs(math.log(hp.outputscale / true.outputscale)) < math.log(2.0)
    assert history[-1] < history[0]  # the marginal likelihood improved


def test_collect_training_data(small_data):
    d = small_data
    assert d.num_states == 16
    assert d.X.shape == (16, 10, 2) and d.y.shape == (16, 10) and d.mask.shape == (16, 10)
    assert d.X_dense.shape[:2] == d.y_dense.shape == d.mask_dense.shape
    assert all(int(m.split(":")[1]) >= TRAINING_MAP_SEED_OFFSET for m in d.maps)
    assert {m.split(":")[0] for m in d.maps} == {"maze", "unstructured"}
    # the samples' MI is the dense oracle's at those positions
    for s in range(3):
        for j in torch.nonzero(d.mask[s]).squeeze(-1).tolist():
            hit = (d.X_dense[s] == d.X[s, j]).all(-1) & d.mask_dense[s]
            assert float(d.y_dense[s][hit][0]) == pytest.approx(float(d.y[s, j]))
    again = collect_training_data(states=16, seed=3, samples=10, steps_per_episode=4)
    assert torch.equal(again.y, d.y)


def test_fit_hyperparameters(small_data):
    res = fit_hyperparameters(small_data, max_iterations=60)
    assert isinstance(res, FitResult)
    assert set(res.heldout_rmse) == {0.5, 1.5, 2.5}
    assert res.hyperparameters.gp.nu == min(res.heldout_rmse, key=res.heldout_rmse.get)
    key = f"{res.hyperparameters.svr_C:g},{res.hyperparameters.svr_epsilon:g}"
    assert res.svr_grid_rmse[key] == min(res.svr_grid_rmse.values())
    assert res.num_train_states + res.num_heldout_states == 16
    assert all(1 <= len(h) <= 60 for h in res.loss_history.values())
    assert res.runtime_s > 0 and math.isfinite(res.svr_heldout_rmse)


def test_save_load_round_trip(tmp_path, small_data):
    res = fit_hyperparameters(small_data, max_iterations=20)
    path = tmp_path / "hp.json"
    save_hyperparameters(path, res, command="test")
    assert load_hyperparameters(path) == res.hyperparameters
    doc = json.loads(path.read_text())
    assert doc["version"] == 1 and doc["fit"]["command"] == "test"
    bare = Hyperparameters(MaternHyperparameters(nu=0.5), 3.0, 0.2)
    save_hyperparameters(tmp_path / "bare.json", bare)
    assert load_hyperparameters(tmp_path / "bare.json") == bare


def _write_default(tmp_path, mutate):
    save_hyperparameters(tmp_path / "ok.json", Hyperparameters())
    doc = json.loads((tmp_path / "ok.json").read_text())
    mutate(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda d: d.update(version=2), "unsupported version 2"),
        (lambda d: d.update(format="other"), "not a torch_explore hyperparameter file"),
        (lambda d: d["gp"].pop("lengthscale"), "missing key 'lengthscale'"),
        (lambda d: d.pop("svr"), "missing key 'svr'"),
        (lambda d: d["gp"].update(lengthscale=-1), "invalid value"),
        (lambda d: d["gp"].update(nu=0.7), "invalid value"),
        (lambda d: d["gp"].update(noise="x"), "invalid value"),
        (lambda d: d["svr"].update(C=0), "svr C must be"),
    ],
)
def test_corrupted_files_raise(tmp_path, mutate, match):
    path = _write_default(tmp_path, mutate)
    with pytest.raises(te.HyperparameterFileError, match=match) as info:
        load_hyperparameters(path)
    assert str(path) in str(info.value)


def test_truncated_and_missing_files(tmp_path):
    save_hyperparameters(tmp_path / "hp.json", Hyperparameters())
    text = (tmp_path / "hp.json").read_text()
    (tmp_path / "cut.json").write_text(text[: len(text) // 2])
    with pytest.raises(te.HyperparameterFileError, match="not valid JSON"):
        load_hyperparameters(tmp_path / "cut.json")
    with pytest.raises(te.HyperparameterFileError, match="cannot read"):
        load_hyperparameters(tmp_path / "absent.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(te.HyperparameterFileError, match="not a torch_explore"):
        load_hyperparameters(tmp_path / "list.json")


def test_default_file_is_shipped_and_usable():
    hp = default_hyperparameters()
    assert hp.gp.nu in (0.5, 1.5, 2.5) and hp.svr_C > 0
    X = torch.rand(10, 2, dtype=torch.float64)
    mean, var = GPSurrogate(hp.gp).fit(X, torch.ones(10, dtype=torch.float64)).predict(X)
    assert bool(torch.isfinite(mean).all() and torch.isfinite(var).all())


def test_cli_fit(tmp_path, capsys):
    out = tmp_path / "hp.json"
    assert (
        main(
            ["fit", "--out", str(out), "--states", "8", "--seed", "1", "--samples", "10", "--quiet"]
        )
        == 0
    )
    hp = load_hyperparameters(out)
    assert json.loads(out.read_text())["fit"]["command"].startswith("torch-explore fit")
    assert hp.gp.lengthscale > 0
    assert main(["fit", "--out", str(out), "--states", "2"]) == 2
    assert "--states" in capsys.readouterr().err
