"""A trained actor as a controller, and the policy file format, written and read here and nowhere else.

The format (``invpend-policy-1``) is two files in a run folder: ``policy.npz`` holds the dense layers
as ``w0, b0, w1, b1, ...`` (kernels shaped (inputs, outputs), float32); ``policy.json`` names the
agent, the observation layout, the activations, the force limit, ``past_commands``, how many of its own
last commands the policy reads after the five state features (0 if absent), and ``velocities``, whether
it was trained on the state's velocities or on estimates from encoder positions ('state' if absent), and, where the
policy acts behind the track guard, ``guard``: the numbers it guards on (:func:`invpend.envs.guard.guard_record`).
Running it needs numpy alone: the form in which a policy leaves Python.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from invpend._jax import jnp
from invpend.controllers.base import Controller, Law
from invpend.envs.guard import RECORD, recorded_guard
from invpend.envs.task import OBSERVATION, agent_observation, observation, remember
from invpend.errors import InvalidValue, PolicyError, shown
from invpend.host.files import atomic_write, seed_folders
from invpend.rig.params import CONTROL_PERIOD
from invpend.rig.sensing import estimated_state

if TYPE_CHECKING:  # pragma: no cover
    from numpy.typing import ArrayLike

    from invpend.rig.params import PlantParams

FORMAT = "invpend-policy-1"
VELOCITIES = {False: "state", True: "estimated"}
"""``policy.json``'s ``velocities``: the policy was trained on the state's velocities, or on velocities
estimated from encoder positions (:mod:`invpend.rig.sensing`), which every closed loop and its export then give it."""
POLICY = "policy"
"""The name of a run's policy files (``policy.npz``, ``policy.json``): the policy it gives. A run that scores
its policies also keeps ``last-policy`` and ``first-success-policy`` (:class:`invpend.training.config.TrainConfig`)."""


class PolicyController(Controller):
    """A trained policy: ``force = force_limit * tanh(W_last ... relu(W0 obs + b0) ...)`` on the observation of
    :data:`OBSERVATION`, followed by the policy's last ``past_commands`` normalised outputs, newest first (zeros at
    the start: call :meth:`reset` before a run).

    From Python, :meth:`predict` acts on the Gymnasium environment's observations, one or a batch, as
    Stable-Baselines3's ``model.predict`` does; as a :class:`~invpend.controllers.base.Controller` it gives the force
    in N from the plant's state, for :func:`invpend.simulate`.

    Example::

        policy = invpend.load_policy("runs/improved-ddpg")
        obs, _ = env.reset(seed=0)
        policy.reset()
        action, _ = policy.predict(obs)
    """

    name = "policy"

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], activations: list[str], force_limit: float,
                 past_commands: int = 0, estimates_velocities: bool = False, meta: dict | None = None,
                 control_period: float = CONTROL_PERIOD):
        self.weights = weights
        self.control_period = float(control_period)
        """The period in s it was trained to act at (its rig's :attr:`~invpend.rig.params.PlantParams.control_period`;
        0.02 for a policy file that does not say)."""
        self.activations = activations
        self.force_limit = float(force_limit)
        self.past_commands = int(past_commands)
        self.estimates_velocities = bool(estimates_velocities)
        """Trained on velocities estimated from encoder positions: the closed loops give it those
        (:mod:`invpend.rig.sensing`), and its export estimates them itself."""
        self.meta = dict(meta or {})
        """What ``policy.json`` records: the agent, the observation's layout, the rig it was trained for."""
        self.guard = self.meta.get("guard")
        """The track guard it acts behind (its numbers, :func:`invpend.envs.guard.guard_record`), or None: every
        closed loop, :meth:`predict` and the exports apply it to the network's command."""
        self._guarded = recorded_guard(self.guard) if self.guard else None
        self.reset()

    def reset(self) -> None:
        """Forget the commands it remembers (when it observes ``past_commands``) and the encoders' last reading
        (:meth:`predict_from_encoders`): before an episode, or before a batch of another size."""
        self.commands = np.zeros(self.past_commands, np.float32)
        self.readings: np.ndarray | None = None

    def actions(self, obs: ArrayLike) -> np.ndarray:
        """The normalised actions in [-1, 1], shaped ``(..., 1)``, for observations shaped ``(..., 5 +
        past_commands)``: the state features and the last commands, as the network takes them."""
        h = np.asarray(obs, dtype=np.float32)
        for (w, b), act in zip(self.weights, self.activations, strict=False):
            h = h @ w + b
            h = np.maximum(h, 0) if act == "relu" else np.tanh(h)
        return h

    def action(self, obs: ArrayLike) -> float:
        """The normalised action in [-1, 1] for one observation (the state features and the last commands)."""
        return float(self.actions(obs)[0])

    def predict(self, observation: ArrayLike, state: Any = None, episode_start: ArrayLike | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """The actions for the environment's observations, in its units (the force as a share of the force limit,
        in [-1, 1]), as Stable-Baselines3's ``predict``: ``(actions, None)``.

        :param observation: one observation ``(5,)`` or a batch ``(n, 5)``, numpy or JAX, as the environment gives
            them (:data:`~invpend.envs.task.OBSERVATION`)
        :param state: unused: the policy keeps its own memory of its last commands (:meth:`reset` clears it)
        :param episode_start: for a batch, which of its environments start a new episode (their memory is
            cleared), as SB3's ``evaluate_policy`` passes it
        :param deterministic: a trained policy is deterministic; False is refused rather than ignored
        :return: actions shaped ``(1,)`` or ``(n, 1)``, float32, and None
        """
        if not deterministic:
            raise InvalidValue("a trained invpend policy is deterministic: predict takes deterministic=True")
        obs = np.asarray(observation, dtype=np.float32)
        if obs.ndim not in (1, 2) or obs.shape[-1] != len(OBSERVATION) or not np.all(np.isfinite(obs)):
            raise InvalidValue(f"predict takes finite observations shaped ({len(OBSERVATION)},) or "
                               f"(n, {len(OBSERVATION)}), got shape {obs.shape}")
        one = obs.ndim == 1
        batch = obs[None] if one else obs
        memory = self._memory_for(len(batch), episode_start)
        actions = self.actions(np.concatenate([batch, memory], axis=1))
        if self._guarded is not None:  # the guard reads the cart's position and speed, the observation's last two
            actions = self._guarded(actions[:, 0], batch[:, [3, 4]].T, np)[:, None]
        if self.past_commands:
            self.commands = np.concatenate([actions, memory], axis=1)[:, :self.past_commands]
            self.commands = self.commands[0] if one else self.commands
        return (actions[0] if one else actions), None

    def predict_from_encoders(self, positions: ArrayLike, episode_start: ArrayLike | None = None
                              ) -> tuple[np.ndarray, None]:
        """:meth:`predict` from what a rig's encoders give, the cart's position (m) and the pole's angle (rad, 0
        upright), one reading ``(2,)`` or a batch ``(n, 2)`` taken every control period: it estimates the velocities
        as every closed loop of invpend and the exported policy do (:mod:`invpend.rig.sensing`: the backward
        difference over the period, zero at an episode's first reading) and remembers the last reading.

        :return: actions shaped ``(1,)`` or ``(n, 1)`` in [-1, 1] (times ``force_limit``: the force in N), and None
        """
        now = np.asarray(positions, dtype=np.float64)
        if now.ndim not in (1, 2) or now.shape[-1] != 2 or not np.all(np.isfinite(now)):
            raise InvalidValue(f"predict_from_encoders takes finite readings (x, theta) shaped (2,) or (n, 2), "
                               f"got shape {now.shape}")
        batch = np.atleast_2d(now)
        if self.readings is not None and self.readings.shape != batch.shape:
            raise InvalidValue(f"predict_from_encoders was given {len(batch)} readings while it remembers "
                               f"{len(self.readings)}: call reset() first")
        previous = batch if self.readings is None else self.readings.copy()
        starts = _episode_starts(episode_start, len(batch))
        if starts is not None:
            previous[starts] = batch[starts]
        self.readings = batch
        states = estimated_state(previous.T, batch.T, self.control_period).T
        obs = observation(states)
        return self.predict(obs[0] if now.ndim == 1 else obs, episode_start=episode_start)

    def _memory_for(self, n: int, episode_start: ArrayLike | None) -> np.ndarray:
        memory = np.atleast_2d(self.commands)
        if memory.shape[0] != n:
            if np.any(memory):
                raise InvalidValue(f"predict was given {n} observations while it remembers the commands of "
                                   f"{memory.shape[0]}: call reset() first")
            memory = np.zeros((n, self.past_commands), np.float32)
        starts = _episode_starts(episode_start, n)
        if starts is not None:
            memory = np.where(starts[:, None], 0.0, memory).astype(np.float32)
        return memory

    def __call__(self, t: float, state: ArrayLike) -> float:
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (4,) or not np.all(np.isfinite(state)):
            raise InvalidValue(f"a policy takes a finite state (x, x_dot, theta, theta_dot) shaped (4,), got "
                               f"{'shape ' + str(state.shape) if state.shape != (4,) else 'a non-finite one'}")
        x, x_dot, theta, theta_dot = (float(v) for v in state)
        features = np.array([math.sin(theta), math.cos(theta), theta_dot, x, x_dot], dtype=np.float32)
        a = self.action(np.concatenate([features, self.commands]))
        if self._guarded is not None:
            a = float(self._guarded(np.float32(a), np.array([x, x_dot]), np))
        self.commands = np.concatenate([np.array([a], np.float32), self.commands])[:self.past_commands]
        return a * self.force_limit

    def law(self) -> Law:
        """The same network as a pure JAX function ``(last commands, state) -> (last commands, force)``, for
        batched closed loops (:mod:`invpend.evaluation.robustness`); this numpy class stays the reference that needs
        nothing but numpy."""
        layers = [(jnp.asarray(w), jnp.asarray(b)) for w, b in self.weights]
        acts, limit, guarded = list(self.activations), self.force_limit, self._guarded

        def policy(commands: Any, state: Any) -> tuple[Any, Any]:
            h = agent_observation(state, commands)  # float32 throughout, as the numpy reference
            for (w, b), act in zip(layers, acts, strict=True):
                h = h @ w + b
                h = jnp.maximum(h, 0) if act == "relu" else jnp.tanh(h)
            a = h[0] if guarded is None else guarded(h[0], state)
            return remember(commands, a), limit * a.astype(float)

        return policy

    def initial_memory(self) -> Any:
        return jnp.zeros(self.past_commands, jnp.float32)


def _episode_starts(episode_start: ArrayLike | None, n: int) -> np.ndarray | None:
    """``predict``'s ``episode_start`` as one flag per observation of a batch of ``n`` (None if not given)."""
    if episode_start is None:
        return None
    starts = np.asarray(episode_start, dtype=bool).reshape(-1)
    if starts.shape != (n,):
        raise InvalidValue(f"episode_start must have one flag per observation ({n}), got {starts.shape}")
    return starts


def save_policy(out: Path, agent: str, force_limit: float, actor_params: dict, name: str = POLICY,
                past_commands: int = 0, estimates_velocities: bool = False, rig: dict | None = None,
                control_period: float = CONTROL_PERIOD, judged: dict | None = None, guard: dict | None = None
                ) -> None:
    """Write the actor (flax parameters ``{"params": {"Dense_0": {"kernel", "bias"}, ...}}``) into ``out``
    as ``NAME.npz`` and ``NAME.json`` (default ``policy``), each atomically; ``past_commands`` as the agent's;
    ``estimates_velocities``: it was trained on velocities estimated from encoder positions; ``rig``: the rig it
    was trained for (its file and plant), recorded in ``NAME.json``; ``control_period``: the period it acts at;
    ``judged``: what the validation suite found of it (``held``, ``episodes``, ``controller``), recorded too;
    ``guard``: the track guard it acts behind (:func:`invpend.envs.guard.guard_record`)."""
    params = actor_params["params"]
    layers = sorted(params, key=lambda name: int(name.split("_")[-1]))
    arrays = {}
    for i, layer in enumerate(layers):
        arrays[f"w{i}"] = np.asarray(params[layer]["kernel"], dtype=np.float32)
        arrays[f"b{i}"] = np.asarray(params[layer]["bias"], dtype=np.float32)
    meta = {
        "format": FORMAT,
        "agent": agent,
        "observation": list(OBSERVATION) + [f"command[t-{i}]" for i in range(1, past_commands + 1)],
        "past_commands": past_commands,
        "activations": ["relu"] * (len(layers) - 1) + ["tanh"],
        "force_limit": force_limit,
        "control_period": control_period,
        "velocities": VELOCITIES[estimates_velocities],
        "layers": len(layers),
        "note": "force = force_limit * tanh(W_last ... relu(W0 obs + b0) ...), kernels are (inputs, outputs)",
    }
    if rig:
        meta["rig"] = rig
    if judged:
        meta["judged"] = judged
    if guard:
        meta["guard"] = guard
    out = Path(out)
    atomic_write(out / f"{name}.npz", lambda f: np.savez(f, **arrays))  # type: ignore[arg-type]  # numpy stubs: kwds
    atomic_write(out / f"{name}.json", lambda f: f.write(json.dumps(meta, indent=2).encode()))


ACTIVATIONS = ("relu", "tanh")
"""The activations a policy file's layers may have (every agent's policy is relu, relu, tanh)."""


def check_network(layers: list[tuple[np.ndarray, np.ndarray]], activations: Any, where: str) -> None:
    """:class:`~invpend.errors.PolicyError` in one line unless ``layers`` are a network: known activations, one a
    layer, weight matrices whose shapes chain, biases of their outputs, one output, every number finite."""
    if not (isinstance(activations, list) and len(activations) == len(layers)
            and all(a in ACTIVATIONS for a in activations)):
        raise PolicyError(f"policy in {where}: activations must be {len(layers)} of {', '.join(ACTIVATIONS)}, "
                          f"got {shown(activations)}")
    width = layers[0][0].shape[0] if layers and layers[0][0].ndim == 2 else None
    for i, (w, b) in enumerate(layers):
        if w.ndim != 2 or w.shape[0] != width or b.shape != (w.shape[1],):
            raise PolicyError(f"policy in {where}: layer {i}'s weights {w.shape} and bias {b.shape} do not follow "
                              f"the layer before (width {width})")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(b))):
            raise PolicyError(f"policy in {where}: layer {i} holds a weight that is not finite")
        width = w.shape[1]
    if width != 1:
        raise PolicyError(f"policy in {where}: its last layer gives {width} outputs, not the one action")


