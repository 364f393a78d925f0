"""The interface every controller follows: ``reset()``, then a force from the time and the state."""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from invpend.envs.task import observed_state
from invpend.errors import InvalidValue, shown
from invpend.host.files import not_a_regular_file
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

    def predict(self, observation: ArrayLike, state: Any = None, episode_start: ArrayLike | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The actions for the environment's observations, as Stable-Baselines3's ``predict``: ``(actions, None)``
        in [-1, 1]. Every feedback law and trained policy of invpend gives it (:class:`LawController`); a controller
        that acts on the time (an open loop) cannot, and says so."""
        raise NotImplementedError(f"{type(self).__name__} acts on the time as well as the state: step it with "
                                  f"controller(t, state), or run it with invpend.simulate")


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
        self._memories: list | None = None

    def __call__(self, t: float, state: ArrayLike) -> float:
        if not hasattr(self, "_step"):
            self._step = self.law()
        if not hasattr(self, "_memory"):
            self.reset()
        self._memory, force = self._step(self._memory, np.asarray(state, dtype=np.float64))
        return float(force)

    def full_force(self) -> float:
        """The force in N of a normalised action of 1: the largest its plant's actuator gives (the plant it was
        designed for, ``self.params``; a law without one says its own)."""
        params = getattr(self, "params", None)
        if params is None:
            raise NotImplementedError(f"{type(self).__name__} has no plant: give it full_force()")
        return float(params.max_force)

    def predict(self, observation: ArrayLike, state: Any = None, episode_start: ArrayLike | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The law's actions for the environment's observations, as Stable-Baselines3's ``predict`` (so that its
        ``evaluate_policy`` takes a classical controller): ``(actions, None)``, the force as a share of
        :meth:`full_force`, in [-1, 1].

        :param observation: one observation ``(5,)`` or a batch ``(n, 5)``
            (:data:`~invpend.envs.task.OBSERVATION`); each row keeps its own memory (a PID's integrals, a swing-up's
            catch), cleared where ``episode_start`` is true, or by :meth:`reset`
        """
        obs = np.asarray(observation, dtype=np.float64)
        rows = obs.reshape(-1, obs.shape[-1]) if obs.ndim else obs.reshape(1, 1)
        if obs.ndim not in (1, 2) or rows.shape[1] != 5:
            raise InvalidValue(f"predict takes observations of shape (5,) or (n, 5), got shape {obs.shape}")
        if not hasattr(self, "_step"):
            self._step = self.law()
        memories = getattr(self, "_memories", None)
        if memories is None or len(memories) != len(rows):
            memories = [self.initial_memory() for _ in rows]
        if episode_start is not None:
            for row in np.flatnonzero(np.asarray(episode_start, dtype=bool).reshape(-1)):
                memories[int(row)] = self.initial_memory()
        states = observed_state(rows)
        forces = np.empty(len(rows))
        for i, s in enumerate(states):
            memories[i], force = self._step(memories[i], s)
            forces[i] = float(force)
        self._memories = memories
        actions = np.clip(forces / self.full_force(), -1.0, 1.0).astype(np.float32)
        return (actions.reshape(-1, 1) if obs.ndim == 2 else actions.reshape(1)), None


class FunctionController(Controller):
    """A plain function ``force(t, state)`` (N) as a :class:`Controller`, without memory to reset."""

    def __init__(self, function: Callable[[float, Any], float]):
        self.function = function
        self.name = getattr(function, "__name__", "function")

    def __call__(self, t: float, state: ArrayLike) -> float:
        return self.function(t, state)


def as_controller(controller: Any, where: str = "controller") -> Controller:
    """``controller`` as a :class:`Controller`: one already, or a function ``force(t, state)`` wrapped; anything
    else refused in one line (:class:`~invpend.errors.InvalidValue`), as is a function that cannot take
    ``(t, state)``."""
    if isinstance(controller, Controller):
        return controller
    if not callable(controller):
        raise InvalidValue(f"{where} must be a Controller or a function force(t, state), got {shown(controller)}")
    import inspect

    try:
        inspect.signature(controller).bind(0.0, np.zeros(4))
    except TypeError:
        raise InvalidValue(f"{where} {getattr(controller, '__name__', controller)!r} must take (t, state): a "
                           f"time in s and the state (x, x_dot, theta, theta_dot)") from None
    except ValueError:  # a builtin without a signature: called as it is
        pass
    return FunctionController(controller)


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


def read_forces(path: str | Path, period: float | None = None) -> np.ndarray:
    """The ``force`` column of a CSV file, one row per control step, as a float array.

    :param period: the control period in s that plays it: a ``t`` column (s), where the file has one, must step
        by it, for the forces are played one a period, not at their time stamps
    :raises InvalidValue: with a one-line reason for a missing, unreadable or malformed file
    """
    why = not_a_regular_file(path)
    if why:
        raise InvalidValue(f"forces file {path} {why}")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            names = [n.strip() for n in reader.fieldnames or []]
            if "force" not in names:
                raise InvalidValue(f"forces file {path} has no 'force' column")
            key = (reader.fieldnames or [])[names.index("force")]
            t_key = (reader.fieldnames or [])[names.index("t")] if "t" in names and period is not None else None
            rows = list(enumerate(reader, start=2))
            values = [_force_value(path, line, row.get(key)) for line, row in rows]
            stamps = [_force_value(path, line, row.get(t_key), "t") for line, row in rows] if t_key else []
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
    if period is not None and len(stamps) > 1:
        gap = float(np.median(np.diff(stamps)))
        if not math.isclose(gap, period, rel_tol=0.05):
            raise InvalidValue(f"forces file {path}: its rows are {gap * 1000:g} ms apart (its t column) and the "
                               f"rig acts every {period * 1000:g} ms: resample the forces to the rig's period, or "
                               f"drop the t column to play one a period")
    return np.asarray(values)


def _force_value(path: str | Path, line: int, raw: str | None, column: str = "force") -> float:
    raw = (raw or "").strip()
    try:
        value = float(raw)
    except ValueError:
        raise InvalidValue(f"forces file {path} line {line}: {raw!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValue(f"forces file {path} line {line}: {column} must be finite, got {raw}")
    return value
