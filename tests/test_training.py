from __future__ import annotations

import json
import math

import pytest
import torch

import torch_explore as te
from torch_explore.cli import main
from torch_explore.exceptions import FitConvergenceWarning
from torch_explore.models import GPSurrogate, MaternHyperparameters, matern_kernel
from torch_explore.models.hyperparameters import (
    Hyperparameters,
    default_hyperparameters,
    load_hyperparameters,
    save_hyperparameters,
)
from torch_explore.sensing import RangeSensor
from torch_explore.training import (
    TRAINING_MAP_SEED_OFFSET,
    FitResult,
    collect_training_data,
    fit_gp,
    fit_hyperparameters,
)

#: the fits here stop at small iteration caps on purpose (the warning has its own test)
pytestmark = pytest.mark.filterwarnings("ignore::torch_explore.exceptions.FitConvergenceWarning")


@pytest.fixture(scope="module")
def small_data():
    return collect_training_data(states=16, seed=3, samples=10, steps_per_episode=4)


@pytest.mark.parametrize("prior", ["zero", "constant"])
def test_recovers_known_hyperparameters_from_gp_prior_samples(prior):
    mean = 0.0 if prior == "zero" else 3.0
    true = MaternHyperparameters(2.5, 0.15, 4.0, 0.01, mean=mean, prior_mean=prior)
    g = torch.Generator().manual_seed(0)
    X = torch.rand(40, 30, 2, generator=g, dtype=torch.float64)
    K = matern_kernel(X, X, true.nu, true.lengthscale, true.outputscale)
    K = K + true.noise * torch.eye(30, dtype=torch.float64)
    L = torch.linalg.cholesky(K)
    y = true.mean + (L @ torch.randn(40, 30, 1, generator=g, dtype=torch.float64)).squeeze(-1)
    hp, history = fit_gp(X, y, nu=2.5, max_iterations=500, prior_mean=prior)
    assert hp.prior_mean == prior
    assert abs(hp.lengthscale - true.lengthscale) <= 0.2 * true.lengthscale
    assert abs(math.log(hp.outputscale / true.outputscale)) < math.log(2.0)
    assert history[-1] < history[0]  # the marginal likelihood improved
    if prior == "constant":
        assert abs(hp.mean - true.mean) < 1.0
    else:
        assert hp.mean == 0.0


def test_fit_gp_rejects_unknown_prior_mean():
    X = torch.rand(2, 5, 2, dtype=torch.float64)
    with pytest.raises(te.InvalidValueError, match="prior_mean"):
        fit_gp(X, X[..., 0], nu=1.5, prior_mean="linear")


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
    assert res.hyperparameters.gp.prior_mean == "zero"  # eq. (4) by default
    assert res.hyperparameters.gp.mean == 0.0
    assert set(res.converged) == {0.5, 1.5, 2.5}
    assert all(res.converged[nu] == (len(h) < 60) for nu, h in res.loss_history.items())
    # BKI: the length with the smallest training RMSE, the variance its squared error
    hp = res.hyperparameters
    assert res.bki_grid_rmse[f"{hp.bki_lengthscale:g}"] == min(res.bki_grid_rmse.values())
    assert hp.bki_variance == pytest.approx(min(res.bki_grid_rmse.values()) ** 2)
    assert math.isfinite(res.bki_heldout_rmse)
    assert set(res.heldout_rmse) == {0.5, 1.5, 2.5}
    assert res.hyperparameters.gp.nu == min(res.heldout_rmse, key=res.heldout_rmse.get)
    key = f"{res.hyperparameters.svr_C:g},{res.hyperparameters.svr_epsilon:g}"
    assert res.svr_grid_rmse[key] == min(res.svr_grid_rmse.values())
    assert res.num_train_states + res.num_heldout_states == 16
    assert all(1 <= len(h) <= 60 for h in res.loss_history.values())
    assert res.runtime_s > 0 and math.isfinite(res.svr_heldout_rmse)


def test_fit_hyperparameters_constant_mean(small_data):
    res = fit_hyperparameters(small_data, max_iterations=60, prior_mean="constant")
    gp = res.hyperparameters.gp
    assert gp.prior_mean == "constant"
    assert 0.0 < gp.mean < float(small_data.y.max())  # fitted towards the targets' level


