"""Physical parameters of the cart-pole plant.

Defaults are the paper's Table 1 (Hu et al., Appl. Sci. 2023, 13, 7594) with the force limit and track
of the MathWorks example it builds on. Choices of ours (a uniform rod pole, no pivot friction, ten
RK4 substeps) are marked as such in the field docs; ``docs/task.md`` explains each.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from invpend.errors import ParameterError, is_real, is_whole, shown

POLE_INERTIA_KINDS = ("rod", "point")

COULOMB_SPEED = 0.01
"""v_c in m/s: the cart speed at which the smooth Coulomb friction reaches tanh(1) = 76 % of F_c. Small
against the swing-up's speeds (about 1 m/s), large enough for RK4 at 2 ms (F_c/v_c over the cart's mass
stays far inside its stability region for F_c up to a few N)."""

CONTROL_PERIOD = 0.02
"""Ts: the paper's control period, 20 ms with zero-order hold (MathWorks example): the default of
:attr:`PlantParams.control_period`, which every loop reads."""

__all__ = ["CONTROL_PERIOD", "COULOMB_SPEED", "POLE_INERTIA_KINDS", "ParameterError", "PlantParams", "centroid_inertia",
           "field_names", "motor_terms"]


MAX_SUBSTEPS = 1000
"""The most RK4 substeps a control period takes: 20 us at 20 ms, far finer than any rig needs; more only costs time."""
BOUNDS = {
    "cart_mass": (1e-12, 1e4, "kg"), "pole_mass": (1e-12, 1e4, "kg"), "pole_half_length": (1e-3, 100.0, "m"),
    "gravity": (1e-3, 1e3, "m/s^2"), "force_limit": (1e-3, 1e6, "N"), "coulomb_speed": (1e-6, 10.0, "m/s"),
    "control_period": (1e-4, 0.5, "s"),
}
"""The ranges beyond which a plant's number does harm rather than describe a rig (a mass of 1e-300 kg makes the LQR's
Riccati equation singular): far wider than any real cart-pole's."""


