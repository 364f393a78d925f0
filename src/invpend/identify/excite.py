"""An excitation signal for a real rig, and the log a simulated rig gives for it.

The signal is a multisine (Schroeder phases, Pintelon and Schoukens, *System Identification: A Frequency Domain
Approach*, 2012, ch. 5): sines from :data:`BAND` around the pole's natural frequency, where the pole swings and
shows its length, masses and hinge friction, under a slow envelope that passes through small commands (the dead
zone and dry friction show there) and ends in a free swing (the hinge's damping). It is played open loop, so it
cannot correct a drift on the rig: its amplitude is the largest for which the cart stays inside
``(1 - margin)`` of the rail on the guessed rig and on :data:`VARIANTS` of it (masses and the pole's length off
by up to half again, the cart's friction by up to 5 times), all simulated. A signal that cannot do so with a useful
amplitude is refused.
"""

from __future__ import annotations

import math

import numpy as np

from invpend._jax import float64, jax, jnp
from invpend.errors import InvalidValue
from invpend.identify.log import RigLog
from invpend.rig import step as rig
from invpend.rig.params import PlantParams
from invpend.rig.variation import closed_loop, fixed

__all__ = ["BAND", "VARIANTS", "excitation", "play", "play_closed_loop", "play_mujoco"]

BAND = (0.4, 2.0)
"""The multisine's band, as multiples of the guessed pole's natural frequency as a hanging pendulum."""
LINES = 12
"""Sines in the band."""
QUIET = 0.15
"""The share of the signal at its end with no command: the pole swings freely and decays."""
VARIANTS: tuple[dict[str, float], ...] = (
    {}, {"cart_mass": 0.67}, {"cart_mass": 1.5}, {"pole_mass": 0.67, "pole_half_length": 0.67},
    {"pole_mass": 1.5, "pole_half_length": 1.5}, {"cart_friction": 0.2}, {"cart_friction": 5.0})
"""Factors on a guessed rig under which the signal must keep the cart inside the margin."""
IDENTIFIED_VARIANTS: tuple[dict[str, float], ...] = (
    {}, {"cart_mass": 0.9}, {"cart_mass": 1.1}, {"pole_mass": 0.9, "pole_half_length": 0.95},
    {"pole_mass": 1.1, "pole_half_length": 1.05},
    {"cart_friction": 0.7, "coulomb_friction": 0.7, "force_deadband": 0.7},
    {"cart_friction": 1.3, "coulomb_friction": 1.3, "force_deadband": 1.3})
"""... and on an identified one (a rig file with intervals), whose values are known to about 10 %: the second,
stronger signal of a two-stage identification."""
MIN_AMPLITUDE = 0.05
"""The smallest useful amplitude, as a share of the force limit: below it the dead zone and dry friction hide the
motion."""


def natural_frequency(plant: PlantParams) -> float:
    """The hanging pole's natural frequency in Hz, the cart held (J the pole's inertia about the hinge)."""
    inertia = plant.pole_centroid_inertia + plant.pole_mass * plant.pole_half_length**2
    return math.sqrt(plant.pole_mass * plant.gravity * plant.pole_half_length / inertia) / (2 * math.pi)


def shape(plant: PlantParams, duration: float, seed: int = 0) -> np.ndarray:
    """The signal's shape, peak 1, one value per control period: the force that moves a free cart of the rig's
    mass along a multisine path (so that played open loop it ends at rest and does not drift), each sine's
    force of one size, under a slow envelope and with smooth ends."""
    period = plant.control_period
    steps = int(round(duration / period))
    fine = 20  # the path's grid within a period: its second difference is the force
    t = np.arange(steps * fine + 2) * (period / fine)
    f0 = natural_frequency(plant)
    lo, hi = BAND[0] * f0, BAND[1] * f0
    k = np.arange(1, LINES + 1)
    freqs = lo * (hi / lo) ** ((k - 1) / (LINES - 1))
    phases = -np.pi * k * (k - 1) / LINES + np.random.default_rng(seed).uniform(0, 2 * np.pi)  # Schroeder
    omega = 2 * np.pi * freqs
    path = np.sum(np.sin(omega[:, None] * t[None, :] + phases[:, None]) / omega[:, None] ** 2, axis=0)
    end = duration * (1 - QUIET)
    ramp = np.clip(np.minimum(t, end - t) / 1.5, 0, 1)
    window = 0.5 - 0.5 * np.cos(np.pi * ramp)  # smooth: the path, its speed and its force start and end at 0
    envelope = 0.575 + 0.425 * np.cos(2 * np.pi * 2 * t / end)  # twice from 1 to 0.15 and back
    path = path * window * envelope * (t <= end)
    force = np.diff(path, 2) / (period / fine) ** 2
    # the mean force over each period, which moves the cart through the path's points at the periods' ends
    signal = force[: steps * fine].reshape(steps, fine).mean(axis=1)
    return signal / np.max(np.abs(signal))


