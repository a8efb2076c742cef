"""The seam's machinery: the switch, the registry of fused operations, and the one launcher.

Every operation that has a kernel is declared once, with :func:`fused_operation`, on its typed
wrapper in the family module of :mod:`torch_explore.fused` (``mi``, ``regression``, ``scans``,
``actions``, ``sampling``, ``decision``). The declaration pairs the kernel with the eager torch
reference it must equal (``reference``, a ``module:qualname`` resolved by the tests, so that no
floor module imports upwards) and names the module that calls it (``owner``). The wrapper takes
tensors and plain values, tests whether the kernel can run on them, owns the NumPy marshalling,
and returns the result, or None where the kernel cannot run: the owner then runs its eager
code. Owners never call :func:`launch` or :func:`runs_fused` (``tests/test_architecture.py``).
"""

from __future__ import annotations

import functools
import importlib
import os
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch

__all__ = [
    "FUSED_ENV",
    "OPERATIONS",
    "PARALLEL_MIN_BATCH",
    "FusedOperation",
    "FusedPathWarning",
    "array",
    "fused_available",
    "fused_enabled",
    "fused_operation",
    "kernel_geometry",
    "launch",
    "norm_rounding_matches",
    "runs_fused",
    "sensor_constants",
    "set_fused",
    "use_fused",
]

#: Environment variable that turns the fused path off when set to ``0`` (``false``, ``no``).
FUSED_ENV = "TORCH_EXPLORE_FUSED"


class FusedPathWarning(RuntimeWarning):
    """The fused kernels cannot run here; the eager torch path runs instead (warned once)."""


_state = {"enabled": os.environ.get(FUSED_ENV, "1").strip().lower() not in ("0", "false", "no")}
_module: list = []
_failed: list[str] = []


def _disable(reason: str) -> None:
    """Fall back to eager for the rest of the process, warning once."""
    if not _failed:
        warnings.warn(
            f"torch_explore's fused kernels cannot run ({reason}); using the eager torch path",
            FusedPathWarning,
            stacklevel=5,
        )
    _failed.append(reason)


def _kernels():
    """The kernels package, imported on first use (None where Numba cannot run)."""
    if _failed:
        return None
    if not _module:
        try:
            kernels = importlib.import_module("torch_explore.fused.kernels")
        except Exception as err:  # Numba missing, or an incompatible NumPy / llvmlite
            _disable(f"{type(err).__name__}: {err}")
            return None
        _module.append(kernels)
    return _module[0]


def fused_available() -> bool:
    """Whether the fused kernels can run in this process (Numba imports)."""
    return _kernels() is not None


def fused_enabled() -> bool:
    """Whether the fused path is switched on (it still needs :func:`fused_available`)."""
    return bool(_state["enabled"])


def set_fused(enabled: bool) -> None:
    """Switch the fused path on or off for this process (the eager path is the reference)."""
    _state["enabled"] = bool(enabled)


@contextmanager
def use_fused(enabled: bool) -> Iterator[None]:
    """Context manager: the fused path on (or off) inside the block, restored after it.

    Example:
        >>> with use_fused(False):  # the eager reference
        ...     pass
    """
    before = _state["enabled"]
    _state["enabled"] = bool(enabled)
    try:
        yield
    finally:
        _state["enabled"] = before


def runs_fused(*tensors: torch.Tensor) -> bool:
    """Whether a call on ``tensors`` takes the fused path: enabled, available, all on CPU and
    not requiring gradients."""
    if not _state["enabled"]:
        return False
    for t in tensors:
        if not t.is_cpu or t.requires_grad:
            return False
    return (bool(_module) and not _failed) or _kernels() is not None


def array(t: torch.Tensor) -> np.ndarray:
    """The NumPy view of a CPU tensor's memory (copied only when not contiguous)."""
    return (t if t.is_contiguous() else t.contiguous()).numpy()


@functools.lru_cache(maxsize=64)
def kernel_geometry(resolution: float, origin: tuple[float, float]) -> np.ndarray:
    """A grid's geometry as the kernels take it: float64 ``[origin x, origin y, 1 /
    resolution, CENTRE_TOLERANCE, resolution]`` (cached per grid: never written)."""
    from torch_explore._geometry import CENTRE_TOLERANCE

    res = float(resolution)
    return np.array([float(origin[0]), float(origin[1]), 1.0 / res, CENTRE_TOLERANCE, res])


@functools.lru_cache(maxsize=64)
def sensor_constants(sensor, dtype: torch.dtype) -> tuple[float, float, float, float, float]:
    """The sensor's log-odds hit, miss, clamps and blocking threshold for the kernels (which
    compute in float64); the threshold rounded to ``dtype`` first, as the eager path compares
    beliefs of that dtype with it."""
    thr = sensor.logodds_threshold
    if dtype == torch.float32 and np.isfinite(thr):
        thr = float(np.float32(thr))
    return (sensor.logodds_hit, sensor.logodds_miss, sensor.logodds_min, sensor.logodds_max,
            thr)  # fmt: skip


