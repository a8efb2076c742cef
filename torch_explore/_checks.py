"""Argument checks shared by the public functions (private module).

Checks run once at the public boundary; the tensor programs behind them assume valid input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

from torch_explore.exceptions import (
    InvalidDtypeError,
    InvalidShapeError,
    InvalidValueError,
)
from torch_explore.fused import fused_enabled

__all__ = [
    "shape_str",
    "check_tensor",
    "check_finite",
    "cpu_values",
    "check_positive",
    "check_positive_int",
    "check_real",
    "check_seed",
    "check_origin",
    "check_batch_shape",
    "check_poses",
    "check_instance",
]


def shape_str(shape: Sequence[int]) -> str:
    """Format a shape the way the docstrings do: ``3 x 7``; ``scalar`` for ``()``."""
    return " x ".join(str(int(s)) for s in shape) if len(shape) else "scalar"


def check_tensor(
    name: str,
    value: object,
    *,
    trailing: Sequence[int | None] = (),
    min_ndim: int | None = None,
    expected: str = "",
    kind: str | None = None,
) -> torch.Tensor:
    """Check that ``value`` is a tensor with the given trailing sizes and dtype kind.

    Args:
        name: the argument's name, used in the message.
        value: the object to check.
        trailing: the required sizes of the last dimensions; ``None`` accepts any size.
        min_ndim: the minimum number of dimensions (default ``len(trailing)``).
        expected: the shape as the docstring writes it, e.g. ``"*B x N x 2"``.
        kind: ``"bool"``, ``"float"`` or ``None`` (any dtype).

    Returns:
        The tensor itself.

    Raises:
        InvalidDtypeError: ``value`` is not a tensor or has the wrong dtype kind.
        InvalidShapeError: the dimensions do not match.
    """
    if not isinstance(value, torch.Tensor):
        raise InvalidDtypeError(f"{name} must be a torch.Tensor, got {type(value).__name__}")
    if kind == "bool" and value.dtype != torch.bool:
        raise InvalidDtypeError(f"{name} must have dtype torch.bool, got {value.dtype}")
    if kind == "float" and not value.is_floating_point():
        raise InvalidDtypeError(f"{name} must have a floating-point dtype, got {value.dtype}")
    need = len(trailing) if min_ndim is None else min_ndim
    ok = value.ndim >= need and all(
        t is None or value.shape[value.ndim - len(trailing) + i] == t
        for i, t in enumerate(trailing)
    )
    if not ok:
        exp = expected or shape_str([t if t is not None else -1 for t in trailing])
        raise InvalidShapeError(f"{name} must be {exp}, got {shape_str(value.shape)}")
    return value


def cpu_values(value: torch.Tensor) -> np.ndarray | None:
    """The NumPy view of ``value``'s memory where it is a float32 or float64 CPU tensor and the
    fused path is switched on (:func:`torch_explore.fused.fused_enabled`), else None. For these
    dtypes NumPy's elementwise arithmetic and comparisons give torch's results (each one
    correctly rounded operation, the scalars rounded to the dtype first), in ~1 us an operation
    on a few elements against ~3 us for torch's: the checks of one robot's pose at every public
    call take this path, and defer to torch for anything they reject."""
    if value.dtype not in (torch.float32, torch.float64) or value.device.type != "cpu":
        return None
    if not fused_enabled():  # the eager reference: torch only (the path CUDA tensors take)
        return None
    try:
        return value.detach().numpy()
    except (RuntimeError, TypeError):  # a tensor subclass without memory of its own
        return None


def check_finite(name: str, value: torch.Tensor) -> torch.Tensor:
    """Raise :class:`InvalidValueError` when ``value`` holds NaN or inf."""
    a = cpu_values(value)
    if a is not None and bool(np.isfinite(a).all()):
        return value
    if value.is_floating_point() and not bool(torch.isfinite(value).all()):
        bad = "NaN" if bool(torch.isnan(value).any()) else "inf"
        raise InvalidValueError(f"{name} must be finite, got a tensor containing {bad}")
    return value


def check_positive(name: str, value: float) -> float:
    """Return ``float(value)``; raise :class:`InvalidValueError` unless it is a finite number
    > 0 (a bool or a string is not one, whatever ``float`` makes of it)."""
    if isinstance(value, bool | str | bytes):
        raise InvalidValueError(f"{name} must be a positive number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidValueError(f"{name} must be a positive number, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise InvalidValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


def check_positive_int(
    name: str, value: object, error: type[Exception] = InvalidValueError, minimum: int = 1
) -> int:
    """Return ``value``, an ``int`` (not a bool) of at least ``minimum``; raise ``error`` (a
    :class:`~torch_explore.exceptions.TorchExploreError` subclass: ``InvalidValueError`` for
    arguments, ``ConfigurationError`` for configurations) naming ``name`` otherwise."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        want = "a positive int" if minimum == 1 else f"an int >= {minimum}"
        raise error(f"{name} must be {want}, got {value!r}")
    return value


