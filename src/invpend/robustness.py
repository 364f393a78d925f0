"""How far a controller can be trusted on a plant that is not its model: closed loops over a grid of
plant parameters and of hardware imperfections, batched with ``vmap`` (all grid points of one controller
in one compiled call), and maps of where it still holds the pole.

A grid axis is ``NAME=LO:HI:N``: N values from LO to HI. NAME is a plant parameter (``pole_mass``,
``cart_friction``, ...; LO and HI may end in ``x`` for multiples of the nominal value, ``pole_mass=0.5x:2x:16``)
or one of three imperfections of real hardware: ``obs_noise`` (Gaussian noise of this standard deviation
on every measured state variable), ``action_delay`` (whole control steps between the controller's output
and the force, 0 to 3) and ``force_limit`` (the actuator's limit; the controller still believes 15 N).

The controllers are designed for, or trained on, the nominal plant; only the simulated plant changes.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np

from invpend._jax import jax, jnp
from invpend.controllers.base import LawController
from invpend.controllers.registry import default_initial, make_controller
from invpend.disturbances import scenario
from invpend.errors import InvalidValue, ParameterError
from invpend.params import CONTROL_PERIOD, PlantParams
from invpend.plant import PlantConstants, stacked_constants, step
from invpend.task import SUCCESS_WITHIN, balance_start, initial_state, wrap_angle

IMPERFECTIONS = ("obs_noise", "action_delay")
MAX_DELAY = 3
PLANT_AXES = tuple(f.name for f in dataclasses.fields(PlantParams) if f.name not in ("pole_inertia", "substeps"))
SETTLED_FROM = 5.0


@dataclass(frozen=True)
class Axis:
    """One axis of a robustness grid."""

    name: str
    values: tuple[float, ...]

    @property
    def label(self) -> str:
        return self.name


def parse_axis(text: str, nominal: PlantParams = PlantParams()) -> Axis:
    """``NAME=LO:HI:N`` as an :class:`Axis`; bad input raises :class:`~invpend.errors.InvalidValue`."""
    name, sep, spec = text.partition("=")
    name = name.strip()
    if not sep:
        raise InvalidValue(f"expected NAME=LO:HI:N, got {text!r}")
    if name not in PLANT_AXES + IMPERFECTIONS:
        raise InvalidValue(f"unknown grid axis {name!r}; choose from {', '.join(PLANT_AXES + IMPERFECTIONS)}")
    parts = spec.split(":")
    if len(parts) != 3:
        raise InvalidValue(f"expected NAME=LO:HI:N, got {text!r}")
    lo, hi = (_bound(p, name, nominal) for p in parts[:2])
    try:
        n = int(parts[2])
    except ValueError:
        raise InvalidValue(f"{name}: N must be a whole number, got {parts[2]!r}") from None
    if n < 2:
        raise InvalidValue(f"{name}: N must be at least 2, got {n}")
    if not lo < hi:
        raise InvalidValue(f"{name}: LO must be below HI, got {lo:g} and {hi:g}")
    _check_range(name, lo, hi, nominal)
    values = np.linspace(lo, hi, n)
    if name == "action_delay":
        values = np.unique(np.round(values)).astype(float)
    return Axis(name, tuple(float(v) for v in values))


def _check_range(name: str, lo: float, hi: float, nominal: PlantParams) -> None:
    if name == "action_delay" and (lo < 0 or hi > MAX_DELAY):
        raise InvalidValue(f"action_delay must be within 0 to {MAX_DELAY} steps")
    if name == "obs_noise" and lo < 0:
        raise InvalidValue("obs_noise must not be negative")
    if name in PLANT_AXES:
        for v in (lo, hi):
            try:
                nominal.replace(**{name: float(v)})
            except ParameterError as e:
                raise InvalidValue(f"grid axis {name}: {e}") from None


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
        if name not in PLANT_AXES:
            raise InvalidValue(f"{name}: only a plant parameter can be scaled (x)")
        value *= getattr(nominal, name)
    return value


def grid_points(axes: list[Axis]) -> list[dict]:
    """Every point of the grid, as {axis name: value}."""
    names = [a.name for a in axes]
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(a.values for a in axes))]


def _plants(points: list[dict], nominal: PlantParams) -> tuple[PlantConstants, np.ndarray]:
    plants = [nominal.replace(**{k: v for k, v in p.items() if k in PLANT_AXES}) for p in points]
    return stacked_constants(plants), np.array([p.track_limit for p in plants])


def batched_closed_loop(controller: LawController, points: list[dict], disturbance_forces: np.ndarray, start,
                        nominal: PlantParams = PlantParams(), seed: int = 0) -> np.ndarray:
    """The closed loop of ``controller`` on every grid point at once: states (points, steps + 1, 4).

    One compiled ``lax.scan`` over the steps, ``vmap`` over the points: the plant's constants, the
    measurement noise (seeded per point) and the delay differ per point; the disturbance is shared.
    """
    law = controller.law()
    memory0 = controller.initial_memory()
    consts, _ = _plants(points, nominal)
    noise = jnp.asarray([p.get("obs_noise", 0.0) for p in points])
    delay = jnp.asarray([int(p.get("action_delay", 0)) for p in points])
    keys = jax.random.split(jax.random.PRNGKey(seed), len(points))
    dist = jnp.asarray(disturbance_forces, jnp.float64)
    s0 = jnp.asarray(start, jnp.float64)

    def one(c, sigma, d, key):
        def tick(carry, inputs):
            s, memory, pending = carry
            f_dist, k = inputs
            measured = s + sigma * jax.random.normal(k, (4,), jnp.float64)
            memory, u = law(memory, measured)
            pending = jnp.concatenate([u[None], pending[:-1]])  # pending[i]: the command of i steps ago
            s2, _ = step(s, pending[d], f_dist, c, nominal.substeps)
            return (s2, memory, pending), s2

        steps = jax.random.split(key, dist.shape[0])
        _, states = jax.lax.scan(tick, (s0, memory0, jnp.zeros(MAX_DELAY + 1)), (dist, steps))
        return jnp.concatenate([s0[None], states])

    return np.asarray(jax.jit(jax.vmap(one))(consts, noise, delay, keys))


def closed_loop_metrics(states: np.ndarray, track_limits: np.ndarray) -> dict[str, np.ndarray]:
    """Per point: held (never off the track, balanced within 0.2 rad by 5 s and to the end), swing-up time
    (start of the balance phase) and the settled max |theta| over t >= 5 s."""
    n = states.shape[1]
    t = np.arange(n) * CONTROL_PERIOD
    theta = wrap_angle(states[:, :, 2])
    off = np.any(np.abs(states[:, :, 0]) > track_limits[:, None], axis=1)
    start = np.array([int(balance_start(th)) for th in theta])
    balanced = (start < n) & ~off
    held = balanced & (start <= round(SUCCESS_WITHIN / CONTROL_PERIOD))
    settled = t >= SETTLED_FROM - 1e-9
    swing_up = np.where(balanced, t[np.minimum(start, n - 1)], np.nan)
    late = np.where(held, np.max(np.abs(theta[:, settled]), axis=1), np.nan)
    return {"held": held, "swing_up_time": swing_up, "settled_max_abs_theta": late}


@dataclass
class Map:
    """One controller's results over the grid."""

    controller: str
    initial: str
    axes: list[Axis]
    points: list[dict]
    results: dict[str, np.ndarray]

    @property
    def held_fraction(self) -> float:
        return float(np.mean(self.results["held"]))


