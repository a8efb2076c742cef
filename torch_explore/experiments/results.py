"""An experiment's results files, written so that a crash at any byte loses at most the trial
being written, and checked on resume.

``results.csv`` holds one row per finished trial, ``steps.csv`` that trial's per-step rows.
A trial is appended steps first, then its result row (the commit point); each file's part is
one ``write`` of complete lines followed by ``flush`` and ``fsync``, so after a crash a file
ends with complete rows and, at most, one partial last line.

On resume (:meth:`ResultsFiles.open`) both files are read and checked before anything is
changed:

* an empty file, or one cut inside its header, gets its header back;
* a partial last line (no line ending: the write a crash interrupted) is cut away, and said
  in one warning (:class:`RepairedResultsWarning`);
* a finished trial whose step rows are not all there (``steps + 1`` of them) is not finished:
  its rows are dropped and it runs again;
* step rows of trials that have no result row are dropped (they were being written);
* anything else (a header of other columns, a row of the wrong length or with a malformed
  key in the middle of a file, a duplicated result) is refused with a
  :class:`~torch_explore.ConfigurationError` naming the file, the line and the problem, and
  the files are left untouched.

The repaired files are written to temporary files and moved into place (``os.replace``), so a
crash during the repair leaves either the old or the new file.
"""

from __future__ import annotations

import csv
import io
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

from torch_explore.exceptions import ConfigurationError

__all__ = ["RepairedResultsWarning", "ResultsFiles", "TrialKey", "read_results"]

#: ``(map, strategy, samples, trial)``.
TrialKey = tuple[str, str, int, int]


class RepairedResultsWarning(UserWarning):
    """A results folder was repaired on resume (a cut last line, an unfinished trial)."""


def read_results(out: str | Path) -> list[dict[str, str]]:
    """The rows of ``results.csv`` in an output folder (empty when there is none)."""
    path = Path(out) / "results.csv"
    if not path.exists():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


#: The line ending of both files (the csv module's, as every version wrote them).
LINE_END = "\r\n"


def _csv_text(columns: Sequence[str], rows: Sequence[dict]) -> str:
    buf = io.StringIO(newline="")
    csv.DictWriter(buf, fieldnames=columns, lineterminator=LINE_END).writerows(rows)
    return buf.getvalue()


def _append(path: Path, text: str) -> None:
    """Append ``text`` with one write, then flush and fsync (whole lines or, after a crash,
    whole lines and one partial last line)."""
    with open(path, "a", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())


class _Table:
    """One results file as read on resume: its rows (by line number) and what was repaired."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path, self.columns = path, tuple(columns)
        self.rows: list[tuple[int, list[str]]] = []  # (line number from 1, fields)
        self.notes: list[str] = []
        self.changed = False
        raw = path.read_bytes() if path.exists() else b""
        header = ",".join(self.columns) + LINE_END
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError as err:
            raise ConfigurationError(f"{path}: not UTF-8 text (byte {err.start})") from None
        if not text or (header.startswith(text) and text != header):  # empty, or a cut header
            self.changed = True
            if text:
                self.notes.append(f"{path.name}: its header was cut; rewritten")
            return
        lines = [line.removesuffix("\r") for line in text.split("\n")]
        if lines[0] != header.removesuffix(LINE_END):
            raise ConfigurationError(
                f"{path}: line 1 is not this version's header ({', '.join(self.columns)}), "
                f"got {lines[0][:200]!r}; resume it with the version that wrote it, or choose "
                "another --out"
            )
        tail = text.split("\n")[-1]
        lines.pop()  # after the last line ending: "" for a whole file (a lone "\r": cut)
        if tail:
            self.changed = True
            self.notes.append(f"{path.name}: its last line was cut inside a write; dropped")
        for number, line in enumerate(lines[1:], start=2):
            fields = next(csv.reader([line])) if line else []
            if len(fields) != len(self.columns):
                raise ConfigurationError(
                    f"{path}: line {number} has {len(fields)} fields, expected "
                    f"{len(self.columns)} ({', '.join(self.columns)})"
                )
            self.rows.append((number, fields))

    def key(self, number: int, fields: list[str]) -> TrialKey:
        """The row's trial key; malformed keys are refused naming the line."""
        row = dict(zip(self.columns, fields, strict=True))
        try:
            return (row["map"], row["strategy"], int(row["samples"]), int(row["trial"]))
        except ValueError:
            raise ConfigurationError(
                f"{self.path}: line {number} has a malformed trial key (samples "
                f"{row['samples']!r}, trial {row['trial']!r}: integers expected)"
            ) from None

    def write(self, keep: list[list[str]]) -> None:
        """Replace the file by its header and ``keep``, atomically."""
        tmp = self.path.with_name(self.path.name + ".tmp")
        buf = io.StringIO(newline="")
        writer = csv.writer(buf, lineterminator=LINE_END)
        writer.writerow(self.columns)
        writer.writerows(keep)
        with open(tmp, "w", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)


