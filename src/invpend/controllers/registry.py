"""Controllers by name, as the command line and the experiments name them, and where each starts."""

from __future__ import annotations

import numpy as np

from invpend.controllers.base import Controller, OpenLoop
from invpend.controllers.lqr import LQR, EnergySwingUp
from invpend.controllers.onnx_policy import OnnxController
from invpend.controllers.pid import DualLoopPID
from invpend.controllers.policy import load_policy_controller
from invpend.errors import InvalidValue
from invpend.params import PlantParams

CONTROLLERS = ("pid", "lqr", "energy-lqr", "open-loop")
"""The built-in controllers; ``policy:DIR`` names a trained actor, ``onnx:FILE`` an exported one."""
STARTS_UPRIGHT = ("pid", "lqr")
"""Linear balance controllers start upright (as the paper starts its PID); the others start hanging."""


def check_name(name: str) -> str:
    """``name`` if it names a controller, else :class:`~invpend.errors.InvalidValue`."""
    if name in CONTROLLERS or name.startswith(("policy:", "onnx:")):
        return name
    raise InvalidValue(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}, policy:DIR or onnx:FILE")


def default_initial(name: str) -> str:
    """Where an experiment with ``name`` starts: 'upright' for the linear balance controllers, else 'hanging'."""
    return "upright" if name in STARTS_UPRIGHT else "hanging"


def make_controller(name: str, params: PlantParams = PlantParams(), forces: np.ndarray | None = None) -> Controller:
    """The controller ``name`` for the plant ``params``.

    :param name: one of :data:`CONTROLLERS`, ``policy:DIR`` (the policy saved in a run folder; ``policy:DIR/NAME.npz``
        for another it kept) or
        ``onnx:FILE`` (an exported policy, run by onnxruntime)
    :param forces: the open loop's forces, one per control step
    """
    check_name(name)
    if name == "pid":
        return DualLoopPID(force_limit=params.force_limit)
    if name == "lqr":
        return LQR(params)
    if name == "energy-lqr":
        return EnergySwingUp(params)
    if name == "open-loop":
        if forces is None:
            raise InvalidValue("the open-loop controller needs forces")
        return OpenLoop(forces)
    if name.startswith("onnx:"):
        return OnnxController(name.split(":", 1)[1])
    return load_policy_controller(name.split(":", 1)[1], params)
