"""Disturbance forces on the cart, with Simulink's semantics, as pure functions of time and seed.

Each disturbance gives the force it applies during every control step (:meth:`Disturbance.forces`).
The plant holds that force over the step. The paper's sources switch only on multiples of 0.02 s
(0.1 s samples, a 2 s period, a 0.4 s width, a 5 s delay), so holding each step's starting value is
exact for them; a source whose switching times fall inside a step is sampled at the step's start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from invpend.errors import InvalidValue, shown

PAPER_NOISE_SEED = 23341
"""Seed of the paper's Band-Limited White Noise block (the block's default)."""


def _step_times(n_steps: int, dt: float) -> np.ndarray:
    return np.arange(n_steps, dtype=np.float64) * dt


class Disturbance:
    """A force on the cart. Subclasses give ``forces(n_steps, dt, rng)``."""

    def forces(self, n_steps: int, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        """The force in N during each of ``n_steps`` control steps of length ``dt``.

        :param rng: used only by random sources built with ``seed=None`` (a new draw per episode).
        """
        raise NotImplementedError

    def __add__(self, other: Disturbance) -> Sum:
        return Sum((self, other))


@dataclass(frozen=True)
class NoDisturbance(Disturbance):
    """No force at all."""

    def forces(self, n_steps: int, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        return np.zeros(n_steps)


@dataclass(frozen=True)
class WhiteNoise(Disturbance):
    """Simulink's Band-Limited White Noise block.

    Every ``sample_time`` it draws a sample from N(0, power / sample_time) and holds it. The paper's
    values are the block's defaults: power 0.1, sample time 0.1 s, seed 23341, which give a force of
    standard deviation 1 N changing every 0.1 s. MATLAB's random stream cannot be reproduced, so the
    samples come from numpy's default generator with this seed (*ours*).

    :param power: noise power (the block's "Noise power"), in N^2*s
    :param sample_time: how long each sample is held, in s
    :param seed: generator seed; ``None`` draws from the ``rng`` passed to :meth:`forces`
    """

    power: float = 0.1
    sample_time: float = 0.1
    seed: int | None = PAPER_NOISE_SEED

    def __post_init__(self) -> None:
        if not (math.isfinite(self.power) and self.power >= 0):
            raise InvalidValue(f"white-noise power must be finite and >= 0, got {shown(self.power)}")
        if not (math.isfinite(self.sample_time) and self.sample_time > 0):
            raise InvalidValue(f"white-noise sample_time must be finite and > 0, got {shown(self.sample_time)}")

    @property
    def std(self) -> float:
        return math.sqrt(self.power / self.sample_time)

    def value(self, t: np.ndarray, rng: np.random.Generator | None = None) -> np.ndarray:
        """The force at times ``t`` (s, non-negative)."""
        t = np.asarray(t, dtype=np.float64)
        # A small tolerance so that t = k * sample_time lands in sample k despite rounding.
        index = np.floor(t / self.sample_time + 1e-9).astype(np.int64)
        gen = np.random.default_rng(self.seed) if self.seed is not None else (rng or np.random.default_rng())
        samples = gen.standard_normal(int(index.max(initial=0)) + 1) * self.std
        return samples[index]

    def forces(self, n_steps: int, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        return self.value(_step_times(n_steps, dt), rng)


@dataclass(frozen=True)
class Pulse(Disturbance):
    """Simulink's Pulse Generator (time based): ``amplitude`` during the first ``width`` fraction of each
    ``period``, starting at ``delay``; zero before the delay. The paper's interference force is
    amplitude 1 N, period 2 s, width 20 % (0.4 s), delay 5 s.
    """

    amplitude: float = 1.0
    period: float = 2.0
    width: float = 0.2
    delay: float = 5.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.amplitude):
            raise InvalidValue(f"pulse amplitude must be finite, got {shown(self.amplitude)}")
        if not (math.isfinite(self.period) and self.period > 0):
            raise InvalidValue(f"pulse period must be > 0, got {shown(self.period)}")
        if not (0.0 <= self.width <= 1.0):
            raise InvalidValue(f"pulse width must be a fraction in [0, 1], got {shown(self.width)}")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise InvalidValue(f"pulse delay must be >= 0, got {shown(self.delay)}")

    def value(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        since = t - self.delay
        phase = np.mod(since + 1e-9, self.period)
        on = (since >= -1e-9) & (phase < self.width * self.period - 1e-9)
        return np.where(on, self.amplitude, 0.0)

    def onsets(self, duration: float) -> np.ndarray:
        """Times at which a pulse starts within [0, duration)."""
        if self.delay >= duration:
            return np.zeros(0)
        return self.delay + self.period * np.arange(math.ceil((duration - self.delay) / self.period - 1e-9))

    def forces(self, n_steps: int, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        return self.value(_step_times(n_steps, dt))


@dataclass(frozen=True)
class Sum(Disturbance):
    """The sum of several disturbances."""

    parts: tuple[Disturbance, ...] = field(default_factory=tuple)

    def forces(self, n_steps: int, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        total = np.zeros(n_steps)
        for part in self.parts:
            total = total + part.forces(n_steps, dt, rng)
        return total

    def __add__(self, other: Disturbance) -> Sum:
        return Sum(self.parts + (other,))


class Recorded(Disturbance):
    """A force given for each control step (N): a recorded one, or one made elsewhere (the validation suite's,
    :func:`invpend.training.validation.suite`); zero after its last step."""

    def __init__(self, forces: np.ndarray):
        self.values = np.asarray(forces, dtype=np.float64)
        if self.values.ndim != 1 or not np.all(np.isfinite(self.values)):
            raise InvalidValue("a recorded disturbance is one finite force (N) a control step")

    def forces(self, n_steps: int, dt: float, rng: np.random.Generator | None = None) -> np.ndarray:
        out = np.zeros(n_steps)
        kept = min(n_steps, len(self.values))
        out[:kept] = self.values[:kept]
        return out


SCENARIOS = {
    "none": ("no disturbance", lambda seed: NoDisturbance()),
    "white-noise": ("Simulink's band-limited white noise on the cart, the paper's", lambda seed: WhiteNoise(seed=seed)),
    "pulse": ("the paper's pulse train: 1 N, 0.4 s every 2 s from 5 s", lambda seed: Pulse()),
}
"""The paper's experiments by name: (what it is, ``seed -> Disturbance``)."""


def help_text(default: str | None = None) -> str:
    """``--scenario``'s help, from :data:`SCENARIOS`."""
    return "; ".join(f"{n}: {what}{' (the default)' if n == default else ''}" for n, (what, _) in SCENARIOS.items())


def scenario(name: str, seed: int = PAPER_NOISE_SEED) -> Disturbance:
    """The disturbance of one of the paper's experiments (:data:`SCENARIOS`)."""
    if name not in SCENARIOS:
        raise InvalidValue(f"unknown scenario {name!r}; choose from {', '.join(SCENARIOS)}")
    return SCENARIOS[name][1](seed)


def pulse_onsets(disturbance: Disturbance, duration: float) -> np.ndarray:
    """Onsets of every :class:`Pulse` inside ``disturbance`` (for the recovery-time metric)."""
    if isinstance(disturbance, Pulse):
        return disturbance.onsets(duration)
    if isinstance(disturbance, Sum):
        found = [pulse_onsets(p, duration) for p in disturbance.parts]
        return np.unique(np.concatenate(found)) if found else np.zeros(0)
    return np.zeros(0)
