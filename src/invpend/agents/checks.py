"""The checks of every hyperparameter dataclass (:func:`check_fields`) and the ranges they share: the layer under the
agents' hyperparameters (:mod:`invpend.agents.config`)."""

from __future__ import annotations

import dataclasses

import numpy as np

from invpend.errors import InvalidValue, is_whole

__all__ = ["MAX_TRANSITIONS", "MAX_WIDTH", "check_fields", "non_negative", "positive", "whole_at_least", "whole_in"]


def positive(v):
    return v > 0


def non_negative(v):
    return v >= 0


MAX_TRANSITIONS = 10_000_000
"""The most transitions a pool holds: about 0.6 GB of float32 for the paper's observation; more asks for memory a
laptop has not."""
MAX_WIDTH = 4096
"""The widest hidden layer a network takes."""


def whole_in(low: int, high: int) -> tuple:
    """A range for :func:`check_fields`: a whole number (not a bool) from ``low`` to ``high``, and its words."""
    return (lambda v: is_whole(v, low, high), f"a whole number from {low} to {high:,}")


def whole_at_least(low: int):
    """A predicate for :func:`check_fields`: a whole number (not a bool) >= ``low``."""
    return lambda v: is_whole(v, low)


def check_fields(obj, ranges: dict, choices: dict | None = None) -> None:
    """:class:`~invpend.errors.InvalidValue` naming the first field of ``obj`` outside its range (``ranges``: name ->
    (predicate, its words)) or not one of its ``choices``: the one check of every hyperparameter dataclass."""
    for f in dataclasses.fields(obj):  # numpy's numbers stand for Python's (a config file writes Python's)
        value = getattr(obj, f.name)
        if isinstance(value, (np.integer, np.floating)) and not isinstance(value, np.bool_):
            object.__setattr__(obj, f.name, value.item())
    for name, (ok, rule) in ranges.items():
        if not ok(getattr(obj, name)):
            raise InvalidValue(f"{name} must be {rule}, got {getattr(obj, name)!r}")
    for name, options in (choices or {}).items():
        if getattr(obj, name) not in options:
            raise InvalidValue(f"{name} must be one of {', '.join(map(repr, options))}, got {getattr(obj, name)!r}")
