"""Controllers behind one interface (:class:`Controller`): the paper's PID, LQR, energy swing-up, a
trained policy, and an open loop; :mod:`~invpend.controllers.registry` makes them by name."""

from invpend.controllers.base import Controller, OpenLoop, read_forces
from invpend.controllers.lqr import LQR, EnergySwingUp, lqr_gain
from invpend.controllers.pid import DualLoopPID, PIDGains

__all__ = ["Controller", "OpenLoop", "DualLoopPID", "PIDGains", "LQR", "EnergySwingUp", "lqr_gain", "read_forces"]
