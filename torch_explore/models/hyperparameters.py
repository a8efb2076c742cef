"""The hyperparameter types of every surrogate and their versioned JSON file.

:class:`Hyperparameters` gathers what the explorer's surrogates need (the GP's Matérn kernel,
the SVR's ``C`` and ``epsilon``, the BKI length and variance); the trainer
(:mod:`torch_explore.training`) fits them and :func:`save_hyperparameters` /
:func:`load_hyperparameters` write and read them. File versions: version 2 records the GP's
``prior_mean``; a version-1 file (written before the prior mean could be zero) still loads,
with the constant mean it holds, and a :class:`LegacyHyperparameterWarning` naming the file
says so once per file.
"""

from __future__ import annotations

import functools
import json
import math
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Protocol, runtime_checkable

from torch_explore.exceptions import ConfigurationError, HyperparameterFileError
from torch_explore.models.base import MaternHyperparameters, check_positive_setting

__all__ = [
    "FILE_FORMAT",
    "FILE_VERSION",
    "FOV_TOLERANCE_DEGREES",
    "PACKAGED_FIELDS_OF_VIEW",
    "DefaultHyperparametersWarning",
    "FitRecord",
    "Hyperparameters",
    "LegacyHyperparameterWarning",
    "default_hyperparameters",
    "load_hyperparameters",
    "save_hyperparameters",
]


FILE_FORMAT = "torch_explore.hyperparameters"


#: Version 2 records the GP's prior mean; version 1 files (constant mean) still load.
FILE_VERSION = 2


_READABLE_VERSIONS = (1, 2)


_WARNED: set[str] = set()


@runtime_checkable
class FitRecord(Protocol):
    """A fit's result as :func:`save_hyperparameters` saves it: the hyperparameters, and its
    diagnostics as a JSON-ready dict."""

    hyperparameters: Hyperparameters

    def fit_record(self, command: str) -> dict:
        """The fit's diagnostics (and ``command``, for provenance), JSON-ready."""
        ...


class LegacyHyperparameterWarning(UserWarning):
    """A version-1 hyperparameter file was loaded: its GP keeps the constant prior mean it was
    fitted with, unlike eq. (4)'s zero mean; refit with ``torch-explore fit``."""


@dataclass(frozen=True)
class Hyperparameters:
    """Everything the explorer's surrogates need: the GP's kernel, the SVR's C and epsilon,
    and the BKI surrogate's sparse-kernel length and sample variance (and its heading length
    over poses)."""

    gp: MaternHyperparameters = field(default_factory=MaternHyperparameters)
    svr_C: float = 10.0  # noqa: N815 (the SVR's C, as everywhere)
    svr_epsilon: float = 0.1
    bki_lengthscale: float = 0.5
    bki_variance: float = 25.0
    bki_heading_lengthscale: float | None = None

    def __post_init__(self) -> None:
        for name in ("bki_lengthscale", "bki_variance"):
            check_positive_setting(name, getattr(self, name))
        if self.bki_heading_lengthscale is not None:
            check_positive_setting("bki_heading_lengthscale", self.bki_heading_lengthscale)


def save_hyperparameters(
    path: str | Path, result: Hyperparameters | FitRecord, command: str = ""
) -> None:
    """Write a versioned JSON hyperparameter file.

    Args:
        path: the file to write.
        result: bare :class:`Hyperparameters`, or a fit's result that carries them with its
            diagnostics (a :class:`FitRecord`, such as the trainer's
            :class:`~torch_explore.training.FitResult`: its ``fit_record`` is saved too).
        command: the command that produced it, recorded for provenance.

    Raises:
        ConfigurationError: ``result`` holds no :class:`Hyperparameters`.
    """
    hp = result if isinstance(result, Hyperparameters) else getattr(result, "hyperparameters", None)
    if not isinstance(hp, Hyperparameters):
        raise ConfigurationError(
            f"result must be Hyperparameters or a fit result holding them, got "
            f"{type(result).__name__}"
        )
    doc: dict = {
        "format": FILE_FORMAT,
        "version": FILE_VERSION,
        "gp": hp.gp.to_dict(),
        "svr": {"C": hp.svr_C, "epsilon": hp.svr_epsilon},
        "bki": {
            "lengthscale": hp.bki_lengthscale,
            "variance": hp.bki_variance,
            **(
                {}
                if hp.bki_heading_lengthscale is None
                else {"heading_lengthscale": hp.bki_heading_lengthscale}
            ),
        },
    }
    if not isinstance(result, Hyperparameters):
        doc["fit"] = result.fit_record(command)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")