class ResultsFiles:
    """The ``results.csv`` / ``steps.csv`` pair of an output folder.

    Args:
        out: the output folder (created if needed).
        result_columns: ``results.csv``'s columns.
        step_columns: ``steps.csv``'s columns (both start with the trial's key columns
            ``map, strategy, samples, trial``; ``results.csv`` has ``steps``).
    """

    def __init__(
        self, out: str | Path, result_columns: Sequence[str], step_columns: Sequence[str]
    ) -> None:
        self.out = Path(out)
        self.result_columns, self.step_columns = tuple(result_columns), tuple(step_columns)

    @property
    def results_path(self) -> Path:
        return self.out / "results.csv"

    @property
    def steps_path(self) -> Path:
        return self.out / "steps.csv"

    def open(self) -> set[TrialKey]:
        """Check (and, where a crash explains it, repair) the files; the finished trials.

        Raises:
            ConfigurationError: the folder cannot be written, or a file holds what no crash
                explains (see the module docstring); nothing is changed then.
        """
        self.out.mkdir(parents=True, exist_ok=True)
        results = _Table(self.results_path, self.result_columns)
        steps = _Table(self.steps_path, self.step_columns)
        done: dict[TrialKey, tuple[int, list[str]]] = {}
        for number, fields in results.rows:
            key = results.key(number, fields)
            if key in done:
                raise ConfigurationError(
                    f"{results.path}: line {number} repeats the trial {'/'.join(map(str, key))} "
                    f"of line {done[key][0]}"
                )
            done[key] = (number, fields)
        step_keys = [steps.key(number, fields) for number, fields in steps.rows]
        counts: dict[TrialKey, int] = {}
        for k in step_keys:
            counts[k] = counts.get(k, 0) + 1
        at = self.result_columns.index("steps")
        complete = set()
        for key, (number, fields) in done.items():
            try:
                want = int(fields[at]) + 1
            except ValueError:
                raise ConfigurationError(
                    f"{results.path}: line {number} has a malformed steps count {fields[at]!r}"
                ) from None
            if counts.get(key, 0) == want:
                complete.add(key)
            else:
                results.notes.append(
                    f"trial {'/'.join(map(str, key))} has {counts.get(key, 0)} of its {want} "
                    "step rows; it runs again"
                )
        keep_results = [fields for key, (_, fields) in done.items() if key in complete]
        keep_steps = [f for k, (_, f) in zip(step_keys, steps.rows, strict=True) if k in complete]
        if results.changed or len(keep_results) != len(results.rows):
            results.write(keep_results)
        if steps.changed or len(keep_steps) != len(steps.rows):
            steps.write(keep_steps)
        notes = results.notes + steps.notes
        if notes:
            warnings.warn(f"{self.out}: repaired on resume: " + "; ".join(notes),
                          RepairedResultsWarning, stacklevel=2)  # fmt: skip
        return complete

    def append(self, result_row: dict, step_rows: Sequence[dict]) -> None:
        """Append one finished trial: its step rows, then its result row (the commit point)."""
        _append(self.steps_path, _csv_text(self.step_columns, step_rows))
        _append(self.results_path, _csv_text(self.result_columns, [result_row]))
