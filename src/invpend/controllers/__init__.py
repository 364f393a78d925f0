"""Controllers behind one interface (:class:`Controller`): the paper's PID, LQR, energy swing-up, a
trained policy, and an open loop; :mod:`~invpend.controllers.registry` makes them by name.

The names below load their modules on first use, so that the registry (and the command line's help built
from it) is light to import."""

import importlib

_HOMES = {"Controller": "base", "OpenLoop": "base", "read_forces": "base", "LQR": "lqr", "EnergySwingUp": "lqr",
          "lqr_gain": "lqr", "DualLoopPID": "pid", "PIDGains": "pid"}

__all__ = ["Controller", "OpenLoop", "DualLoopPID", "PIDGains", "LQR", "EnergySwingUp", "lqr_gain", "read_forces"]


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(importlib.import_module(f"invpend.controllers.{_HOMES[name]}"), name)
    raise AttributeError(f"module 'invpend.controllers' has no attribute {name!r}")
