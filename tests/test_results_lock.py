"""One process writes a results folder at a time, a killed holder leaves no stale lock, and a
resume with another configuration is refused (naming the first differing field) unless it
extends the protocol: with real concurrent processes and kills."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from torch_explore.exceptions import ConfigurationError
from torch_explore.experiments.results import (
    RepairedResultsWarning,
    ResultsFiles,
    ResultsLockedError,
)
from torch_explore.experiments.runner import (
    RESULT_COLUMNS,
    STEP_COLUMNS,
    ExperimentConfig,
    run_experiment,
)
from torch_explore.experiments.teams import TeamExperimentConfig, run_team_experiment

CONFIG = ExperimentConfig(maps=("maze",), strategies=("da",), samples=(10,), trials=4,
                          max_steps=3, oracle_trials=0, batch_size=2)  # fmt: skip
YAML = """maps: [maze]
strategies: [da]
samples: [10]
trials: {trials}
max_steps: {steps}
oracle_trials: 0
batch_size: 1
"""

#: A process that takes a folder's lock, says so, and holds it until killed.
HOLDER = textwrap.dedent("""
    import sys, time
    from torch_explore.experiments.results import ResultsFiles
    files = ResultsFiles(sys.argv[1], ["map", "strategy", "samples", "trial", "steps"],
                         ["map", "strategy", "samples", "trial"])
    files.lock()
    print("locked", flush=True)
    time.sleep(120)