@pytest.mark.parametrize("prior", ["zero", "constant"])
def test_save_load_round_trip(tmp_path, small_data, prior):
    res = fit_hyperparameters(small_data, max_iterations=20, prior_mean=prior)
    path = tmp_path / "hp.json"
    save_hyperparameters(path, res, command="test")
    assert load_hyperparameters(path) == res.hyperparameters
    doc = json.loads(path.read_text())
    assert doc["version"] == 2 and doc["fit"]["command"] == "test"
    assert doc["gp"]["prior_mean"] == prior
    assert set(doc["fit"]["converged"]) == {"0.5", "1.5", "2.5"}
    bare = Hyperparameters(MaternHyperparameters(nu=0.5), 3.0, 0.2)
    save_hyperparameters(tmp_path / "bare.json", bare)
    assert load_hyperparameters(tmp_path / "bare.json") == bare


def test_version_1_file_loads_with_its_constant_mean_and_warns_once(tmp_path):
    import shutil
    import warnings
    from pathlib import Path

    from torch_explore.models.hyperparameters import LegacyHyperparameterWarning

    src = Path(__file__).parent / "data" / "hyperparameters_v1.json"  # the file shipped before
    path = tmp_path / "old.json"
    shutil.copy(src, path)
    with pytest.warns(LegacyHyperparameterWarning, match="old.json") as record:
        hp = load_hyperparameters(path)
    assert len(record) == 1
    assert "constant prior mean" in str(record[0].message)
    assert hp.gp.prior_mean == "constant"
    assert hp.gp.mean == pytest.approx(38.0227570820788)
    assert hp.gp.lengthscale == pytest.approx(1.0828492636937384)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the second load of the same file says nothing
        assert load_hyperparameters(path) == hp
    # and a version-1 file predicts with its constant mean, far from the samples
    X = torch.zeros(1, 2, dtype=torch.float64)
    far = torch.full((1, 2), 100.0, dtype=torch.float64)
    mean, _ = GPSurrogate(hp.gp).fit(X, torch.zeros(1, dtype=torch.float64)).predict(far)
    assert float(mean) == pytest.approx(hp.gp.mean)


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
        (lambda d: d.update(version=3), "unsupported version 3"),
        (lambda d: d.update(version=True), "unsupported version True"),
        (lambda d: d["gp"].pop("prior_mean"), "missing key 'prior_mean'"),
        (lambda d: d["gp"].update(prior_mean="linear"), "prior_mean must be one of"),
        (lambda d: d["gp"].update(mean=5.0), "mean must be 0 with prior_mean='zero'"),
        (lambda d: d.update(format="other"), "not a torch_explore hyperparameter file"),
        (lambda d: d["gp"].pop("lengthscale"), "missing key 'lengthscale'"),
        (lambda d: d.pop("svr"), "missing key 'svr'"),
        (lambda d: d["gp"].update(lengthscale=-1), "invalid gp .* lengthscale must be positive"),
        (lambda d: d["gp"].update(nu=0.7), "invalid gp hyperparameters: nu must be one of"),
        (lambda d: d["gp"].update(noise="x"), "invalid value"),
        (lambda d: d["svr"].update(C=0), "svr C must be"),
        (lambda d: d["bki"].update(lengthscale=0), "invalid bki hyperparameters"),
        (lambda d: d.update(bki=3), "bki must be a mapping"),
    ],
)
def test_corrupted_files_raise(tmp_path, mutate, match):
    path = _write_default(tmp_path, mutate)
    with pytest.raises(te.HyperparameterFileError, match=match) as info:
        load_hyperparameters(path)
    assert str(path) in str(info.value)


def test_file_without_bki_gets_the_defaults(tmp_path):
    path = _write_default(tmp_path, lambda d: d.pop("bki"))
    hp = load_hyperparameters(path)
    assert (hp.bki_lengthscale, hp.bki_variance) == (
        Hyperparameters.bki_lengthscale, Hyperparameters.bki_variance)  # fmt: skip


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
    assert hp.gp.prior_mean == "zero"  # eq. (4)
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
    command = json.loads(out.read_text())["fit"]["command"]
    assert command.startswith("torch-explore fit") and "--prior-mean zero" in command
    assert hp.gp.lengthscale > 0 and hp.gp.prior_mean == "zero"
    args = ["fit", "--out", str(out), "--states", "8", "--seed", "1", "--samples", "10"]
    assert main([*args, "--quiet", "--prior-mean", "constant"]) == 0
    assert load_hyperparameters(out).gp.prior_mean == "constant"
    assert main(["fit", "--out", str(out), "--states", "2"]) == 2
    assert "--states" in capsys.readouterr().err


