"""The errors a user can cause: bad input, a corrupt file, a run folder that is not one.

Every such error derives from :class:`InvpendError`; the ``invpend`` command turns these, and only
these, into a one-line message with exit code 2, so that a bug still shows its traceback. Errors about
a value also derive from :class:`ValueError`, as Python's own do.
"""

import math
import numbers
from typing import Any

import numpy as np


class InvpendError(Exception):
    """Something the user can fix: reported as one line by the command line."""


class InvalidValue(InvpendError, ValueError):
    """A value is unknown, out of range, of the wrong type, or not finite."""


class ParameterError(InvalidValue):
    """A plant parameter is missing, unknown, non-finite or non-physical."""


class ConfigError(InvalidValue):
    """A configuration file is unreadable, has an unknown key or a bad value."""


class CheckpointError(InvpendError):
    """A checkpoint is missing, corrupt, or belongs to another configuration."""


class PolicyError(InvpendError):
    """A policy folder is missing, or its files are corrupt."""


class WriteError(InvpendError):
    """A file could not be written (a full disk, a folder made read-only under a run): nothing half-written is left."""

    def __init__(self, message: str, errno: int | None = None):
        super().__init__(message)
        self.errno = errno


class UsageError(InvpendError):
    """A command line that cannot be carried out (conflicting flags, a folder that cannot be written)."""


def is_real(value: object) -> bool:
    """``value`` is a real number (not a bool; a numpy scalar is one)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def is_whole(value: object, low: int = 0, high: int | None = None) -> bool:
    """``value`` is a whole number (not a bool; a numpy integer is one) in [low, high]."""
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        return False
    whole = int(value)
    return whole >= low and (high is None or whole <= high)


def truth(name: str, value: Any) -> bool:
    """``value`` if it is a bool (a numpy bool is one), else :class:`InvalidValue` naming ``name``: a string
    ``'false'`` is not false."""
    if not isinstance(value, (bool, np.bool_)):
        raise InvalidValue(f"{name} must be True or False, got {shown(value)}")
    return bool(value)


def whole_number(name: str, value: Any, low: int = 0, high: int | None = None) -> int:
    """``value`` if it is a whole number (not a bool) in [low, high], else :class:`InvalidValue` naming ``name``."""
    if not is_whole(value, low, high):
        within = f">= {low}" if high is None else f"from {low} to {high}"
        raise InvalidValue(f"{name} must be a whole number {within}, got {shown(value)}")
    return int(value)


def real_number(name: str, value: Any, low: float = 0.0) -> float:
    """``value`` as a float if it is a finite number (not a bool) >= low, else :class:`InvalidValue` naming ``name``."""
    if not is_real(value) or not (math.isfinite(float(value)) and float(value) >= low):
        raise InvalidValue(f"{name} must be a finite number >= {low:g}, got {shown(value)}")
    return float(value)


SHOWN = 60
"""The most characters of a value an error message echoes."""


def shown(value: Any, limit: int = SHOWN) -> str:
    """``repr(value)`` cut to ``limit`` characters: an error is one line, never a whole row or list echoed."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def typed_value(name: str, value: Any, default: Any) -> Any:
    """``value`` in the type of ``default`` (a tuple from a list, a float from an int), else :class:`ConfigError`
    naming ``name``: what a value from a TOML file must be to stand where ``default`` stands."""
    if isinstance(default, tuple):
        return tuple(value) if isinstance(value, list) else value
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if isinstance(default, bool) != isinstance(value, bool) or (
        not isinstance(default, bool) and type(default) in (int, str) and type(value) is not type(default)
    ) or (isinstance(default, float) and not isinstance(value, float)):
        raise ConfigError(f"{name} must be {type(default).__name__}, got {shown(value)}")
    return value