def load_hyperparameters(path: str | Path) -> Hyperparameters:
    """Read a hyperparameter file written by :func:`save_hyperparameters`.

    Raises:
        HyperparameterFileError: the file is missing, unreadable, not JSON (e.g. truncated),
            of another format or version, or holds missing or invalid values (an unknown
            ``prior_mean`` among them); the message names the file and the problem.

    Warns:
        LegacyHyperparameterWarning: once per file, when a version-1 file is loaded (its GP
            keeps its constant prior mean).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise HyperparameterFileError(f"{p}: not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise HyperparameterFileError(
            f"{p}: cannot read the hyperparameter file ({err.strerror or err})"
        ) from None
    try:
        doc = json.loads(text)
    except RecursionError:
        raise HyperparameterFileError(
            f"{p}: JSON nested too deeply to be a hyperparameter file"
        ) from None
    except json.JSONDecodeError as err:
        raise HyperparameterFileError(
            f"{p}: not valid JSON (truncated or corrupted?): {err}"
        ) from None
    if not isinstance(doc, dict) or doc.get("format") != FILE_FORMAT:
        raise HyperparameterFileError(
            f"{p}: not a torch_explore hyperparameter file (format must be {FILE_FORMAT!r})"
        )
    version = doc.get("version")
    if isinstance(version, bool) or version not in _READABLE_VERSIONS:
        raise HyperparameterFileError(
            f"{p}: unsupported version {version!r} "
            f"(this library reads versions {', '.join(map(str, _READABLE_VERSIONS))})"
        )
    try:
        gp = doc["gp"]
        svr = doc["svr"]
        # version 1 predates the zero prior mean: every such file has a constant mean
        prior = "constant" if version == 1 else gp["prior_mean"]
        heading = gp.get("heading_lengthscale")  # optional: fits over poses (x, y, theta)
        hp = MaternHyperparameters(
            nu=float(gp["nu"]), lengthscale=float(gp["lengthscale"]),
            outputscale=float(gp["outputscale"]), noise=float(gp["noise"]),
            mean=float(gp["mean"]), prior_mean=prior,
            heading_lengthscale=None if heading is None else float(heading),
        )  # fmt: skip
        c, eps = float(svr["C"]), float(svr["epsilon"])
        bki = doc.get("bki", {})  # optional: files without it get the documented defaults
        if not isinstance(bki, dict):
            raise HyperparameterFileError(f"{p}: bki must be a mapping, got {bki!r}")
        bki_ls = float(bki.get("lengthscale", Hyperparameters.bki_lengthscale))
        bki_var = float(bki.get("variance", Hyperparameters.bki_variance))
        bki_hl = bki.get("heading_lengthscale")
        bki_hl = None if bki_hl is None else float(bki_hl)
    except KeyError as err:
        raise HyperparameterFileError(f"{p}: missing key {err}") from None
    except ConfigurationError as err:
        raise HyperparameterFileError(f"{p}: invalid gp hyperparameters: {err}") from None
    except (TypeError, ValueError) as err:
        raise HyperparameterFileError(f"{p}: invalid value ({err})") from None
    if not (math.isfinite(c) and c > 0 and math.isfinite(eps) and eps >= 0):
        raise HyperparameterFileError(f"{p}: svr C must be > 0 and epsilon >= 0, got {c}, {eps}")
    key = str(p.resolve())
    if version == 1 and key not in _WARNED:
        _WARNED.add(key)
        warnings.warn(
            f"{p}: a version-1 hyperparameter file; its GP keeps the constant prior mean of "
            f"{hp.mean:g} bits it was fitted with (eq. 4 of the paper, and this library's "
            "default since version 2, is a zero mean): refit with `torch-explore fit`",
            LegacyHyperparameterWarning,
            stacklevel=2,
        )
    try:
        return Hyperparameters(hp, c, eps, bki_ls, bki_var, bki_hl)
    except ConfigurationError as err:
        raise HyperparameterFileError(f"{p}: invalid bki hyperparameters: {err}") from None


#: The packaged hyperparameter files by the field of view, in degrees, of the sensor they were
#: fitted with (each by ``torch-explore fit`` on the trainer's maps, with the paper's 1 m range
#: at 5 cm cells; the file records its command).
PACKAGED_FIELDS_OF_VIEW = {
    360: "hyperparameters.json",
    270: "hyperparameters_fov270.json",
    240: "hyperparameters_fov240.json",
    180: "hyperparameters_fov180.json",
    90: "hyperparameters_fov90.json",
}
#: A packaged fit farther than this from the sensor's field of view is used with a
#: :class:`DefaultHyperparametersWarning`.
FOV_TOLERANCE_DEGREES = 30.0


class DefaultHyperparametersWarning(UserWarning):
    """No packaged fit is close to the sensor's field of view: the nearest one is used (fit
    your own with ``torch-explore fit --fov``)."""


def default_hyperparameters(fov: float | None = None) -> Hyperparameters:
    """The hyperparameters shipped with the package for a sensor's field of view.

    Args:
        fov: the field of view in radians (None: all around, 2 pi). The packaged fit of the
            nearest field of view (:data:`PACKAGED_FIELDS_OF_VIEW`) is returned: 360 degrees
            for a full circle (the paper's sensor), with a heading length scale for the
            others, so the GP and SVR over poses ``(x, y, theta)`` run on any scanner without
            a fit of one's own; farther than :data:`FOV_TOLERANCE_DEGREES` from every fit
            with a :class:`DefaultHyperparametersWarning`.

    Example:
        >>> default_hyperparameters().gp.heading_lengthscale is None  # the 360-degree fit
        True
        >>> default_hyperparameters(math.pi).gp.heading_lengthscale > 0  # a 180-degree one
        True
    """
    degrees = 360.0 if fov is None else math.degrees(float(fov))
    nearest = min(PACKAGED_FIELDS_OF_VIEW, key=lambda d: (abs(d - degrees), -d))
    if abs(nearest - degrees) > FOV_TOLERANCE_DEGREES:
        warnings.warn(
            f"no packaged hyperparameters are within {FOV_TOLERANCE_DEGREES:g} degrees of a "
            f"{degrees:g}-degree field of view: using the {nearest}-degree fit (fit your own "
            f"with `torch-explore fit --fov {degrees:.0f} --headings 8`)",
            DefaultHyperparametersWarning,
            stacklevel=2,
        )
    name = PACKAGED_FIELDS_OF_VIEW[nearest]
    return _packaged(name)


@functools.lru_cache(maxsize=8)
def _packaged(name: str) -> Hyperparameters:
    """A packaged file, read once (a frozen value)."""
    with resources.as_file(resources.files("torch_explore") / "data" / name) as f:
        return load_hyperparameters(f)