@float64
def play(command: np.ndarray, plant: PlantParams, obs_noise: float = 0.0, delay: int = 0, seed: int = 0,
         start=None) -> RigLog:
    """The log a rig with ``plant`` gives for ``command``: its encoders' readings at each period's start (the
    rig's own encoders, quantised, plus ``obs_noise``), from hanging at rest unless ``start`` is given."""
    p = fixed({"action_delay": delay}, plant)
    x0 = jnp.asarray(start if start is not None else (0.0, 0.0, math.pi, 0.0), float)
    states = np.asarray(_open_loop(jnp.asarray(command, float), p, x0, plant))
    positions = states[:-1][:, (0, 2)]
    positions = positions + obs_noise * np.random.default_rng(seed).standard_normal(positions.shape)
    return _encoders(command, positions, plant)


def play_mujoco(command: np.ndarray, plant: PlantParams, obs_noise: float = 0.0, seed: int = 0,
                end_stops: float | None = None) -> RigLog:
    """:func:`play` with MuJoCo as the rig (:mod:`invpend.evaluation.mujoco_engine`, the compare extra): an engine
    that is not invpend's, with its own dry friction (a constraint with stiction, not invpend's smooth sign), and
    stops the cart strikes at +-``end_stops`` m if given."""
    from invpend.controllers.base import OpenLoop
    from invpend.evaluation.mujoco_engine import simulate

    period = plant.control_period
    traj = simulate(OpenLoop(command, period), plant, duration=len(command) * period, estimate=False,
                    end_stops=end_stops)
    positions = traj.states[:-1][:, (0, 2)]
    positions = positions + obs_noise * np.random.default_rng(seed).standard_normal(positions.shape)
    return _encoders(command, positions, plant)


class _Dithered:
    """A controller's command plus a held random dither (a lab's excitation over its own feedback), recorded."""

    def __init__(self, controller, dither: float, hold: int, seed: int):
        self.controller, self.dither, self.hold = controller, dither, max(1, hold)
        self.rng = np.random.default_rng(seed)
        self.commands: list[float] = []
        self.name = controller.name

    def reset(self) -> None:
        self.controller.reset()
        self.commands, self.offset = [], 0.0

    def __call__(self, t: float, state) -> float:
        if len(self.commands) % self.hold == 0:
            self.offset = self.dither * float(self.rng.standard_normal())
        command = float(self.controller(t, state)) + self.offset
        self.commands.append(command)
        return command


def play_closed_loop(controller, plant: PlantParams, duration: float, start=(0.0, 0.0, math.pi, 0.0),
                     dither: float = 0.0, hold: float = 0.05, obs_noise: tuple[float, float] = (0.0, 0.0),
                     seed: int = 0) -> RigLog:
    """The log a lab's closed loop gives in MuJoCo (the compare extra): ``controller`` (a
    :class:`~invpend.controllers.base.Controller` on the true state) driving the rig ``plant`` from ``start`` for
    ``duration`` s, ``dither`` N of Gaussian noise added to its command and held ``hold`` s at a time (a lab's
    excitation), the readings through the rig's encoders plus ``obs_noise`` (x in m, theta in rad) of noise; the
    command logged saturated at the force limit, in N."""
    from invpend.evaluation.mujoco_engine import simulate

    period = plant.control_period
    dithered = _Dithered(controller, dither, int(round(hold / period)), seed)
    traj = simulate(dithered, plant, start=start, duration=duration, estimate=False)
    noise = np.asarray(obs_noise) * np.random.default_rng(seed + 1).standard_normal((len(dithered.commands), 2))
    command = np.clip(dithered.commands, -plant.force_limit, plant.force_limit)
    return _encoders(command, traj.states[:-1][:, (0, 2)] + noise, plant)


