"""Exceptions for user mistakes.

Every error a user can cause (a malformed scenario, a log with missing columns, motion too
poor for a calibration) raises a subclass of :class:`AsvsimError`. Its message is one line
that names what is wrong and where; the CLI prints it and exits 2, never a traceback.
"""

from __future__ import annotations


class AsvsimError(Exception):
    """Base class of every error caused by bad input."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class ScenarioError(AsvsimError):
    """A scenario file is malformed, has an unknown key, a wrong type or an out-of-range value."""


class LogFormatError(AsvsimError):
    """A survey log or truth file lacks columns, has NaNs or cannot be parsed."""


class CalibrationError(AsvsimError):
    """The data cannot support the requested calibration (too few samples, poor motion)."""


class MappingError(AsvsimError):
    """A map cannot be made from the given samples."""


class FieldModelError(AsvsimError):
    """A reference-field request is outside what the model supports."""