def load_policy(run_dir: str | Path, name: str = POLICY) -> PolicyController:
    """The policy ``name`` saved in the run folder ``run_dir`` (or the policy file ``run_dir``, a ``NAME.npz`` such
    as ``runs/sac/last-policy.npz``), ready for :meth:`PolicyController.predict`.

    :raises PolicyError: missing or corrupt, with one line that says which
    """
    run_dir = Path(run_dir)
    if run_dir.suffix == ".npz":
        run_dir, name = run_dir.parent, run_dir.stem
    meta_path, weights_path = run_dir / f"{name}.json", run_dir / f"{name}.npz"
    if not meta_path.is_file() or not weights_path.is_file():
        seeds = seed_folders(run_dir) if run_dir.is_dir() else []
        if seeds:
            raise PolicyError(f"{run_dir} holds a run of {len(seeds)} seeds: load one of them, such as {seeds[0]}")
        raise PolicyError(f"no trained policy in {run_dir} (expected {meta_path.name} and {weights_path.name})")
    try:
        meta = json.loads(meta_path.read_text())
        with np.load(weights_path, allow_pickle=False) as z:
            layers = [(z[f"w{i}"], z[f"b{i}"]) for i in range(int(meta["layers"]))]
        if meta.get("format") != FORMAT:
            raise PolicyError(f"policy in {run_dir} has an unknown format {meta.get('format')!r}")
        past = meta.get("past_commands", 0)
        if not (isinstance(past, int) and past >= 0 and layers and layers[0][0].shape[0] == len(OBSERVATION) + past):
            raise PolicyError(f"policy in {run_dir}: its first layer does not take {len(OBSERVATION)} state features "
                              f"and past_commands = {past!r} commands")
        velocities = meta.get("velocities", "state")
        if velocities not in VELOCITIES.values():
            raise PolicyError(f"policy in {run_dir}: unknown velocities {velocities!r}")
        check_network(layers, meta["activations"], str(run_dir))
        force_limit = float(meta["force_limit"])
        if not (math.isfinite(force_limit) and force_limit > 0):
            raise PolicyError(f"policy in {run_dir}: force_limit must be a positive number, got {shown(force_limit)}")
        period = meta.get("control_period", CONTROL_PERIOD)  # written before the period was a rig's: the paper's
        if isinstance(period, bool) or not isinstance(period, (int, float)) or not 0 < period < math.inf:
            raise PolicyError(f"policy in {run_dir}: control_period must be a positive number of seconds, got "
                              f"{shown(period)}")
        _check_guard(meta.get("guard"), run_dir)
        return PolicyController(layers, list(meta["activations"]), float(meta["force_limit"]), past,
                                velocities == "estimated", meta, float(period))
    except PolicyError:
        raise
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise PolicyError(f"policy in {run_dir} is corrupt or unreadable ({type(e).__name__})") from None