def check_real(
    name: str,
    value: object,
    error: type[Exception] = InvalidValueError,
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    open_minimum: bool = False,
    unit: str = "",
) -> float:
    """Return ``float(value)`` for a finite real number (not a bool or a string) within
    ``[minimum, maximum]`` (``(minimum, maximum]`` with ``open_minimum``); raise ``error``
    naming ``name``, the range and the value otherwise."""
    lo = "-inf" if minimum is None else f"{minimum:g}"
    hi = "inf" if maximum is None else f"{maximum:g}"
    want = f"a finite number in {'(' if open_minimum or minimum is None else '['}{lo}, {hi}"
    want += ")" if maximum is None else "]"
    want += f" {unit}" if unit else ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise error(f"{name} must be {want}, got {value!r}")
    v = float(value)
    bad = not math.isfinite(v) or (maximum is not None and v > maximum)
    if minimum is not None:
        bad = bad or v < minimum or (open_minimum and v == minimum)
    if bad:
        raise error(f"{name} must be {want}, got {value!r}")
    return v


#: Seeds the library takes: those a ``torch.Generator`` takes (``manual_seed``), ``[0, 2^63)``.
SEED_LIMIT = 2**63


def check_seed(name: str, value: object, error: type[Exception] = InvalidValueError) -> int:
    """Return ``value``, an int seed in ``[0, 2^63)``; raise ``error`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < SEED_LIMIT:
        raise error(f"{name} must be an int seed in [0, 2^63), got {value!r}")
    return value


def check_origin(name: str, value: object) -> tuple[float, float]:
    """Return ``value`` as a pair of finite floats ``(x, y)`` in metres."""
    try:
        x, y = (float(v) for v in value)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InvalidValueError(
            f"{name} must be a pair (x, y) of finite numbers in metres, got {value!r}"
        ) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise InvalidValueError(f"{name} must be finite, got {value!r}")
    return (x, y)


def check_batch_shape(
    name: str, value: torch.Tensor, batch: Sequence[int], batch_dims: int, expected: str
) -> None:
    """Raise unless the leading ``value.ndim - batch_dims`` sizes equal ``batch``."""
    lead = value.shape[: value.ndim - batch_dims]
    if tuple(lead) != tuple(batch):
        raise InvalidShapeError(
            f"{name} must be {expected} with batch shape {shape_str(batch) or 'scalar'}, "
            f"got {shape_str(value.shape)}"
        )


def check_poses(name: str, value: object, lead: str = "*B x N") -> torch.Tensor:
    """Check a floating tensor of poses `... x 2` ``(x, y)`` or `... x 3` ``(x, y, theta)``."""
    fixed = sum(1 for part in lead.split(" x ") if not part.startswith("*"))
    check_tensor(name, value, trailing=(None,), min_ndim=1 + fixed,
                 expected=f"{lead} x 2 or {lead} x 3", kind="float")  # fmt: skip
    if value.shape[-1] not in (2, 3):
        raise InvalidShapeError(
            f"{name} must be {lead} x 2 (x, y) or {lead} x 3 (x, y, theta), got "
            f"{shape_str(value.shape)}"
        )
    return value


def check_instance(
    name: str, value: object, cls: type, error: type[Exception] = InvalidDtypeError
) -> None:
    """Raise ``error`` unless ``value`` is a ``cls`` (naming ``name``, the class expected and
    what was given): a string where a sensor or a configuration belongs is refused at the
    boundary, not met later as an ``AttributeError``."""
    if not isinstance(value, cls):
        raise error(f"{name} must be a {cls.__name__}, got {type(value).__name__} ({value!r:.80})")
