"""The exception hierarchy of torch_explore.

Every error the library raises on purpose is a :class:`TorchExploreError`. The subclasses also
derive from the matching built-in exception (``ValueError``, ``TypeError``, ``OSError``) so that
code written against the standard library's conventions keeps working.

Messages name the argument, what was expected and what was given, for example
``InvalidShapeError: poses must be *B x N x 2, got 3 x 7``.
"""

from __future__ import annotations

__all__ = [
    "TorchExploreError",
    "InvalidShapeError",
    "InvalidDtypeError",
    "InvalidValueError",
    "OutOfMapError",
    "MapFileError",
    "ConfigurationError",
    "RecordingFileError",
    "HyperparameterFileError",
    "FitConvergenceWarning",
]


class TorchExploreError(Exception):
    """Base class of every error raised by torch_explore."""


class InvalidShapeError(TorchExploreError, ValueError):
    """A tensor argument has the wrong number of dimensions or the wrong sizes."""


class InvalidDtypeError(TorchExploreError, TypeError):
    """A tensor argument has the wrong dtype (for example a float map where bool is required)."""


class InvalidValueError(TorchExploreError, ValueError):
    """An argument has a forbidden value: NaN or inf, a non-positive resolution, a bad range."""


class OutOfMapError(InvalidValueError):
    """A position lies outside the map it is used with."""


class MapFileError(TorchExploreError, OSError):
    """A map file (ROS YAML or image) is missing, unreadable or malformed."""


class RecordingFileError(MapFileError):
    """A recording (a ROS bag, a CARMEN log) is missing, unreadable or malformed (the reading
    library's own error, where there is one, is its cause)."""


class ConfigurationError(TorchExploreError, ValueError):
    """A configuration dataclass was built with inconsistent or out-of-range parameters."""


class HyperparameterFileError(TorchExploreError, ValueError):
    """A hyperparameter file is missing, truncated, malformed or of an unknown version."""


class FitConvergenceWarning(UserWarning):
    """A hyperparameter fit stopped at its iteration cap before its loss converged."""
