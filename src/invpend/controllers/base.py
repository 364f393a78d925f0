"""The interface every controller follows: ``reset()``, then a force from the time and the state."""

from __future__ import annotations

import numpy as np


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

    def __call__(self, t: float, state: np.ndarray) -> float:
        raise NotImplementedError


class OpenLoop(Controller):
    """Replays a fixed sequence of forces, one per control step; zero after the sequence ends."""

    name = "open-loop"

    def __init__(self, forces: np.ndarray, dt: float = 0.02):
        self.forces = np.asarray(forces, dtype=np.float64)
        self.dt = dt

    def __call__(self, t, state):
        k = int(round(t / self.dt))
        return float(self.forces[k]) if k < len(self.forces) else 0.0