@functools.lru_cache(maxsize=1)
def norm_rounding_matches() -> bool:
    """Whether torch's CPU 2-norm over a last dimension of 2 rounds as the kernels do,
    ``sqrt(fma(y, y, x * x))`` in the dtype (torch 2.13's vectorised norm on x86-64 with FMA):
    checked once per process on 4096 seeded pairs of each dtype, one at a time and batched
    (about one in ten rounds differently without the fma). Kernels that reproduce a norm of
    the eager path (the action space's reach, a step's length) run only where it holds."""
    g = torch.Generator().manual_seed(0)
    for dtype in (torch.float32, torch.float64):
        xy = (torch.rand(4096, 2, generator=g, dtype=torch.float64) * 20 - 10).to(dtype)
        ours = np.empty(4096, dtype=xy.numpy().dtype)
        if not launch("pair_norms", (xy.numpy(), ours))[0]:
            return False
        theirs = torch.linalg.vector_norm(xy, dim=1).numpy()
        single = [float(torch.linalg.vector_norm(xy[i : i + 1], dim=1)) for i in range(64)]
        if not (np.array_equal(ours, theirs) and np.array_equal(ours[:64], single)):
            return False
    return True


#: Batches (trials) from which a kernel with a parallel variant runs it, when torch has more
#: than one intra-op thread: parallel loops over trials halve a 64-trial call on two cores but
#: wait on a busy core as torch's own threads do (benchmarks/NOTES.md), so they follow the
#: thread setting the user chose for torch, and small calls never take them.
PARALLEL_MIN_BATCH = 8


def launch(name: str, args: tuple, batch: int = 1) -> tuple[bool, object]:
    """Run the kernel ``name`` of :mod:`torch_explore.fused.kernels` on ``args`` (NumPy arrays
    and scalars; outputs written in place). A ``batch`` of at least
    :data:`PARALLEL_MIN_BATCH` items runs the kernel's ``_parallel`` variant, where it has one,
    on ``torch.get_num_threads()`` threads when that is above 1. Only the seam's wrappers call
    it.

    Returns:
        ``(True, the kernel's return value)``, or ``(False, None)`` where it cannot run (with
        the one warning; the caller takes the eager path).
    """
    kernels = _module[0] if _module and not _failed else _kernels()
    if kernels is None:
        return False, None
    fn = getattr(kernels, name)
    if batch >= PARALLEL_MIN_BATCH:
        threads = torch.get_num_threads()
        if threads > 1 and hasattr(kernels, name + "_parallel"):
            import numba

            numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
            fn = getattr(kernels, name + "_parallel")
    try:
        result = fn(*args)
    except Exception as err:  # a Numba typing or lowering failure: eager from here on
        if type(err).__module__.startswith("numba"):
            _disable(f"{type(err).__name__}: {err}")
            return False, None
        raise
    return True, result


@dataclass(frozen=True)
class FusedOperation:
    """One operation of the fused path, as declared on its typed wrapper.

    Attributes:
        name: the wrapper's name, unique (``"<family>.<function>"``).
        kernels: the kernel entry points of :mod:`torch_explore.fused.kernels` it launches
            (each with its ``_parallel`` twin, where one exists).
        reference: ``"module:qualname"`` of the eager torch code the wrapper's result must
            equal (the function, or the method, that computes it without the kernel).
        owner: the module that calls the wrapper (and runs the reference where it returns
            None).
        exact: True where the kernel's result is the reference's bit for bit; False where
            they agree to rounding (sums in another order: within 1e-5 relative).
        wrapper: the typed wrapper itself.
    """

    name: str
    kernels: tuple[str, ...]
    reference: str
    owner: str
    exact: bool
    wrapper: Callable


#: Every fused operation, by name (filled as the family modules are imported).
OPERATIONS: dict[str, FusedOperation] = {}


def fused_operation(
    *kernels: str, reference: str, owner: str, exact: bool
) -> Callable[[Callable], Callable]:
    """Declare the decorated function a typed wrapper of the fused path (see
    :class:`FusedOperation` for the arguments); it is registered in :data:`OPERATIONS` and
    returned unchanged."""

    def register(fn: Callable) -> Callable:
        name = f"{fn.__module__.rsplit('.', 1)[-1]}.{fn.__name__}"
        if name in OPERATIONS:
            raise RuntimeError(f"fused operation {name!r} declared twice")
        OPERATIONS[name] = FusedOperation(name, tuple(kernels), reference, owner, exact, fn)
        return fn

    return register
