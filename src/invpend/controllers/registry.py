"""Controllers by name, as the command line and the experiments name them, and where each starts: one
dict, :data:`CONTROLLERS`, from which ``--controller``'s help is built. Light to import (the command line
parses its arguments without JAX): each controller's module loads when one is made."""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

from invpend.errors import InvalidValue, shown
from invpend.rig.params import PlantParams

if TYPE_CHECKING:  # pragma: no cover - the modules load when a controller is made
    import numpy as np
    from numpy.typing import ArrayLike

    from invpend.controllers.base import Controller
    from invpend.rig.rigfile import RigFile


class Registration(NamedTuple):
    summary: str
    """What it is, in a few words (for ``--help``)."""
    start: str
    """Where an experiment with it starts: 'upright' (the linear balance controllers, as the paper starts its
    PID) or 'hanging'."""
    make: Callable[..., Any]
    """``(plant, forces) -> Controller``, importing its module when called."""
    designed: bool = False
    """Designed on the model's masses and length (an LQR's gain, a swing-up's energy): a rig file's log must have
    identified them (:func:`check_design`)."""


def _pid(params: PlantParams, forces: np.ndarray | None) -> Controller:
    from invpend.controllers.pid import DualLoopPID

    return DualLoopPID(force_limit=params.force_limit, dt=params.control_period)


def _lqr(params: PlantParams, forces: np.ndarray | None, sampled: bool = False) -> Controller:
    from invpend.controllers.lqr import LQR

    return LQR(params, sampled=sampled)


def _energy_lqr(params: PlantParams, forces: np.ndarray | None, sampled: bool = False) -> Controller:
    from invpend.controllers.lqr import PAPER_RAIL, EnergySwingUp, RailSwingUp

    # on a rail shorter than the paper's, the swing-up is designed for it (on the model)
    if params.track_limit >= PAPER_RAIL:
        return EnergySwingUp(params, sampled=sampled)
    return RailSwingUp(params, sampled=sampled)


def _open_loop(params: PlantParams, forces: np.ndarray | None) -> Controller:
    from invpend.controllers.base import OpenLoop

    if forces is None:
        raise InvalidValue("the open-loop controller needs forces")
    return OpenLoop(forces, dt=params.control_period)


CONTROLLERS = {
    "pid": Registration("the paper's dual-loop PID, a balance controller", "upright", _pid),
    "lqr": Registration("LQR on the reward's weights, a balance controller", "upright", _lqr, designed=True),
    "energy-lqr": Registration("energy swing-up with an LQR catch (on a rail shorter than the paper's, designed "
                               "for it on the model)", "hanging", _energy_lqr, designed=True),
    "lqrd": Registration("lqr designed at the rig's control period (MATLAB's lqrd), a balance controller", "upright",
                         functools.partial(_lqr, sampled=True), designed=True),
    "energy-lqrd": Registration("energy-lqr with its catch designed at the rig's control period", "hanging",
                                functools.partial(_energy_lqr, sampled=True), designed=True),
    "open-loop": Registration("a forces file replayed", "hanging", _open_loop),
}
"""The built-in controllers; ``policy:DIR`` names a trained actor, ``onnx:FILE`` an exported one."""
PREFIXES = {"policy:DIR": "a trained policy, DIR/NAME.npz for another it kept", "onnx:FILE": "an exported policy"}


def help_text(default: str | None = None) -> str:
    """``--controller``'s help, from :data:`CONTROLLERS` and :data:`PREFIXES`."""
    names = [f"{n}: {r.summary}{' (the default)' if n == default else ''}" for n, r in CONTROLLERS.items()]
    return "; ".join(names + [f"{p}: {what}" for p, what in PREFIXES.items()])


def check_name(name: str) -> str:
    """``name`` if it names a controller, else :class:`~invpend.errors.InvalidValue`."""
    if name in CONTROLLERS or name.startswith(tuple(p.split(":")[0] + ":" for p in PREFIXES)):
        return name
    raise InvalidValue(f"unknown controller {name!r}; choose from {', '.join(CONTROLLERS)}, "
                       f"{' or '.join(PREFIXES)}")


def default_initial(name: str) -> str:
    """Where an experiment with ``name`` starts (:attr:`Registration.start`; a policy starts hanging)."""
    return CONTROLLERS[name].start if name in CONTROLLERS else "hanging"


def make_controller(name: str, params: PlantParams = PlantParams(), forces: ArrayLike | None = None) -> Controller:
    """The controller ``name`` for the plant ``params``.

    :param name: one of :data:`CONTROLLERS`, ``policy:DIR`` (the policy saved in a run folder;
        ``policy:DIR/NAME.npz`` for another it kept) or ``onnx:FILE`` (an exported policy, run by onnxruntime)
    :param forces: the open loop's forces, one per control step
    """
    check_name(name)
    if not isinstance(params, PlantParams):
        raise InvalidValue(f"params must be a PlantParams (a rig file's: invpend.rig.rigfile.load_rig(PATH)"
                           f".plant), got {shown(params)}")
    if name in CONTROLLERS:
        return CONTROLLERS[name].make(params, forces)
    if name.startswith("onnx:"):
        from invpend.controllers.onnx_policy import OnnxController

        return OnnxController(name.split(":", 1)[1])
    from invpend.controllers.policy import load_policy_controller

    return load_policy_controller(name.split(":", 1)[1], params)


DESIGN_NEEDS = ("pole_half_length",)
"""What a model-based design cannot do without (:attr:`Registration.designed`): the pole's length sets its natural
frequency and its unstable mode. A cart's mass left wide by its log (the shared real rig's: its motor's inertia) is
not refused: the rail-aware swing-up holds that rig designed on it."""


def check_design(name: str, rig: RigFile, where: str) -> None:
    """:class:`~invpend.errors.InvalidValue` in one line where the controller ``name`` is designed on the model and
    the rig file ``rig`` (at ``where``) says its log did not identify what the design needs, unless given as a fact:
    a controller designed on a guess of the pole's length is no design of the rig."""
    registration = CONTROLLERS.get(name)
    if registration is None or not registration.designed:
        return
    missing = rig.unidentified(DESIGN_NEEDS)
    if missing:
        raise InvalidValue(f"rig file {where}: its log did not identify {', '.join(missing)}, on which {name} is "
                           f"designed: identify from a log that excites them (invpend excite), or give them as facts "
                           f"(identify --set NAME=VALUE)")
