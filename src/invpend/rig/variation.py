"""How the simulated plant may differ from its model: which quantities can vary, their ranges, a plant
drawn at random inside a compiled function, and the closed loop under those differences.

A variable is a plant parameter (``pole_mass``, ``cart_friction``, ``coulomb_friction``, the actuator's
``actuator_lag`` and ``force_deadband``, ...) or one of two imperfections of real
hardware that the model does not have: ``obs_noise``, Gaussian noise of this standard deviation on every
measured state variable, and ``action_delay``, whole control steps between the controller's output and
the force (0 to :data:`MAX_DELAY`). ``force_limit`` is the actuator's limit; the controller still believes
its nominal one. A range is ``NAME=LO:HI``; LO and HI of a plant parameter may end in ``x`` for multiples
of the nominal value (``pole_mass=0.5x:2x``).

Used by the robustness maps (a grid of fixed variations, :mod:`invpend.evaluation.robustness`) and by domain
randomisation (a variation drawn afresh for each training episode, :mod:`invpend.training`).
"""

from __future__ import annotations

import dataclasses
import itertools
import math

from invpend._jax import jax, jnp
from invpend.errors import InvalidValue, ParameterError, shown
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.plant import array_namespace, constants
from invpend.rig.step import MAX_DELAY, RigParams

IMPERFECTIONS = ("obs_noise", "action_delay")
PLANT_VARIABLES = tuple(f.name for f in dataclasses.fields(PlantParams)
                        if f.name not in ("pole_inertia", "substeps", "control_period"))
"""The plant's parameters a range may vary; its kind of pole, substeps and control period are the loop's shape."""
VARIABLES = PLANT_VARIABLES + IMPERFECTIONS


WHOLE = {"action_delay": "control periods", "theta_counts": "counts a revolution"}
"""The quantities that vary in whole units: a range of them has whole ends."""


def parse_range(text: str, nominal: PlantParams = PlantParams(), form: str = "NAME=LO:HI") -> tuple[str, float, float]:
    """``NAME=LO:HI`` as (name, lo, hi) in absolute units; bad input raises :class:`~invpend.errors.InvalidValue`
    (its message shows ``form``)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    parts = spec.split(":")
    if not sep or len(parts) != 2:
        raise InvalidValue(f"expected {form}, got {shown(text)}")
    if name not in VARIABLES:
        raise InvalidValue(f"unknown variable {name!r}; choose from {', '.join(VARIABLES)}")
    lo, hi = (_bound(p, name, nominal) for p in parts)
    if not lo < hi:
        raise InvalidValue(f"{name}: LO must be below HI, got {lo:g} and {hi:g}")
    if name == "action_delay" and (lo < 0 or hi > MAX_DELAY):
        raise InvalidValue(f"action_delay must be within 0 to {MAX_DELAY} steps")
    if name in WHOLE and not all(float(v).is_integer() for v in (lo, hi)):
        raise InvalidValue(f"{name} counts whole {WHOLE[name]}: its range's ends must be whole numbers, got "
                           f"{lo:g} and {hi:g}")
    if name == "obs_noise" and lo < 0:
        raise InvalidValue("obs_noise must not be negative")
    if name in PLANT_VARIABLES:
        for v in (lo, hi):
            try:
                nominal.replace(**{name: float(v)})
            except ParameterError as e:
                raise InvalidValue(f"{name}: {e}") from None
    return name, lo, hi


def check_box(bounds: dict, nominal: PlantParams = PlantParams()) -> None:
    """Every plant in the box of ``bounds`` (name -> (lo, hi): ranges drawn from or a grid's axes) is one that
    :class:`~invpend.rig.params.PlantParams` accepts. Each bound is checked alone by :func:`parse_range`; a relation
    between parameters (the dead zone below the force limit) is monotone in each, so the box's corners decide it.
    :class:`~invpend.errors.InvalidValue` names the corner that fails."""
    names = [name for name in bounds if name in PLANT_VARIABLES]
    for corner in itertools.product(*(bounds[name] for name in names)):
        point = dict(zip(names, (float(v) for v in corner), strict=True))
        try:
            nominal.replace(**point)
        except ParameterError as e:
            where = ", ".join(f"{k}={v:g}" for k, v in point.items())
            raise InvalidValue(f"the ranges hold a plant that cannot be ({where}): {e}") from None


def _bound(text: str, name: str, nominal: PlantParams) -> float:
    text = text.strip()
    scaled = text.endswith("x")
    try:
        value = float(text[:-1] if scaled else text)
    except ValueError:
        raise InvalidValue(f"{name}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValue(f"{name}: bounds must be finite, got {shown(text)}")
    if scaled:
        if name not in PLANT_VARIABLES:
            raise InvalidValue(f"{name}: only a plant parameter can be scaled (x)")
        value *= getattr(nominal, name)
    return value


def fixed(values: dict, nominal: PlantParams = PlantParams()) -> RigParams:
    """The variation that sets each named variable of ``values`` (the others nominal), as numpy values (see
    :func:`invpend.rig.plant.constants`)."""
    plant = {k: v for k, v in values.items() if k in PLANT_VARIABLES}
    xp, real = array_namespace(values)
    delay = values.get("action_delay", 0)
    return RigParams(constants(nominal, **plant), xp.asarray(plant.get("track_limit", nominal.track_limit), real),
                     xp.asarray(values.get("obs_noise", 0.0), real), xp.int32(xp.round(delay)))


def draw(ranges: tuple[tuple[str, float, float], ...], key, nominal: PlantParams = PlantParams()) -> RigParams:
    """A variation with each variable of ``ranges`` drawn uniformly from its range (a delay uniformly from the
    whole steps in it), as JAX values: callable inside a compiled function, a new plant per key."""
    values = {}
    for (name, lo, hi), k in zip(ranges, jax.random.split(key, max(len(ranges), 1)), strict=False):
        if name == "action_delay":
            values[name] = jax.random.randint(k, (), math.ceil(lo), math.floor(hi) + 1)
        else:
            values[name] = jax.random.uniform(k, (), float, lo, hi)
    return fixed(values, nominal)


def closed_loop(law, memory0, start, disturbance, v: RigParams, key, nominal: PlantParams, estimate: bool = False):
    """One closed loop of ``law(memory, reading) -> (memory, force)`` on the rig ``v`` from ``start``, with
    ``disturbance`` (N, one value per control step): the states (steps + 1, 4). Pure, for ``vmap``.

    :param nominal: the plant whose substeps and control period the loop takes (``v`` may vary its other numbers)

    :param key: draws the sensor noise, one draw for the whole run; None for a batch in which no rig has any:
        the draws are most of the cost of a small policy's loop beside its network.
    :param estimate: the law reads encoder positions and velocities estimated from them
        (:mod:`invpend.rig.sensing`) instead of the state
    """
    steps = disturbance.shape[0]
    if key is not None:
        noise = rig.sensor_noise(key, v, (steps, 4))
    else:
        noise = jnp.zeros((steps, 4), float)
    wiring = rig.Wiring.of(nominal, delayed=True, estimate=estimate)

    def tick(carry, inputs):
        state, memory = carry
        f_dist, e = inputs
        state, reading = rig.read(state, v, wiring, e)
        memory, u = law(memory, reading)
        state = rig.drive(state, u, v, wiring, f_dist)
        return (state, memory), state.plant

    state0 = rig.at_rest(start, v, wiring)
    _, states = jax.lax.scan(tick, (state0, memory0), (disturbance, noise))
    return jnp.concatenate([state0.plant[None], states])
