"""Timing helpers and machine description shared by the benchmarks."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import torch

__all__ = ["Row", "machine", "peak_rss_growth_mb", "time_call", "time_interleaved"]


@dataclass(frozen=True)
class Row:
    """One line of BENCHMARKS.md."""

    figure: str
    ours_ms: float
    peer: str = "-"
    peer_ms: float | None = None
    target: str = "-"
    note: str = ""
    unit: str = "ms"  # what ``ours_ms`` holds when it is not a time (e.g. "MB")

    @property
    def ratio(self) -> str:
        """Our time over the peer's (below 1 means we are faster)."""
        return "-" if self.peer_ms is None else f"{self.ours_ms / self.peer_ms:.3g}x"


def machine() -> str:
    """CPU model, cores, torch version and date, in one line."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, torch {torch.__version__} "
        f"({torch.get_num_threads()} threads), Python {platform.python_version()}, "
        f"{_dt.date.today().isoformat()}"
    )


def time_call(fn: Callable[[], object], repeats: int = 20, warmup: int = 3) -> float:
    """Median wall time of ``fn()`` in milliseconds."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def time_interleaved(
    fns: list[Callable[[], object]], repeats: int = 40, warmup: int = 3
) -> tuple[list[float], list[float]]:
    """Wall times (ms) of several functions called in turn for ``repeats`` rounds.

    For a ratio against a peer: both run under the same load. Returns ``(mins, medians)``:
    this VM's neighbours come in bursts, and our multi-threaded tensor ops lose more to a
    stolen core than a single-threaded C++ loop does, so the minimum (timeit's advice: the
    lowest time bounds what the code can do, higher ones come from interference) is the
    figure, and the medians are reported beside it.
    """
    for _ in range(warmup):
        for fn in fns:
            fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for fn, ts in zip(fns, times, strict=True):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
    return [min(ts) * 1e3 for ts in times], [statistics.median(ts) * 1e3 for ts in times]


def _status_kb(field: str) -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise OSError(f"{field} not in /proc/self/status")


def peak_rss_growth_mb(fn: Callable[[], object], repeats: int = 3) -> float:
    """Peak resident memory above the current level while running ``fn`` (Linux), in MB.

    Resets the kernel's high-water mark (``echo 5 > /proc/self/clear_refs``), runs ``fn``
    ``repeats`` times and reads ``VmHWM``; NaN where that interface is missing.
    """
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        before = _status_kb("VmRSS")
        for _ in range(repeats):
            fn()
        return (_status_kb("VmHWM") - before) / 1024
    except OSError:
        return float("nan")