""")


def keys(out: Path) -> list[tuple]:
    with open(out / "results.csv", newline="") as fh:
        return [(r["map"], r["strategy"], r["samples"], r["trial"]) for r in csv.DictReader(fh)]


def hold(folder: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_a_held_folder_is_refused_naming_its_holder_and_a_kill_frees_it(tmp_path):
    out = tmp_path / "run"
    proc = hold(out)
    try:
        with pytest.raises(ResultsLockedError, match=rf"being written by process {proc.pid} on"):
            run_experiment(CONFIG, out)
        assert not (out / "results.csv").exists()  # nothing written by the refused run
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    # the holder was killed while holding the lock: no stale lock, the run proceeds
    assert run_experiment(CONFIG, out)["new_trials"] == 4
    assert not (out / ".lock.holder").exists()  # released at the end of the run
    files = ResultsFiles(out, RESULT_COLUMNS, STEP_COLUMNS)
    files.lock()  # and free again
    files.close()


def test_two_concurrent_resumes_write_nothing_twice(tmp_path):
    """Two processes start on one folder at once: one runs, the other is refused (or, where
    the first has finished before it starts, finds nothing left); every trial once."""
    config = tmp_path / "exp.yaml"
    config.write_text(YAML.format(trials=6, steps=8))
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "torch_explore.cli", "experiment", "--config", str(config),
            "--out", str(out), "--no-figures", "--quiet"]  # fmt: skip
    procs = [subprocess.Popen(argv, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    codes, errors = [], []
    for p in procs:
        _, err = p.communicate(timeout=600)
        codes.append(p.returncode)
        errors.append(err)
    assert 0 in codes, errors
    for code, err in zip(codes, errors, strict=True):
        assert code == 0 or ("ResultsLockedError" in err and "being written by" in err), err
    got = keys(out)
    assert len(got) == len(set(got)) == 6


def test_a_resume_with_another_config_is_refused_and_extend_adds_cases(tmp_path):
    out = tmp_path / "run"
    run_experiment(CONFIG, out, trials=2)
    before = (out / "results.csv").read_bytes()
    changed = ExperimentConfig(**{**vars(CONFIG), "max_steps": 5})
    with pytest.raises(ConfigurationError, match=r"max_steps: recorded 3, given 5.*--extend"):
        run_experiment(changed, out)
    with pytest.raises(ConfigurationError, match=r"max_steps: recorded 3"):
        run_experiment(changed, out, extend=True)  # not an extension of the protocol
    assert (out / "results.csv").read_bytes() == before
    more = ExperimentConfig(**{**vars(CONFIG), "strategies": ("da", "random"), "trials": 5})
    with pytest.raises(ConfigurationError, match=r"strategies: recorded \['da'\]"):
        run_experiment(more, out)
    assert run_experiment(more, out, extend=True)["new_trials"] == 5 - 2 + 5
    record = json.loads((out / "experiment.json").read_text())["config"]
    assert record["strategies"] == ["da", "random"] and record["trials"] == 5
    fewer = ExperimentConfig(**{**vars(CONFIG), "trials": 5})  # a subset of the record
    with pytest.raises(ConfigurationError, match=r"strategies: recorded \['da', 'random'\]"):
        run_experiment(fewer, out, extend=True)


def test_the_command_line_refuses_a_changed_config(tmp_path):
    from torch_explore.cli import main

    config = tmp_path / "exp.yaml"
    config.write_text(YAML.format(trials=1, steps=5))
    out = tmp_path / "run"
    argv = ["experiment", "--config", str(config), "--out", str(out), "--no-figures", "--quiet"]
    assert main(argv) == 0
    config.write_text(YAML.format(trials=1, steps=7))
    assert main(argv) == 2
    config.write_text(YAML.format(trials=2, steps=5))
    assert main(argv) == 2
    assert main([*argv, "--extend"]) == 0
    assert len(keys(out)) == 2


def test_team_experiments_are_locked_and_checked_too(tmp_path):
    config = TeamExperimentConfig(maps=("maze",), strategies=("da",), robots=(2,),
                                  coordinations=("sequential",), starts=("near",), trials=1,
                                  max_steps=3)  # fmt: skip
    out = tmp_path / "teams"
    proc = hold(out)
    try:
        with pytest.raises(ResultsLockedError):
            run_team_experiment(config, out)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    assert run_team_experiment(config, out) == 1
    changed = TeamExperimentConfig(**{**vars(config), "max_steps": 4})
    with pytest.raises(ConfigurationError, match="max_steps: recorded 3, given 4"):
        run_team_experiment(changed, out)


def test_the_command_line_resumes_through_the_library_repair(tmp_path, capsys):
    """Every cut the library repairs, the command line repairs (the progress bar starts from
    the library's checked count); what it refuses is a clean error, exit 2."""
    from torch_explore.cli import main

    config = tmp_path / "exp.yaml"
    config.write_text(YAML.format(trials=2, steps=3))
    out = tmp_path / "run"
    argv = ["experiment", "--config", str(config), "--out", str(out), "--no-figures"]
    assert main(argv) == 0
    whole = (out / "results.csv").read_bytes()
    for cut in (b"maze,da,10,", b"maze,da"):  # a crash inside the last row's write
        lines = whole.split(b"\r\n")
        (out / "results.csv").write_bytes(b"\r\n".join(lines[:-2]) + b"\r\n" + cut)
        with pytest.warns(RepairedResultsWarning):
            assert main(argv) == 0
        assert sorted(keys(out)) == [("maze", "da", "10", "0"), ("maze", "da", "10", "1")]
    assert "1 new trials (1 already there)" in capsys.readouterr().out
    (out / "results.csv").write_bytes(b"x,y\r\n" + whole.split(b"\r\n", 1)[1])
    assert main(argv) == 2
    assert "line 1 is not this version's header" in capsys.readouterr().err
    (out / "results.csv").write_bytes(whole[:-3] + b"\xff\r\n")
    assert main(argv) == 2
    assert "not UTF-8 text" in capsys.readouterr().err


def test_a_cut_inside_a_character_is_repaired_like_any_cut(tmp_path):
    columns, steps = (
        ["map", "strategy", "samples", "trial", "steps"],
        ["map", "strategy", "samples", "trial"],
    )
    out = tmp_path / "run"
    out.mkdir()
    header = ",".join(columns).encode() + b"\r\n"
    row = "küche,da,10,0,0\r\n".encode()
    (out / "results.csv").write_bytes(header + row + "küche".encode()[:2])  # inside "ü"
    (out / "steps.csv").write_bytes(",".join(steps).encode() + b"\r\n" +
                                    "küche,da,10,0\r\n".encode())  # fmt: skip
    files = ResultsFiles(out, columns, steps)
    with pytest.warns(RepairedResultsWarning, match="last line was cut"):
        done = files.open()
    files.close()
    assert done == {("küche", "da", 10, 0)}
    assert (out / "results.csv").read_bytes() == header + row
