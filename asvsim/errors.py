"""Every exception and warning class of asvsim, in one module (as python-control does).

Every error a user can cause (a malformed scenario, a log with missing columns, motion too
poor for a calibration, an estimator used before it is fitted) raises a subclass of
:class:`AsvsimError`, itself a :class:`ValueError`, so ``except ValueError`` catches it as a
scikit-learn user expects. Its message is one line that names what is wrong and where; the
CLI prints it and exits 2, never a traceback.

Warnings derive from :class:`AsvsimWarning` and are issued with a ``stacklevel`` that points
at the caller's line, not at asvsim's internals.
"""

from __future__ import annotations


class AsvsimError(ValueError):
    """Base class of every error caused by bad input."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class ScenarioError(AsvsimError):
    """A scenario file is malformed, has an unknown key, a wrong type or an out-of-range value."""


class ConfigError(AsvsimError):
    """A parameter of a model (sensor, navigation filter, world) is of the wrong shape or range."""


class LogFormatError(AsvsimError):
    """A survey log or truth file lacks columns, has NaNs or cannot be parsed."""


class CalibrationError(AsvsimError):
    """The data cannot support the requested calibration (too few samples, poor motion)."""


class MappingError(AsvsimError):
    """A map cannot be made from the given samples."""


class FieldModelError(AsvsimError):
    """A reference-field request is outside what the model supports."""


class ModelValidityError(FieldModelError):
    """A date outside a core-field model's validity interval.

    ``str(exc)`` is the library's message; ``problem`` is its first part (date, model,
    interval) without advice, so a command can append advice naming its own flags.
    """

    def __init__(self, problem: str, advice: str) -> None:
        super().__init__(f"{problem}; {advice}")
        self.problem = " ".join(str(problem).split())


class OutputError(AsvsimError):
    """An output folder cannot be written: it is a file, lies under one, is not writable, holds
    an input, or is a non-empty folder not written by asvsim (without ``--force``)."""


class NotFittedError(AsvsimError, AttributeError):
    """An estimator (calibrator, gridder) was used before ``fit``.

    Also an :class:`AttributeError`, as scikit-learn's ``NotFittedError`` is, so code that
    probes ``hasattr(est, "W_")``-style attributes keeps working.
    """


class DesignError(AsvsimError):
    """A requested control design cannot be realised (negative gains, bad model)."""


class TuningError(AsvsimError):
    """Bad tuning request (unknown objective or method, too small a budget)."""


class TrainingError(AsvsimError):
    """Bad training request (unknown env id or algorithm, too small a budget or population),
    or a folder that holds no trained policy."""


class SweepError(AsvsimError):
    """A sweep cannot start or continue (bad --param syntax, unreachable scheduler, an
    output folder holding a different sweep)."""


class ReportError(AsvsimError):
    """A report input folder is missing or is not an asvsim output folder."""


class AsvsimWarning(UserWarning):
    """Base class of asvsim's warnings."""


class CalibrationWarning(AsvsimWarning):
    """A calibration ran but the data limit what it can see (poor coverage, weak directions)."""


def caller_stacklevel() -> int:
    """The ``stacklevel`` for :func:`warnings.warn` that points at the first frame outside
    asvsim: the user's line that called into the package (call it where ``warn`` is called)."""
    import os
    import sys

    package = os.path.dirname(os.path.abspath(__file__)) + os.sep
    frame, level = sys._getframe(1), 1
    while frame is not None and os.path.abspath(frame.f_code.co_filename).startswith(package):
        frame, level = frame.f_back, level + 1
    return level


# -- mission files and deliverables (issue #14: QGC .plan / WPL, GeoTIFF, Geosoft XYZ) -------------
class MissionFileError(ScenarioError):
    """A mission plan file (QGroundControl .plan, QGC WPL 110) is malformed or holds a command
    asvsim cannot fly; the message names the file, the item or line and the command."""


class ExportError(AsvsimError):
    """A deliverable cannot be written from the given input (no map.nc, an irregular grid, a
    CSV without positions or channels, an unusable line_id)."""


class MissionFileWarning(AsvsimWarning):
    """A mission file's items were skipped or simplified (camera commands, later speed changes)."""


# -- stream and autopilot-log import (#14) --------------------------------------------------------
class StreamError(LogFormatError):
    """A sensor stream or an autopilot log cannot be imported: a bad or missing column, times
    that do not increase, no time overlap between the streams, a message the log lacks, or
    the optional reader (pymavlink) not installed."""


# -- diurnal correction (issue #15, items 2-3) ------------------------------------------------------
class BaseStationError(AsvsimError):
    """A base-station record cannot correct a survey: it does not cover the survey's times,
    its times are not on a clock the survey's can be matched to, or it holds no usable data."""


# --- survey processing (#15: lines, crossovers, levelling, quality control) ---
class LevellingError(AsvsimError):
    """A levelling or quality-control request cannot be met (unknown model, missing heading or
    time for the model, arrays of mismatched lengths)."""


# --- #18 hardening (environments) ---
class EnvError(AsvsimError):
    """Bad input to a gymnasium environment at run time: an action that is not finite real
    numbers of the action space's shape, unknown reset options, num_envs < 1."""
