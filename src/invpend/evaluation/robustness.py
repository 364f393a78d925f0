"""How far a controller can be trusted on a plant that is not its model: closed loops over a grid of
plant parameters and of hardware imperfections, batched with ``vmap`` (all grid points of one controller
in one compiled call), and maps of where it still holds the pole.

A grid axis is ``NAME=LO:HI:N``: N values from LO to HI of one of :mod:`invpend.rig.variation`'s variables
(a plant parameter, ``obs_noise`` or ``action_delay``; ``pole_mass=0.5x:2x:16`` in multiples of nominal).

The controllers are designed for, or trained on, the nominal plant; only the simulated plant changes. Every map
excites its controller: by default it runs under the pulse train (:data:`EXCITATION`), and a balance controller
starts from the 'tilted' state (:data:`~invpend.envs.task.TILT` off upright), not exactly upright, where it would have
nothing to do on any plant.
"""

from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from invpend._jax import float64, jax, jnp
from invpend.controllers.base import LawController
from invpend.controllers.registry import default_initial, make_controller
from invpend.envs.task import initial_state
from invpend.errors import InvalidValue, shown
from invpend.evaluation.metrics import held_metrics
from invpend.rig import step as rig
from invpend.rig.disturbances import scenario
from invpend.rig.params import PlantParams
from invpend.rig.sensing import estimates_for
from invpend.rig.variation import WHOLE, check_box, closed_loop, fixed, parse_range

EXCITATION = "pulse"
"""The disturbance a map runs under unless told: the paper's pulse train, 1 N from 5 s on."""
MAP_DURATION = 10.0
"""How long each point of a map runs unless told (s): the experiments' length."""


def default_start(controller: str) -> str:
    """Where a map's closed loop starts: 'tilted' for the balance controllers, which start upright in the
    experiments, and hanging for the others (which must swing up)."""
    initial = default_initial(controller)
    return "tilted" if initial == "upright" else initial


@dataclass(frozen=True)
class Axis:
    """One axis of a robustness grid."""

    name: str
    values: tuple[float, ...]

    @property
    def label(self) -> str:
        return self.name


MAX_MAP_DURATION = 600.0
"""The longest closed loop of a map, in s: each of its points runs it (10 minutes of a rig is far past any
recovery)."""
MAX_POINTS = 101
"""The most points an axis of a map takes: a map of two axes is then at most 10,201 closed loops."""


def check_duration(duration: float) -> None:
    """:class:`~invpend.errors.InvalidValue` unless ``duration`` is a map's closed loop's: 0 to
    :data:`MAX_MAP_DURATION` s."""
    if not (math.isfinite(duration) and 0 < duration <= MAX_MAP_DURATION):
        raise InvalidValue(f"duration must be from 0 to {MAX_MAP_DURATION:g} s, got {shown(duration)}")


def parse_axis(text: str, nominal: PlantParams = PlantParams()) -> Axis:
    """``NAME=LO:HI:N`` as an :class:`Axis`; bad input raises :class:`~invpend.errors.InvalidValue`."""
    head, sep, count = text.rpartition(":")
    if not sep or head.count(":") != 1:
        raise InvalidValue(f"expected NAME=LO:HI:N, got {shown(text)}")
    name, lo, hi = parse_range(head, nominal, form="NAME=LO:HI:N")
    try:
        n = int(count)
    except ValueError:
        raise InvalidValue(f"{name}: N must be a whole number, got {shown(count)}") from None
    if not 2 <= n <= MAX_POINTS:
        raise InvalidValue(f"{name}: N must be from 2 to {MAX_POINTS} points, got {n}")
    values = np.linspace(lo, hi, n)
    if name in WHOLE:
        values = np.unique(np.round(values)).astype(float)
    return Axis(name, tuple(float(v) for v in values))


def check_grid(axes: list[Axis], nominal: PlantParams = PlantParams()) -> None:
    """:class:`~invpend.errors.InvalidValue` unless ``axes`` are one or two different variables whose every
    combination is a plant (:func:`invpend.rig.variation.check_box`)."""
    if len({a.name for a in axes}) != len(axes) or not 1 <= len(axes) <= 2:
        raise InvalidValue("give one or two --grid axes, each a different name")
    check_box({a.name: (float(a.values[0]), float(a.values[-1])) for a in axes}, nominal)


def mappable(controller: str, nominal: PlantParams = PlantParams()) -> LawController:
    """The controller ``controller`` for ``nominal``, if it has the batched form a map runs; else
    :class:`~invpend.errors.InvalidValue`."""
    ctl = make_controller(controller, nominal)
    if not hasattr(ctl, "law"):
        raise InvalidValue(f"controller {controller!r} has no batched form; use a feedback controller")
    return ctl  # type: ignore[return-value]  # a controller with a law: a LawController or a policy


