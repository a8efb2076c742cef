"""Results that survive a crash at any byte: an experiment's files truncated anywhere in their
last two rows resume to exactly the rows of an uninterrupted run; what no crash explains is
refused, naming the file and the line, with the files untouched."""

from __future__ import annotations

import csv
import shutil
import warnings

import pytest

from torch_explore.exceptions import ConfigurationError
from torch_explore.experiments.results import RepairedResultsWarning, ResultsFiles
from torch_explore.experiments.runner import (
    RESULT_COLUMNS,
    STEP_COLUMNS,
    ExperimentConfig,
    run_experiment,
)

CONFIG = ExperimentConfig(maps=("maze",), strategies=("da",), samples=(10,), trials=3,
                          max_steps=3, oracle_trials=0, batch_size=3)  # fmt: skip


def rows(out, name):
    """The file's rows without the wall-clock columns, in a canonical order."""
    with open(out / name, newline="") as fh:
        got = [{k: v for k, v in r.items() if not k.endswith("_seconds")}
               for r in csv.DictReader(fh)]  # fmt: skip
    return sorted(got, key=lambda r: tuple(r.values()))


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    out = tmp_path_factory.mktemp("finished")
    assert run_experiment(CONFIG, out)["new_trials"] == 3
    return out


def last_rows_offsets(path, rows_back=2):
    """Every byte offset from the start of the file's last ``rows_back`` rows to its end."""
    data = path.read_bytes()
    starts = [i + 1 for i, b in enumerate(data[:-1]) if b == ord("\n")]
    return range(starts[-rows_back], len(data))


@pytest.mark.parametrize("name", ["results.csv", "steps.csv"])
def test_a_cut_at_any_byte_of_the_last_two_rows_resumes_to_the_full_run(finished, name,
                                                                        tmp_path):  # fmt: skip
    """Every cut is checked (and repaired) on its own; the files it leaves depend only on the
    trials it kept, so each distinct outcome is then resumed for real, to the full run."""
    want = {n: rows(finished, n) for n in ("results.csv", "steps.csv")}
    data = (finished / name).read_bytes()
    offsets = last_rows_offsets(finished / name)
    assert len(offsets) > 300  # every byte of two whole rows
    outcomes: dict[frozenset, int] = {}
    for cut in offsets:
        out = tmp_path / "cut"
        shutil.copytree(finished, out)
        (out / name).write_bytes(data[:cut])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RepairedResultsWarning)
            done = frozenset(ResultsFiles(out, RESULT_COLUMNS, STEP_COLUMNS).open())
        assert 1 <= len(want["results.csv"]) - len(done) <= 2, cut  # the cut trials only
        for n in ("results.csv", "steps.csv"):  # exactly the kept trials' rows
            kept = [r for r in want[n] if key(r) in done]
            assert rows(out, n) == kept, (name, cut, n)
        outcomes.setdefault(done, cut)
        shutil.rmtree(out)
    for done, cut in outcomes.items():
        out = tmp_path / f"resume{cut}"
        shutil.copytree(finished, out)
        (out / name).write_bytes(data[:cut])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RepairedResultsWarning)
            assert run_experiment(CONFIG, out)["new_trials"] == 3 - len(done)
        for n in ("results.csv", "steps.csv"):
            assert rows(out, n) == want[n], (name, cut, n)


def key(row):
    return (row["map"], row["strategy"], int(row["samples"]), int(row["trial"]))


@pytest.mark.parametrize("content", [b"", b"map,strat"])
def test_an_empty_or_cut_header_is_repaired(tmp_path, content):
    (tmp_path / "results.csv").write_bytes(content)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RepairedResultsWarning)
        assert run_experiment(CONFIG, tmp_path)["new_trials"] == 3
    assert len(rows(tmp_path, "results.csv")) == 3


def test_a_partial_last_line_is_said_in_one_warning(finished, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(finished, out)
    data = (out / "results.csv").read_bytes()
    (out / "results.csv").write_bytes(data[:-40])
    with pytest.warns(RepairedResultsWarning, match="last line was cut") as caught:
        assert run_experiment(CONFIG, out)["new_trials"] == 1
    assert len(caught) == 1


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda lines: [*lines[:1], lines[1][:30], *lines[2:]], r"line 2 has \d+ fields"),
        (lambda lines: [*lines[:1], lines[1].replace("maze,da,10,0", "maze,da,ten,0"),
                        *lines[2:]], "line 2 has a malformed trial key"),
        (lambda lines: [*lines[:2], lines[1], *lines[2:]], "line 3 repeats the trial"),
        (lambda lines: ["map,strategy,oops", *lines[1:]], "line 1 is not this version's header"),
    ],
)  # fmt: skip
def test_what_no_crash_explains_is_refused_and_left_untouched(finished, tmp_path, edit, match):
    out = tmp_path / "run"
    shutil.copytree(finished, out)
    lines = (out / "results.csv").read_text().split("\n")
    bad = "\n".join(edit(lines))
    (out / "results.csv").write_text(bad)
    steps = (out / "steps.csv").read_bytes()
    with pytest.raises(ConfigurationError, match=match) as err:
        run_experiment(CONFIG, out)
    assert "results.csv" in str(err.value)
    assert (out / "results.csv").read_text() == bad and (out / "steps.csv").read_bytes() == steps