def _encoders(command, positions, plant: PlantParams) -> RigLog:
    """The log of ``positions`` (x, theta) as the rig's encoders read them."""
    from invpend.rig import scalar
    from invpend.rig.sensing import read_positions

    c = scalar.constants(plant)
    counts = np.array([read_positions(np.array([x, 0.0, th, 0.0]), c) for x, th in positions])
    t = np.arange(len(command)) * plant.control_period
    return RigLog(t, np.asarray(command, np.float64), counts[:, 0], counts[:, 1])


def _open_loop(command, p, x0, plant: PlantParams):
    law = lambda k, reading: (k + 1, command[k])  # noqa: E731
    return closed_loop(law, jnp.int32(0), x0, jnp.zeros(command.shape[0], float), p, None, plant)


@float64
def excitation(plant: PlantParams, duration: float = 20.0, margin: float = 0.25, seed: int = 0,
               variants: tuple | None = None, identified: bool = False) -> np.ndarray:
    """The commands to play, one per control period: :func:`shape` at the largest amplitude (at most 80 % of the
    force limit) that keeps the cart within ``(1 - margin) * track_limit`` on ``plant`` and ``variants`` of it
    (by default :data:`VARIANTS` for a guess, or with ``identified`` :data:`IDENTIFIED_VARIANTS`: a rig identified
    already is known to about 10 %, so its signal may come closer to the rail's margin).

    :raises InvalidValue: if even :data:`MIN_AMPLITUDE` of the force limit leaves that margin, or the plant's
        control period is one ``identify`` does not take
    """
    from invpend.identify.log import MAX_PERIOD, MIN_PERIOD

    if not MIN_PERIOD <= plant.control_period <= MAX_PERIOD:  # identify's rule: a signal it could not fit is none
        raise InvalidValue(f"control_period={plant.control_period:g} s: invpend identify takes logs of "
                           f"{MIN_PERIOD * 1000:g} to {MAX_PERIOD * 1000:g} ms a row, so an excitation plays at one")
    if variants is None:
        variants = IDENTIFIED_VARIANTS if identified else VARIANTS
    if not 5.0 <= duration <= 600.0:
        raise InvalidValue(f"duration must be 5 to 600 s, got {duration:g}")
    if not 0.0 <= margin < 1.0:
        raise InvalidValue(f"margin must be in [0, 1), got {margin:g}")
    unit = shape(plant, duration, seed)
    room = (1 - margin) * plant.track_limit
    rigs = rig.stack([fixed({}, _scaled(plant, v)) for v in variants])
    x0 = jnp.asarray((0.0, 0.0, math.pi, 0.0), float)
    reach = jax.jit(jax.vmap(lambda a, p: jnp.max(jnp.abs(_open_loop(a * jnp.asarray(unit), p, x0,
                                                                      plant)[:, 0])), (None, 0)))

    def fits(amplitude: float) -> bool:
        return bool(jnp.max(reach(amplitude, rigs)) <= room)

    top = 0.8 * plant.force_limit
    if fits(top):
        return top * unit
    lo, hi = 0.0, top
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if fits(mid) else (lo, mid)
    if lo < MIN_AMPLITUDE * plant.force_limit:
        raise InvalidValue(f"no excitation of useful amplitude keeps the cart within {room:.2f} m of the centre "
                           f"on this rig and its variants; give a longer rail or a smaller margin")
    return lo * unit


def _scaled(plant: PlantParams, factors: dict) -> PlantParams:
    return plant.replace(**{k: getattr(plant, k) * f for k, f in factors.items()})