def grid_points(axes: list[Axis]) -> list[dict]:
    """Every point of the grid, as {axis name: value}."""
    names = [a.name for a in axes]
    return [dict(zip(names, combo, strict=True)) for combo in itertools.product(*(a.values for a in axes))]


def _variations(points: list[dict], nominal: PlantParams):
    return rig.stack([fixed(p, nominal) for p in points])


@float64
def batched_closed_loop(controller: LawController, points: list[dict], disturbance_forces: np.ndarray, start,
                        nominal: PlantParams = PlantParams(), seed: int = 0,
                        estimate: bool | None = None) -> np.ndarray:
    """The closed loop of ``controller`` on every grid point at once: states (points, steps + 1, 4).

    One compiled ``lax.scan`` over the steps (:func:`invpend.rig.variation.closed_loop`), ``vmap`` over the
    points: the plant's constants, the measurement noise (seeded per point) and the delay differ per point;
    the disturbance is shared.

    :param estimate: the controller sees velocities estimated from encoder positions; by default
        :func:`estimates_velocities`
    """
    if estimate is None:
        estimate = estimates_velocities(controller, points, nominal)
    law, memory0 = controller.law(), controller.initial_memory()
    keys = jax.random.split(jax.random.PRNGKey(seed), len(points))
    dist = jnp.asarray(disturbance_forces, float)

    noisy = any(p.get("obs_noise", 0.0) > 0 for p in points)

    def one(v, key):
        return closed_loop(law, memory0, start, dist, v, key if noisy else None, nominal, estimate)

    return np.asarray(jax.jit(jax.vmap(one))(_variations(points, nominal), keys))


def estimates_velocities(controller, points: list[dict], nominal: PlantParams) -> bool:
    """Every controller of a map estimates velocities from encoder positions when a point has an encoder, and
    a policy trained so always does (:mod:`invpend.rig.sensing`)."""
    names = {name for p in points for name, value in p.items() if value != getattr(PlantParams, name, None)}
    return estimates_for(controller, nominal, names)


@dataclass
class Map:
    """One controller's results over the grid."""

    controller: str
    initial: str
    axes: list[Axis]
    points: list[dict]
    results: dict[str, np.ndarray]
    scenario: str = EXCITATION
    """The disturbance it ran under."""
    velocities: str = "state"
    """'state' (the controller sees the state's velocities) or 'estimated' (from encoder positions)."""
    base: dict = field(default_factory=dict)
    """Variables set at every point beside the axes'."""

    @property
    def excitation(self) -> str:
        """What excited the controller, and what it saw, in words."""
        seen = ", velocities estimated from encoders" if self.velocities == "estimated" else ""
        changed = f", with {', '.join(f'{k}={v:g}' for k, v in self.base.items())}" if self.base else ""
        return f"from {self.initial}, under {self.scenario}{seen}{changed}"

    @property
    def held_fraction(self) -> float:
        return float(np.mean(self.results["held"]))


@float64
def robustness_map(controller: str, axes: list[Axis], scenario_name: str = EXCITATION, initial: str | None = None,
                   duration: float = MAP_DURATION, nominal: PlantParams = PlantParams(), seed: int = 0,
                   base: dict | None = None) -> Map:
    """Run ``controller`` (a name of :mod:`invpend.controllers.registry`) on every point of the grid, from
    ``initial`` (default :func:`default_start`) under the disturbance ``scenario_name``.

    :param base: variables (:data:`invpend.rig.variation.VARIABLES`) set at every point beside the axes', such as
        the other effects of a rig; the controller is still designed for ``nominal``
    """
    ctl = mappable(controller, nominal)
    check_duration(duration)
    initial = initial or default_start(controller)
    base = dict(base or {})
    for name in base:
        parse_range(f"{name}={base[name]}:{base[name] + 1}", nominal)  # a known variable with a valid value
    points = [{**base, **p} for p in grid_points(axes)]
    n = int(round(duration / nominal.control_period))
    dist = scenario(scenario_name).forces(n, nominal.control_period, np.random.default_rng(seed))
    estimate = estimates_velocities(ctl, points, nominal)
    states = batched_closed_loop(ctl, points, dist, initial_state(initial), nominal, seed, estimate)
    track = np.array([p.get("track_limit", nominal.track_limit) for p in points])
    return Map(controller, initial, axes, points, held_metrics(states, track, nominal.control_period), scenario_name,
               "estimated" if estimate else "state", base)


def write_csv(path, maps: list[Map]) -> None:
    """``robustness.csv``: one row per controller and grid point."""
    names = [a.name for a in maps[0].axes]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["controller", "initial", "scenario", "velocities", *names, "held", "swing_up_time",
                    "settled_max_abs_theta"])
        for m in maps:
            for i, p in enumerate(m.points):
                w.writerow([m.controller, m.initial, m.scenario, m.velocities, *(p[k] for k in names),
                            bool(m.results["held"][i]),
                            m.results["swing_up_time"][i], m.results["settled_max_abs_theta"][i]])