@dataclass(frozen=True)
class PlantParams:
    """Parameters of the cart-pole. Lengths in m, masses in kg, forces in N."""

    cart_mass: float = 0.46
    """Cart mass M (Table 1)."""
    pole_mass: float = 0.2
    """Pole mass m (Table 1)."""
    pole_half_length: float = 0.25
    """Distance l from the hinge to the pole's centroid (Table 1)."""
    cart_friction: float = 0.08
    """Viscous friction b on the cart, force -b*x_dot in N*s/m (Table 1)."""
    pivot_friction: float = 0.0
    """Viscous friction b_p at the hinge, torque -b_p*theta_dot in N*m*s. *Ours*: none by default."""
    gravity: float = 9.81
    """Gravitational acceleration g in m/s^2 (Table 1)."""
    force_limit: float = 15.0
    """The controller's force is saturated to +-force_limit (MathWorks example)."""
    track_limit: float = 3.5
    """The cart must stay within |x| <= track_limit (paper, section 4.1). The one home of this number:
    the task's termination, the evaluation and the drawing all read it from here."""
    pole_inertia: str = "rod"
    """'rod': uniform rod of length 2l, inertia m*l^2/3 about its centroid (*ours*); 'point': inertia 0."""
    substeps: int = 10
    """RK4 substeps per control period (*ours*: 10 substeps of 2 ms at Ts = 20 ms)."""
    control_period: float = CONTROL_PERIOD
    """Ts in s: the rig's controller reads its sensors and sends a command every period, and the command is held
    until the next (zero-order hold). A fact of the rig (its real-time loop's period), read by every loop: the rig's
    step, the task's steps per episode, the agents' exploration noise, the classical controllers, the exported
    policies. Default :data:`CONTROL_PERIOD`, the paper's 20 ms."""
    coulomb_friction: float = 0.0
    """Dry friction F_c on the cart in N, force -F_c*tanh(x_dot/v_c) with v_c = :attr:`coulomb_speed`
    (a smooth sign, after Andersson, Söderberg and Björklund 2007; no stiction). Real rails: up to about 1 N.
    The sign turns each time the cart's speed crosses zero, which RK4 resolves with shorter steps: against
    an independent integrator over 10 s, 3.6e-3 at the default 10 substeps, 9.1e-6 at 40
    (``tests/rig/test_plant.py``). *Ours*: none by default."""
    coulomb_speed: float = COULOMB_SPEED
    """v_c in m/s, how sharply the dry friction turns with the cart's speed (:attr:`coulomb_friction`): the smaller,
    the nearer a true sign, which a rail that sticks is. ``invpend identify`` fits it: MuJoCo's sticking friction
    fits at the fit's sharpest, 0.001 (its lower bound; the interval reaching 0.004). RK4 resolves it down to about
    ``F_c h / (2.5 M)`` (h the substep); sharper, the cart chatters about zero speed where it should stand still.
    Default :data:`COULOMB_SPEED`."""
    actuator_lag: float = 0.0
    """Time constant in s of a first-order actuator: the force follows the saturated command with this lag
    (motor and amplifier; up to about 50 ms on a DC-motor-driven cart). *Ours*: none by default."""
    force_deadband: float = 0.0
    """Commands with |u| below this many N give no force, larger ones lose it (Simulink's Dead Zone block:
    static friction in the motor and gear). Below ``force_limit``. *Ours*: none by default."""
    x_resolution: float = 0.0
    """The cart's encoder: metres per count, x measured as the nearest count (0: x exact). A rig's linear
    encoder or a motor encoder through pinion and gear gives about 1e-5 to 1e-4 m. *Ours*: exact by default."""
    theta_counts: float = math.inf
    """The pole's encoder: counts per revolution, theta measured as the nearest count (inf: theta exact).
    Rigs use 1,024 to 4,096 (quadrature of 256 to 1,024 lines). With either encoder set, every controller
    sees velocities estimated from the measured positions (:mod:`invpend.rig.sensing`). *Ours*: exact by default."""

    motor_torque_constant: float = 0.0
    """A voltage-driven DC motor drives the cart (as on Quanser's IP02): its torque constant K_t in N*m/A, which is
    also its back-EMF constant in V*s/rad. 0 (the default): no motor, the force follows the command. With a motor the
    amplifier gives the voltage V = command / k_f, k_f = K_g K_t / (R_m r) the motor's force per volt at stall,
    limited to +-``motor_voltage_limit``, and the back-EMF takes k_f K_g K_t / r times the cart's speed off the force:
    F = k_f V - (K_g^2 K_t^2 / (R_m r^2)) x_dot. IP02: 7.68e-3. *Ours*: no motor by default."""
    motor_resistance: float = 2.6
    """The motor's armature resistance R_m in ohm (IP02: 2.6)."""
    motor_gear_ratio: float = 3.71
    """The gear ratio K_g between motor and pinion (IP02: 3.71)."""
    motor_pinion_radius: float = 6.35e-3
    """The radius r in m of the pinion on the rack (IP02: 6.35e-3)."""
    motor_voltage_limit: float = 12.0
    """The amplifier's voltage limit in V (IP02: 12)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "pole_inertia":
                if value not in POLE_INERTIA_KINDS:
                    raise ParameterError(
                        f"pole_inertia must be one of {', '.join(POLE_INERTIA_KINDS)}, got {shown(value)}"
                    )
                continue
            if f.name == "substeps":
                if not is_whole(value, 1, MAX_SUBSTEPS):
                    raise ParameterError(f"substeps must be a whole number from 1 to {MAX_SUBSTEPS}, "
                                         f"got {shown(value)}")
                object.__setattr__(self, f.name, int(value))
                continue
            if not is_real(value):
                raise ParameterError(f"{f.name} must be a number, got {shown(value)}")
            if not math.isfinite(value) and not (f.name == "theta_counts" and value == math.inf):
                raise ParameterError(f"{f.name} must be finite, got {shown(value)}")
            object.__setattr__(self, f.name, float(value))  # a numpy scalar too: a plain float from here on
        self._check_ranges()

    def _check_ranges(self) -> None:
        for name in ("cart_mass", "pole_mass", "pole_half_length", "gravity", "force_limit", "track_limit",
                     "coulomb_speed", "control_period"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"{name} must be positive, got {shown(getattr(self, name))}")
        for name, (low, high, unit) in BOUNDS.items():
            if not low <= getattr(self, name) <= high:
                raise ParameterError(f"{name} must be from {low:g} to {high:g} {unit}, "
                                     f"got {shown(getattr(self, name))}")
        if not (self.theta_counts == math.inf or (self.theta_counts >= 1 and self.theta_counts.is_integer())):
            raise ParameterError(f"theta_counts must be positive and whole (counts per revolution; inf for an exact "
                                 f"angle), got {shown(self.theta_counts)}")
        for name in ("motor_resistance", "motor_gear_ratio", "motor_pinion_radius", "motor_voltage_limit"):
            if getattr(self, name) <= 0:
                raise ParameterError(f"{name} must be positive, got {shown(getattr(self, name))}")
        for name in ("cart_friction", "pivot_friction", "coulomb_friction", "actuator_lag", "force_deadband",
                     "x_resolution", "motor_torque_constant"):
            if getattr(self, name) < 0:
                raise ParameterError(f"{name} must not be negative, got {shown(getattr(self, name))}")
        if self.force_deadband >= self.force_limit:
            raise ParameterError(f"force_deadband ({self.force_deadband:g} N) must be below force_limit "
                                 f"({self.force_limit:g} N): no command could move the cart")

    @property
    def has_motor(self) -> bool:
        """A voltage-driven DC motor drives the cart (:attr:`motor_torque_constant` > 0)."""
        return self.motor_torque_constant > 0

    @property
    def max_force(self) -> float:
        """The largest force the actuator gives in N: ``force_limit``, or with a motor the lesser of it and the
        voltage limit's force (:func:`motor_terms`). A normalised action of +-1 commands it (the task's
        transition, a policy file's scale)."""
        if not self.has_motor:
            return self.force_limit
        per_volt, _ = motor_terms(self.motor_torque_constant, self.motor_resistance, self.motor_gear_ratio,
                                  self.motor_pinion_radius)
        return min(self.force_limit, per_volt * self.motor_voltage_limit)

    @property
    def has_encoders(self) -> bool:
        """x or theta is measured by an encoder that quantises it (and velocities are then estimated)."""
        return self.x_resolution > 0 or self.theta_counts != math.inf

    @property
    def pole_centroid_inertia(self) -> float:
        """J_c, the pole's inertia about its centroid in kg*m^2."""
        return centroid_inertia(self.pole_inertia, self.pole_mass, self.pole_half_length)

    def replace(self, **changes: Any) -> PlantParams:
        """A copy with some fields changed; unknown names raise :class:`ParameterError`."""
        unknown = set(changes) - set(field_names())
        if unknown:
            raise ParameterError(f"unknown plant parameter {sorted(unknown)[0]!r}; known: {', '.join(field_names())}")
        return dataclasses.replace(self, **changes)

    def with_assignments(self, assignments: list[str]) -> PlantParams:
        """Apply ``NAME=VALUE`` strings (as from ``--set``), parsing each value by its field's type; a name given
        twice is refused (which one was meant?)."""
        changes: dict[str, Any] = {}
        for text in assignments:
            name, sep, raw = text.partition("=")
            name, raw = name.strip(), raw.strip()
            if not sep or not name or not raw:
                raise ParameterError(f"expected NAME=VALUE, got {shown(text)}")
            if name in changes:
                raise ParameterError(f"{name} is given twice; give it once")
            if name not in field_names():
                raise ParameterError(f"unknown plant parameter {name!r}; known: {', '.join(field_names())}")
            if name == "pole_inertia":
                changes[name] = raw
            elif name == "substeps":
                try:
                    changes[name] = int(raw)
                except ValueError:
                    raise ParameterError(f"substeps must be a whole number, got {shown(raw)}") from None
            else:
                try:
                    changes[name] = float(raw)
                except ValueError:
                    raise ParameterError(f"{name} must be a number, got {shown(raw)}") from None
        return self.replace(**changes)


def motor_terms(torque_constant: Any, resistance: Any, gear_ratio: Any, pinion_radius: Any) -> tuple[Any, Any]:
    """(k_f, b_m) of a voltage-driven DC motor on the cart: its force per volt at stall, K_g K_t / (R_m r) in N/V,
    and the back-EMF's damping of the cart, k_f K_g K_t / r in N*s/m. Plain arithmetic, so the values may be JAX
    values drawn inside a compiled episode."""
    per_volt = gear_ratio * torque_constant / (resistance * pinion_radius)
    return per_volt, per_volt * gear_ratio * torque_constant / pinion_radius


def centroid_inertia(kind: str, mass: Any, half_length: Any) -> Any:
    """J_c of a pole of ``kind`` ('rod': a uniform rod of length 2l, m*l^2/3; 'point': 0); plain arithmetic,
    so ``mass`` and ``half_length`` may be JAX values drawn inside a compiled episode."""
    return 0.0 * mass if kind == "point" else mass * half_length**2 / 3.0


def field_names() -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(PlantParams))

