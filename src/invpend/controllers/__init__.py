"""Classical controllers behind one interface (:class:`Controller`): the paper's PID, LQR, energy swing-up."""

from invpend.controllers.base import Controller, OpenLoop
from invpend.controllers.lqr import LQR, EnergySwingUp, lqr_gain
from invpend.controllers.pid import DualLoopPID, PIDGains

__all__ = ["Controller", "OpenLoop", "DualLoopPID", "PIDGains", "LQR", "EnergySwingUp", "lqr_gain"]
