"""Closed-loop simulation of any controller on the rig: :func:`simulate` gives a :class:`Trajectory`, which
:mod:`invpend.evaluation.metrics` measures."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from invpend.controllers.base import Controller, as_controller
from invpend.envs.task import off_track
from invpend.errors import InvalidValue, is_real, shown
from invpend.host.files import atomic_write
from invpend.rig import scalar
from invpend.rig import step as rig
from invpend.rig.disturbances import Disturbance, NoDisturbance, pulse_onsets
from invpend.rig.params import PlantParams
from invpend.rig.sensing import estimates_for

EXPERIMENTS = ("white-noise", "pulse")
"""The paper's two experiments (section 4.2), 10 s each: Simulink's band-limited white noise on the
cart, and a pulse train of 1 N from 5 s on."""
EXPERIMENT_DURATION = 10.0

CSV_COLUMNS = ("t", "x", "x_dot", "theta", "theta_dot", "force", "disturbance")


@dataclass
class Trajectory:
    """A closed-loop run: ``states[k]`` at ``t[k] = k*dt``; ``force[k]`` and ``disturbance[k]`` act
    during the step that follows sample k (the last row's are NaN: nothing follows it)."""

    t: np.ndarray
    states: np.ndarray
    force: np.ndarray
    disturbance: np.ndarray
    pulse_onsets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    track_limit: float = PlantParams.track_limit

    def rows(self) -> np.ndarray:
        """The ``invpend simulate`` CSV table: columns :data:`CSV_COLUMNS`."""
        return np.column_stack([self.t, self.states, self.force, self.disturbance])

    def save_csv(self, path: str | Path) -> None:
        """The trajectory as CSV, written atomically: a failed write leaves the old file or none, never part of one."""
        atomic_write(Path(path), lambda f: np.savetxt(f, self.rows(), delimiter=",", header=",".join(CSV_COLUMNS),
                                                      comments="", fmt="%.10g"))

    @classmethod
    def load_csv(cls, path: str | Path, track_limit: float = PlantParams.track_limit,
                 onsets: Sequence[float] = ()) -> Trajectory:
        data = np.genfromtxt(path, delimiter=",", names=True)
        return cls(
            t=data["t"],
            states=np.column_stack([data["x"], data["x_dot"], data["theta"], data["theta_dot"]]),
            force=data["force"],
            disturbance=data["disturbance"],
            pulse_onsets=np.asarray(onsets, dtype=np.float64),
            track_limit=track_limit,
        )


MAX_DURATION = 3600.0
"""The longest run :func:`simulate` takes, in s: an hour of a rig, 180,000 steps at 20 ms (a few MB); a longer one
asks for memory in proportion, and nothing it measures needs it."""


def _checked(controller: Any, params: Any, duration: Any) -> Controller:
    """:func:`simulate`'s arguments checked at its door, each refused in one line naming it: the controller as a
    :class:`Controller`."""
    controller = as_controller(controller)
    if not isinstance(params, PlantParams):
        raise InvalidValue(f"params must be a PlantParams, got {shown(params)}")
    period = getattr(controller, "control_period", None)
    if period is not None and not math.isclose(period, params.control_period, rel_tol=1e-9):
        raise InvalidValue(f"the controller acts every {period * 1000:g} ms and the plant's control period is "
                           f"{params.control_period * 1000:g} ms: simulate it on a plant of its period "
                           f"(PlantParams(control_period={period:g}))")
    if not (is_real(duration) and math.isfinite(duration) and 0 < duration <= MAX_DURATION):
        raise InvalidValue(f"duration must be from 0 to {MAX_DURATION:g} s, got {shown(duration)}")
    return controller


def simulate(
    controller: Controller | Callable[[float, np.ndarray], float],
    params: PlantParams = PlantParams(),
    disturbance: Disturbance | None = None,
    initial_state: Sequence[float] | np.ndarray = (0.0, 0.0, math.pi, 0.0),
    duration: float = 10.0,
    rng: np.random.Generator | None = None,
    stop_off_track: bool = False,
    estimate: bool | None = None,
) -> Trajectory:
    """Run ``controller`` on the plant for ``duration`` seconds, every control period of the plant
    (:attr:`~invpend.rig.params.PlantParams.control_period`).

    :param controller: a :class:`~invpend.controllers.base.Controller`, or a function ``force(t, state)`` in N; one
        that acts at its own period (a trained policy) must be run on a plant of that period
    :param stop_off_track: end the run on the first sample with |x| > track limit (the RL episode's
        termination); by default the run continues so that every experiment has the same length.
    :param estimate: the controller sees encoder positions and velocities estimated from them
        (:mod:`invpend.rig.sensing`); by default when the plant has an encoder or the controller is a policy
        trained so

    The rig is stepped in floats (:data:`invpend.rig.scalar.FLOAT`, as the Gymnasium environment steps it) and the
    controller is called with a numpy state: the classical laws then run in numpy, and a run imports no JAX.
    """
    controller = _checked(controller, params, duration)
    if estimate is None:
        estimate = estimates_for(controller, params)
    disturbance = disturbance if disturbance is not None else NoDisturbance()
    dt = params.control_period
    n = int(round(duration / dt))
    dist = np.asarray(disturbance.forces(n, dt, rng), dtype=np.float64)
    states, forces, last = _run(controller, params, np.asarray(initial_state, dtype=np.float64), dist, estimate,
                                stop_off_track)
    return Trajectory(t=np.arange(last + 1) * dt, states=states[: last + 1], force=forces[: last + 1],
                      disturbance=np.append(dist[:last], np.nan), pulse_onsets=pulse_onsets(disturbance, duration),
                      track_limit=params.track_limit)


def _run(controller: Controller, params: PlantParams, start: np.ndarray, dist: np.ndarray, estimate: bool,
         stop_off_track: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """(the states, the forces that acted, the last step run) of ``controller`` stepped every period of the rig in
    floats under the disturbance ``dist`` (one force a period)."""
    n, dt = len(dist), params.control_period
    states = np.full((n + 1, 4), np.nan)
    forces = np.full(n + 1, np.nan)
    states[0] = start
    controller.reset()
    rig_params, wiring = scalar.float_rig(params)
    wiring = dataclasses.replace(wiring, estimate=estimate)
    backend = scalar.FLOAT
    state = rig.at_rest(states[0], rig_params, wiring, backend)
    last = n
    for k in range(n):
        state, reading = rig.read(state, rig_params, wiring)
        u = float(controller(k * dt, reading))
        if not math.isfinite(u):
            raise InvalidValue(f"controller {controller.name} returned a non-finite force at t = {k * dt:g} s")
        state = rig.drive(state, u, rig_params, wiring, dist[k], backend)
        forces[k] = float(state.applied)
        states[k + 1] = state.plant
        if stop_off_track and off_track(states[k + 1, 0], params.track_limit):
            last = k + 1
            break
    return states, forces, last