def _check_guard(record: object, run_dir: Path) -> None:
    """:class:`PolicyError` unless a policy file's ``guard`` is absent or the guard's numbers, each finite and > 0
    (the margin and braking >= 0)."""
    if record is None:
        return
    if not isinstance(record, dict) or set(record) != set(RECORD):
        raise PolicyError(f"policy in {run_dir}: guard must give {', '.join(RECORD)}")
    for name in RECORD:
        value = record[name]
        number = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
        if not (number and (value >= 0 if name in ("margin", "braking", "pole_mass") else value > 0)):
            raise PolicyError(f"policy in {run_dir}: guard {name} must be a positive number, got {shown(value)}")


def load_policy_controller(path: str | Path, params: PlantParams | None = None) -> PolicyController:
    """``policy:PATH`` of the command line: a run folder's policy, or one ``NAME.npz`` of it (such as
    ``last-policy.npz``); the force limit is the plant's if given, and its control period must be the plant's
    (a policy acts at the period it learnt at: :class:`~invpend.errors.PolicyError` otherwise)."""
    ctl = load_policy(path)
    if params is not None:
        if not math.isclose(ctl.control_period, params.control_period, rel_tol=1e-9):
            raise PolicyError(f"policy {path} acts every {ctl.control_period * 1000:g} ms; this rig's control period "
                              f"is {params.control_period * 1000:g} ms (train it at the rig's period)")
        ctl.force_limit = params.force_limit
    return ctl
