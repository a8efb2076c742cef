"""Caches of precomputed tensors that stay usable everywhere (private).

The simulation runs its steps under :func:`torch.inference_mode` (no autograd bookkeeping:
~15 % of a decision step). A tensor first built inside it would be an inference tensor, and a
cache would then hand it to later code outside inference mode, where autograd cannot save it
for backward. The builders here always run outside inference mode.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

import torch

__all__ = ["normal_mode", "tensor_cache"]

T = TypeVar("T")


def tensor_cache(maxsize: int) -> Callable[[Callable[..., T]], Callable[..., T]]:
    """:func:`functools.lru_cache` whose builds run outside inference mode."""

    def decorate(fn: Callable[..., T]) -> Callable[..., T]:
        return functools.lru_cache(maxsize=maxsize)(normal_mode(fn))

    return decorate


def normal_mode(fn: Callable[..., T]) -> Callable[..., T]:
    """``fn`` run with inference mode off (tensors it creates are normal tensors)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with torch.inference_mode(False):
            return fn(*args, **kwargs)

    return wrapper
