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

One process writes a folder at a time: :meth:`ResultsFiles.open` takes an exclusive lock on
the folder's ``.lock`` file (``filelock``: an OS lock, which the kernel releases when its
holder exits or is killed, so a crash leaves no stale lock) until :meth:`ResultsFiles.close`;
a second process is refused with a :class:`ResultsLockedError` naming the holder's process,
host and start time (``.lock.holder``). The folder also records the configuration it was
started with (``experiment.json``); a resume with another configuration is refused, naming the
first differing field, unless ``extend`` adds cases or trials to the same protocol.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import os
import socket
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import filelock

from torch_explore.exceptions import ConfigurationError

__all__ = [
    "EXTENDABLE_FIELDS",
    "RECORD_FILE",
    "RepairedResultsWarning",
    "ResultsFiles",
    "ResultsLockedError",
    "TrialKey",
    "config_record",
    "read_results",
]

#: The file in which a results folder records the configuration it was started with.
RECORD_FILE = "experiment.json"
#: Fields a resume with ``extend`` may grow (lists: a superset; ``trials``: more).
EXTENDABLE_FIELDS = ("maps", "strategies", "samples", "trials", "robots", "coordinations",
                     "starts")  # fmt: skip


class ResultsLockedError(ConfigurationError):
    """Another process is writing the results folder (its holder is named)."""


def config_record(config: object) -> dict:
    """A configuration dataclass as JSON values, field by field (fields with
    ``compare=False``, such as where it was read from, left out)."""
    out = {}
    for f in dataclasses.fields(config):
        if f.compare:
            out[f.name] = json.loads(json.dumps(getattr(config, f.name), default=str))
    return out


def _differences(recorded: dict, given: dict, extend: bool) -> str | None:
    """The first field in which ``given`` differs from ``recorded`` that ``extend`` does not
    allow, described; None when they agree."""
    for name in sorted(set(recorded) | set(given)):
        old, new = recorded.get(name, "(absent)"), given.get(name, "(absent)")
        if old == new:
            continue
        if extend and name in EXTENDABLE_FIELDS:
            if isinstance(old, list) and isinstance(new, list) and all(v in new for v in old):
                continue
            if isinstance(old, int) and isinstance(new, int) and new >= old:
                continue
        return f"{name}: recorded {old!r}, given {new!r}"
    return None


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
        # the whole lines, decoded; what follows the last line ending is the write a crash
        # cut (whatever byte it stopped at, inside a character too): dropped undecoded
        end = raw.rfind(b"\n") + 1
        try:
            text = raw[:end].decode("utf-8")
        except UnicodeDecodeError as err:
            raise ConfigurationError(f"{path}: not UTF-8 text (byte {err.start})") from None
        tail = raw[end:]
        if not text:  # no whole line: empty, or a cut header
            cut = tail.decode("utf-8", errors="replace")
            if header.startswith(cut):
                self.changed = True
                if cut:
                    self.notes.append(f"{path.name}: its header was cut; rewritten")
                return
            text = cut + "\n"  # (refused below: not a header)
        lines = [line.removesuffix("\r") for line in text.split("\n")]
        if lines[0] != header.removesuffix(LINE_END):
            raise ConfigurationError(
                f"{path}: line 1 is not this version's header ({', '.join(self.columns)}), "
                f"got {lines[0][:200]!r}; resume it with the version that wrote it, or choose "
                "another --out"
            )
        lines.pop()  # after the last line ending: "" (a line cut after its "\r": the tail)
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
        self._lock: filelock.BaseFileLock | None = None

    def __enter__(self) -> ResultsFiles:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def lock(self) -> None:
        """Take the folder's lock (see the module docstring); nothing when held already.

        Raises:
            ResultsLockedError: another process holds it (named).
        """
        if self._lock is not None:
            return
        self.out.mkdir(parents=True, exist_ok=True)
        lock = filelock.FileLock(str(self.out / ".lock"), timeout=0)
        holder = self.out / ".lock.holder"
        try:
            lock.acquire()
        except filelock.Timeout:
            try:
                who = json.loads(holder.read_text(encoding="utf-8"))
                named = (f"process {who.get('pid')} on {who.get('host')}, since "
                         f"{who.get('started')}")  # fmt: skip
            except (OSError, ValueError, AttributeError):
                named = "another process"
            raise ResultsLockedError(
                f"{self.out} is being written by {named}: one process writes a results folder "
                "at a time (wait for it, or use another --out)"
            ) from None
        self._lock = lock
        started = time.strftime("%Y-%m-%d %H:%M:%S")
        holder.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                      "started": started}), encoding="utf-8")  # fmt: skip

    def close(self) -> None:
        """Release the folder's lock (nothing when not held)."""
        if self._lock is not None:
            (self.out / ".lock.holder").unlink(missing_ok=True)
            self._lock.release()
            self._lock = None

    def check_record(self, record: dict, extend: bool = False) -> bool:
        """Compare the configuration ``record`` (:func:`config_record`) with the one the folder
        was started with; whether the folder's record is to be written (it has none, or
        ``extend`` grew it: :meth:`write_record`).

        Raises:
            ConfigurationError: they differ in a field (named, with both values), beyond what
                ``extend`` allows (:data:`EXTENDABLE_FIELDS` grown); or the record is not
                readable.
        """
        path = self.out / RECORD_FILE
        if path.exists():
            try:
                recorded = json.loads(path.read_text(encoding="utf-8"))["config"]
            except (OSError, ValueError, KeyError, TypeError) as err:
                raise ConfigurationError(f"{path}: not a readable configuration record ({err})"
                                         ) from None  # fmt: skip
            diff = _differences(recorded, record, extend)
            if diff is not None:
                hint = "" if extend else "; to add cases or trials, resume with extend (--extend)"
                raise ConfigurationError(
                    f"{self.out} was started with another configuration ({diff}): resume it "
                    f"with the configuration it records in {RECORD_FILE}, or use another "
                    f"folder{hint}"
                )
            return recorded != record
        return True

    def write_record(self, record: dict) -> None:
        """Record the configuration the folder holds results of (``experiment.json``)."""
        path = self.out / RECORD_FILE
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps({"format": "torch_explore.experiment", "config": record},
                                  indent=1), encoding="utf-8")  # fmt: skip
        os.replace(tmp, path)

    @property
    def results_path(self) -> Path:
        return self.out / "results.csv"

    @property
    def steps_path(self) -> Path:
        return self.out / "steps.csv"

    def open(self, record: dict | None = None, extend: bool = False) -> set[TrialKey]:
        """Take the folder's lock, check the configuration ``record`` against the folder's
        (:meth:`check_record`; None: not checked), check (and, where a crash explains it,
        repair) the files; the finished trials. The lock is held until :meth:`close`.

        Raises:
            ResultsLockedError: another process writes the folder.
            ConfigurationError: the folder cannot be written, it was started with another
                configuration, or a file holds what no crash explains (see the module
                docstring); nothing is changed then (and the lock is released).
        """
        self.lock()
        try:
            write = record is not None and self.check_record(record, extend)
            done = self._open()
            if write:
                self.write_record(record)
            return done
        except BaseException:
            self.close()
            raise

    def _open(self) -> set[TrialKey]:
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
