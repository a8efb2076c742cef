"""Distributed sweeps on Dask: a LocalCluster, and a scheduler and workers in separate processes.

Everything listens on 127.0.0.1 only.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("dask.distributed")

import contextlib

from dask.distributed import Client, LocalCluster

from torch_explore.experiments import ExperimentConfig, read_results, run_experiment

CONFIG = ExperimentConfig(
    maps=("maze",),
    strategies=("da", "gp"),
    samples=(10,),
    trials=4,
    max_steps=12,
    batch_size=1,
    oracle_trials=1,
)
TIMING = {"mean_step_seconds", "mean_decision_seconds"}  # wall-clock columns


def rows_without_timing(out):
    rows = [{k: v for k, v in r.items() if k not in TIMING} for r in read_results(out)]
    return sorted(rows, key=lambda r: (r["strategy"], int(r["trial"])))


def steps_sorted(out):
    import csv

    with open(out / "steps.csv", newline="") as fh:
        rows = [{k: v for k, v in r.items() if not k.endswith("_seconds")}  # timings
                for r in csv.DictReader(fh)]  # fmt: skip
    return sorted(rows, key=lambda r: (r["strategy"], int(r["trial"]), int(r["step"])))


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("inprocess")
    run_experiment(CONFIG, out)
    return out


def test_local_cluster_equals_in_process(tmp_path, reference):
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        Client(cluster) as client,
    ):
        info = run_experiment(CONFIG, tmp_path, client=client)
        assert info["new_trials"] == 8
        assert run_experiment(CONFIG, tmp_path, client=client)["new_trials"] == 0  # resume
    assert rows_without_timing(tmp_path) == rows_without_timing(reference)
    assert steps_sorted(tmp_path) == steps_sorted(reference)


def _start(args, **kw):
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
        **kw,
    )


def test_separate_scheduler_and_workers_with_a_worker_killed(tmp_path, reference):
    sched_file = tmp_path / "scheduler.json"
    procs = [
        _start(
            [
                "distributed.cli.dask_scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(sched_file),
            ]
        )
    ]
    try:
        deadline = time.time() + 60
        while not sched_file.exists() and time.time() < deadline:
            time.sleep(0.2)
        assert sched_file.exists(), "the scheduler did not start"
        for _ in range(2):
            procs.append(
                _start(
                    [
                        "distributed.cli.dask_worker",
                        "--scheduler-file",
                        str(sched_file),
                        "--nthreads",
                        "1",
                        "--nworkers",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ]
                )
            )
        with Client(scheduler_file=str(sched_file)) as client:
            client.wait_for_workers(2, timeout=60)
            killed = []

            def kill_one(_n):
                if not killed:  # a worker dies while batches are still running
                    victim = procs[1]
                    os.killpg(victim.pid, signal.SIGKILL)
                    killed.append(victim.pid)

            out = tmp_path / "run"
            info = run_experiment(CONFIG, out, client=client, progress=kill_one)
            assert killed and info["new_trials"] == 8
        rows = read_results(out)
        assert (
            len(rows) == 8 and len({(r["strategy"], r["trial"]) for r in rows}) == 8
        )  # no repeats
        assert rows_without_timing(out) == rows_without_timing(reference)
        assert steps_sorted(out) == steps_sorted(reference)
    finally:
        for p in procs:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=10)


def test_cli_local_workers(tmp_path, reference):
    from torch_explore.cli import main

    cfg = tmp_path / "c.yaml"
    cfg.write_text(
        "maps: [maze]\nstrategies: [da, gp]\nsamples: [10]\ntrials: 4\nmax_steps: 12\n"
        "batch_size: 1\noracle_trials: 1\n"
    )
    out = tmp_path / "o"
    args = [
        "experiment",
        "--config",
        str(cfg),
        "--out",
        str(out),
        "--workers",
        "2",
        "--quiet",
        "--no-figures",
    ]
    assert main(args) == 0
    assert rows_without_timing(out) == rows_without_timing(reference)
    assert (out / "table1.md").exists()


def test_connect_arguments():
    import torch_explore as te
    from torch_explore.experiments.distributed import connect

    with pytest.raises(te.ConfigurationError, match="either"):
        connect(None, None)
    with pytest.raises(te.ConfigurationError, match="either"):
        connect("tcp://127.0.0.1:1", 2)
    with pytest.raises(te.ConfigurationError, match="at least 1"):
        connect(None, 0)


def test_a_settings_experiment_on_a_local_cluster_equals_in_process(tmp_path):
    """Issue 25's settings (here a sensor model with its own hyperparameter file) travel to
    the workers with the configuration."""
    import dataclasses

    from torch_explore.experiments import load_experiment_config

    cfg = load_experiment_config("experiments/settings/sensor_hit0.9_miss0.2.yaml")
    cfg = dataclasses.replace(cfg, trials=2, max_steps=15, batch_size=1, oracle_trials=1)
    here, there = tmp_path / "here", tmp_path / "there"
    run_experiment(cfg, here, cases=["maze/gp/10"])
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,  # fmt: skip
        Client(cluster) as client,
    ):
        run_experiment(cfg, there, cases=["maze/gp/10"], client=client)
    assert rows_without_timing(there) == rows_without_timing(here)
    assert steps_sorted(there) == steps_sorted(here)