def test_recovers_a_known_heading_lengthscale_from_gp_prior_samples():
    true = MaternHyperparameters(2.5, 0.2, 4.0, 0.01, heading_lengthscale=0.7)
    g = torch.Generator().manual_seed(1)
    xy = torch.rand(40, 30, 2, generator=g, dtype=torch.float64)
    th = torch.rand(40, 30, 1, generator=g, dtype=torch.float64) * 2 * math.pi
    X = torch.cat((xy, th), dim=-1)
    K = matern_kernel(X, X, 2.5, true.lengthscale, true.outputscale, true.heading_lengthscale)
    L = torch.linalg.cholesky(K + true.noise * torch.eye(30, dtype=torch.float64))
    y = (L @ torch.randn(40, 30, 1, generator=g, dtype=torch.float64)).squeeze(-1)
    hp, history = fit_gp(X, y, nu=2.5, max_iterations=600)
    assert abs(hp.lengthscale - true.lengthscale) <= 0.25 * true.lengthscale
    assert abs(hp.heading_lengthscale - true.heading_lengthscale) <= 0.25 * 0.7
    assert history[-1] < history[0]


def test_cli_fit_over_headings(tmp_path):
    out = tmp_path / "hp.json"
    args = ["fit", "--out", str(out), "--states", "12", "--seed", "2", "--samples", "10",
            "--fov", "90", "--beams", "90", "--headings", "8", "--quiet"]  # fmt: skip
    assert main(args) == 0
    hp = load_hyperparameters(out)
    assert hp.gp.heading_lengthscale is not None and hp.gp.heading_lengthscale > 0
    doc = json.loads(out.read_text())
    assert "--fov 90 --beams 90 --headings 8" in doc["fit"]["command"]
    assert all("," in k for k in doc["fit"]["bki_grid_rmse_bits"])  # (length, heading length)
    assert hp.bki_heading_lengthscale in (0.5, 1.0, 1.5, 2.0)


def test_fit_names_its_stages_and_warns_when_a_fit_is_cut_short(small_data):
    stages, done = [], []
    with pytest.warns(FitConvergenceWarning) as caught:
        fit_hyperparameters(small_data, max_iterations=3, stage=stages.append,
                            progress=done.append)  # fmt: skip
    said = [str(w.message) for w in caught]
    assert len(said) == 3 and "nu = 0.5 stopped at the iteration cap (3)" in said[0]
    assert [s.split(":")[0] for s in stages] == [
        "GP nu=0.5",
        "GP nu=1.5",
        "GP nu=2.5",
        "SVR",
        "BKI",
    ]
    assert done == [1] * len(stages)  # one step per stage


def test_cli_fit_with_another_inverse_sensor_model(tmp_path, capsys):
    """``--prob-hit`` / ``--prob-miss`` collect the trainer's data with that sensor (issue 25)."""
    out = tmp_path / "hp.json"
    args = ["fit", "--out", str(out), "--states", "8", "--seed", "1", "--samples", "10", "--quiet"]
    assert main([*args, "--prob-hit", "0.9", "--prob-miss", "0.2"]) == 0
    assert "--prob-hit 0.9 --prob-miss 0.2" in json.loads(out.read_text())["fit"]["command"]
    sharp = collect_training_data(states=3, seed=1, samples=10,
                                  sensor=RangeSensor(prob_hit=0.9, prob_miss=0.2))  # fmt: skip
    plain = collect_training_data(states=3, seed=1, samples=10)
    assert torch.equal(sharp.X, plain.X) and bool((sharp.y_dense > plain.y_dense).any())
    out.unlink()
    assert main([*args, "--prob-hit", "0.9", "--prob-miss", "0.05"]) == 2
    assert "clamp" in capsys.readouterr().err and not out.exists()