def robustness_map(controller: str, axes: list[Axis], scenario_name: str = "none", initial: str | None = None,
                   duration: float = 10.0, nominal: PlantParams = PlantParams(), seed: int = 0) -> Map:
    """Run ``controller`` (a name of :mod:`invpend.controllers.registry`) on every point of the grid."""
    ctl = make_controller(controller, nominal)
    if not hasattr(ctl, "law"):
        raise InvalidValue(f"controller {controller!r} has no batched form; use a feedback controller")
    if not (math.isfinite(duration) and duration > 0):
        raise InvalidValue(f"duration must be a positive number of seconds, got {duration!r}")
    initial = initial or default_initial(controller)
    points = grid_points(axes)
    n = int(round(duration / CONTROL_PERIOD))
    dist = scenario(scenario_name).forces(n, CONTROL_PERIOD, np.random.default_rng(seed))
    states = batched_closed_loop(ctl, points, dist, initial_state(initial), nominal, seed)
    _, track = _plants(points, nominal)
    return Map(controller, initial, axes, points, closed_loop_metrics(states, track))


def write_csv(path, maps: list[Map]) -> None:
    """``robustness.csv``: one row per controller and grid point."""
    names = [a.name for a in maps[0].axes]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "initial", *names, "held", "swing_up_time", "settled_max_abs_theta"])
        for m in maps:
            for i, p in enumerate(m.points):
                w.writerow([m.controller, m.initial, *(p[k] for k in names), bool(m.results["held"][i]),
                            m.results["swing_up_time"][i], m.results["settled_max_abs_theta"][i]])
