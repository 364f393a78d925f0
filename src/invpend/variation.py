"""How the simulated plant may differ from its model: which quantities can vary, their ranges, a plant
drawn at random inside a compiled function, and the closed loop under those differences.

A variable is a plant parameter (``pole_mass``, ``cart_friction``, ``coulomb_friction``, the actuator's
``actuator_lag`` and ``force_deadband``, ...) or one of two imperfections of real
hardware that the model does not have: ``obs_noise``, Gaussian noise of this standard deviation on every
measured state variable, and ``action_delay``, whole control steps between the controller's output and
the force (0 to :data:`MAX_DELAY`). ``force_limit`` is the actuator's limit; the controller still believes
its nominal one. A range is ``NAME=LO:HI``; LO and HI of a plant parameter may end in ``x`` for multiples
of the nominal value (``pole_mass=0.5x:2x``).

Used by the robustness maps (a grid of fixed variations, :mod:`invpend.robustness`) and by domain
randomisation (a variation drawn afresh for each training episode, :mod:`invpend.training`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

from invpend._jax import jax, jnp
from invpend.actuator import actuate
from invpend.errors import InvalidValue, ParameterError
from invpend.params import PlantParams
from invpend.plant import PlantConstants, array_namespace, constants, step
from invpend.sensing import with_estimator

IMPERFECTIONS = ("obs_noise", "action_delay")
MAX_DELAY = 3
PLANT_VARIABLES = tuple(f.name for f in dataclasses.fields(PlantParams) if f.name not in ("pole_inertia", "substeps"))
VARIABLES = PLANT_VARIABLES + IMPERFECTIONS


def parse_range(text: str, nominal: PlantParams = PlantParams(), form: str = "NAME=LO:HI") -> tuple[str, float, float]:
    """``NAME=LO:HI`` as (name, lo, hi) in absolute units; bad input raises :class:`~invpend.errors.InvalidValue`
    (its message shows ``form``)."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    parts = spec.split(":")
    if not sep or len(parts) != 2:
        raise InvalidValue(f"expected {form}, got {text!r}")
    if name not in VARIABLES:
        raise InvalidValue(f"unknown variable {name!r}; choose from {', '.join(VARIABLES)}")
    lo, hi = (_bound(p, name, nominal) for p in parts)
    if not lo < hi:
        raise InvalidValue(f"{name}: LO must be below HI, got {lo:g} and {hi:g}")
    if name == "action_delay" and (lo < 0 or hi > MAX_DELAY):
        raise InvalidValue(f"action_delay must be within 0 to {MAX_DELAY} steps")
    if name == "obs_noise" and lo < 0:
        raise InvalidValue("obs_noise must not be negative")
    if name in PLANT_VARIABLES:
        for v in (lo, hi):
            try:
                nominal.replace(**{name: float(v)})
            except ParameterError as e:
                raise InvalidValue(f"{name}: {e}") from None
    return name, lo, hi


def _bound(text: str, name: str, nominal: PlantParams) -> float:
    text = text.strip()
    scaled = text.endswith("x")
    try:
        value = float(text[:-1] if scaled else text)
    except ValueError:
        raise InvalidValue(f"{name}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidValue(f"{name}: bounds must be finite, got {text!r}")
    if scaled:
        if name not in PLANT_VARIABLES:
            raise InvalidValue(f"{name}: only a plant parameter can be scaled (x)")
        value *= getattr(nominal, name)
    return value


class Variation(NamedTuple):
    """One plant as simulated, a pytree (stack several to vmap over them)."""

    constants: PlantConstants
    track_limit: jax.Array
    obs_noise: jax.Array
    """Standard deviation of the noise on each measured state variable."""
    delay: jax.Array
    """Whole control steps between a command and its force."""


def fixed(values: dict, nominal: PlantParams = PlantParams()) -> Variation:
    """The variation that sets each named variable of ``values`` (the others nominal), as numpy values (see
    :func:`invpend.plant.constants`)."""
    plant = {k: v for k, v in values.items() if k in PLANT_VARIABLES}
    xp, real = array_namespace(values)
    delay = values.get("action_delay", 0)
    return Variation(constants(nominal, **plant), xp.asarray(plant.get("track_limit", nominal.track_limit), real),
                     xp.asarray(values.get("obs_noise", 0.0), real), xp.int32(xp.round(delay)))


def draw(ranges: tuple[tuple[str, float, float], ...], key, nominal: PlantParams = PlantParams()) -> Variation:
    """A variation with each variable of ``ranges`` drawn uniformly from its range (a delay uniformly from the
    whole steps in it), as JAX values: callable inside a compiled function, a new plant per key."""
    values = {}
    for (name, lo, hi), k in zip(ranges, jax.random.split(key, max(len(ranges), 1)), strict=False):
        if name == "action_delay":
            values[name] = jax.random.randint(k, (), math.ceil(lo), math.floor(hi) + 1)
        else:
            values[name] = jax.random.uniform(k, (), float, lo, hi)
    return fixed(values, nominal)


def measure(state, v: Variation, key):
    """The state as a sensor with the variation's noise reads it."""
    return state + v.obs_noise * jax.random.normal(key, (4,), float)


def delay_line(pending, command, v: Variation):
    """Push ``command`` into the line of the last :data:`MAX_DELAY` + 1 commands (newest first) and return the
    new line and the command that acts now, the one of ``v.delay`` steps ago."""
    pending = jnp.concatenate([jnp.reshape(command, (1,)), pending[:-1]])
    return pending, pending[v.delay]


def empty_delay_line():
    return jnp.zeros(MAX_DELAY + 1, float)


def closed_loop(law, memory0, start, disturbance, v: Variation, key, substeps: int, estimate: bool = False):
    """One closed loop of ``law(memory, measured state) -> (memory, force)`` on the plant ``v`` from ``start``,
    with ``disturbance`` (N, one value per control step): the states (steps + 1, 4). Pure, for ``vmap``.

    :param key: draws the sensor noise; None for a batch in which no plant has any: the draws are most of the
        cost of a small policy's loop beside its network.
    :param estimate: the law sees encoder positions and velocities estimated from them
        (:mod:`invpend.sensing`) instead of the state
    """
    steps = disturbance.shape[0]
    if key is not None:  # one draw for the whole run rather than a key per step
        noise = v.obs_noise * jax.random.normal(key, (steps, 4), float)
    else:
        noise = jnp.zeros((steps, 4), float)

    if estimate:
        law, memory0 = with_estimator(law, memory0, start, v.constants)

    def tick(carry, inputs):
        s, memory, pending, motor = carry
        f_dist, e = inputs
        memory, u = law(memory, s + e)
        pending, acting = delay_line(pending, u, v)
        motor, force = actuate(motor, acting, v.constants)
        s2, _ = step(s, force, f_dist, v.constants, substeps)
        return (s2, memory, pending, motor), s2

    s0 = jnp.asarray(start, float)
    at_rest = jnp.zeros((), s0.dtype)
    _, states = jax.lax.scan(tick, (s0, memory0, empty_delay_line(), at_rest), (disturbance, noise))
    return jnp.concatenate([s0[None], states])
