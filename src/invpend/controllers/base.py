"""The interface every controller follows: ``reset()``, then a force from the time and the state."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from invpend.errors import InvalidValue
from invpend.rig.params import CONTROL_PERIOD

Law = Callable[[Any, Any], tuple[Any, Any]]
"""A controller's law, ``(memory, state) -> (memory, force)`` (:class:`LawController`)."""


class Controller:
    """A state-feedback controller acting every control period.

    Call :meth:`reset` before an episode, then ``force = controller(t, state)`` once per step, with
    ``state = (x, x_dot, theta, theta_dot)`` (theta not wrapped). The force is in N; the plant
    saturates it to its force limit, and controllers saturate it themselves too, so that their
    internal state (the PID's integrals) sees the force actually applied.
    """

    name = "controller"

    def reset(self) -> None:
        """Clear any internal state (integrators, phase of a switching law)."""

    def __call__(self, t: float, state: ArrayLike) -> float:
        raise NotImplementedError


class LawController(Controller):
    """A controller whose law is one pure function, ``law(memory, state) -> (memory, force)``, written over the
    array namespace of its state (:func:`invpend._jax.namespace`): the same code runs here step by step in numpy,
    with no JAX to import or compile, and, traced by JAX and batched with ``vmap`` over plants, in the compiled
    closed loops (:mod:`invpend.evaluation.robustness`, a training run's warm-up).

    Subclasses give :meth:`law` and :meth:`initial_memory` (the integrators, the catch flag, ...).
    """

    def law(self) -> Law:
        """The pure function ``(memory, state) -> (memory, force in N)``; state is (x, x_dot, theta, theta_dot)."""
        raise NotImplementedError

    def initial_memory(self) -> Any:
        """The law's memory at the start of a run (a pytree of numpy arrays)."""
        return np.float64(0.0)

    def reset(self) -> None:
        self._memory = self.initial_memory()

    def __call__(self, t: float, state: ArrayLike) -> float:
        if not hasattr(self, "_step"):
            self._step = self.law()
        if not hasattr(self, "_memory"):
            self.reset()
        self._memory, force = self._step(self._memory, np.asarray(state, dtype=np.float64))
        return float(force)


class OpenLoop(Controller):
    """Replays a fixed sequence of forces, one per control step; zero after the sequence ends."""

    name = "open-loop"

    def __init__(self, forces: np.ndarray, dt: float = CONTROL_PERIOD):
        self.forces = np.asarray(forces, dtype=np.float64)
        self.dt = dt

    @classmethod
    def from_csv(cls, path: str | Path) -> OpenLoop:
        """The forces of :func:`read_forces`."""
        return cls(read_forces(path))

    def __call__(self, t: float, state: ArrayLike) -> float:
        k = int(round(t / self.dt))
        return float(self.forces[k]) if k < len(self.forces) else 0.0


def read_forces(path: str | Path) -> np.ndarray:
    """The ``force`` column of a CSV file, one row per control step, as a float array.

    :raises InvalidValue: with a one-line reason for a missing, unreadable or malformed file
    """
    try:
        with open(path, newline="") as f:
            reader = csv.DictReader(f)
            names = [n.strip() for n in reader.fieldnames or []]
            if "force" not in names:
                raise InvalidValue(f"forces file {path} has no 'force' column")
            key = (reader.fieldnames or [])[names.index("force")]
            values = [_force_value(path, line, row.get(key)) for line, row in enumerate(reader, start=2)]
    except FileNotFoundError:
        raise InvalidValue(f"forces file {path} does not exist") from None
    except IsADirectoryError:
        raise InvalidValue(f"forces file {path} is a directory") from None
    except UnicodeDecodeError:
        raise InvalidValue(f"forces file {path} is not a text CSV file") from None
    except csv.Error as e:
        raise InvalidValue(f"forces file {path} is malformed: {e}") from None
    if not values:
        raise InvalidValue(f"forces file {path} has no rows")
    return np.asarray(values)


def _force_value(path: str | Path, line: int, raw: str | None) -> float:
    raw = (raw or "").strip()
    try:
        value = float(raw)
    except ValueError:
        raise InvalidValue(f"forces file {path} line {line}: {raw!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValue(f"forces file {path} line {line}: force must be finite, got {raw}")
    return value
