"""The compiled training episode.

One call of :func:`make_episode_fn`'s function runs a whole episode, compiled. Each environment step reads top to
bottom as PureJaxRL's and Brax's do (:func:`make_env_step`): **act** (the agent exploring, or the warm-up),
**transition** (the task's one step, :func:`invpend.envs.transition.transition`: the guard, the rig, the reward),
**store** (the main pool) and **learn** (``updates_per_step`` gradient updates); the loop's state is an
:class:`EpisodeLoop` updated with ``_replace``, and every key is split in :func:`split_keys`. After the loop: the
small-pool settlement, Episode Q0 and the deterministic behavioural-success episode, which runs the same
transition. It is a ``lax.while_loop`` rather than a fixed-length ``lax.scan`` so that an episode that
leaves the track after 25 steps costs 25 steps, not 1250. Python runs only between episodes:
progress, stop rules, checkpoints (:mod:`invpend.runs.runner`).

Seeds are not vmapped together: a vmapped while-loop turns the per-step replay write into a copy of
the whole 1e6-transition pool (measured: 143 against 761 steps/s), and separate processes also make a
seed's numbers identical whether it is trained alone or beside others.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

from invpend import agents
from invpend._jax import jax, jnp
from invpend.agents import model as dynamics
from invpend.agents.interface import policy_network
from invpend.agents.replay import (
    Replay,
    SmallPools,
    Transitions,
    empty_transitions,
    init_pools,
    init_replay,
    pools_settle,
    replay_add,
    sample_minibatch,
)
from invpend.envs.guard import guard
from invpend.envs.task import agent_observation, behavioural_success, initial_state, remember, wrap_angle
from invpend.envs.transition import TaskState, TaskWiring, observed_outcome, transition
from invpend.errors import InvalidValue
from invpend.rig import step as rig
from invpend.rig.variation import draw, fixed
from invpend.training.config import TrainConfig


class Carry(NamedTuple):
    """Everything a run carries from one episode to the next (one seed)."""

    agent: NamedTuple
    """The agent's learnable state (:attr:`invpend.agents.interface.Agent.init`)."""
    replay: Replay
    pools: SmallPools
    explore: NamedTuple | tuple
    """The state of its exploration (:attr:`invpend.agents.interface.Agent.exploration`)."""
    key: jax.Array
    steps: jax.Array  # environment steps so far
    model: dynamics.ModelState | tuple = ()
    """The learned model of the plant (:mod:`invpend.agents.model`); empty without one."""


class EpisodeLoop(NamedTuple):
    """The state of one episode's ``lax.while_loop``, step to step (updated with ``_replace``)."""

    carry: Carry
    task: TaskState
    """The task's state: the rig's (the plant's true state, the actuator's force, the delay line, the encoders' last
    reading) and the agent's last ``past_commands`` normalised commands, newest first."""
    obs: jax.Array
    """What the agent observes of it (the rig's reading and its past commands)."""
    t: jax.Array
    """Steps taken in this episode."""
    done: jax.Array
    """The cart left the track on the last step."""
    reward: jax.Array
    """The episode's reward so far."""
    episode: Transitions
    """The episode's transitions, for the small experience pools."""
    finite: jax.Array
    """No NaN or inf in the losses or Q so far."""
    warmup: jax.Array
    """The warm-up controller's memory (its catch flag, its integrals; a placeholder for 'uniform')."""
    learned: dict
    """The sums of the updates' metrics (:attr:`~invpend.agents.interface.Agent.metrics`) over the episode's
    environment steps that learned, each step's the mean of its updates; empty when not logged."""
    learning_steps: jax.Array
    """The episode's environment steps that learned."""


class EpisodeStats(NamedTuple):
    reward: jax.Array
    length: jax.Array
    q0: jax.Array
    finite: jax.Array  # no NaN or inf in losses or Q during the episode
    success: jax.Array
    losses: dict = {}
    """The means of the updates' metrics over the episode (NaN if it learned nothing), by name."""


def init_carry(cfg: TrainConfig) -> Carry:
    """The carry a run of ``cfg`` starts from: its agent initialised from its seed, empty pools."""
    # the seed is an argument, not part of the program: one compilation serves every seed (and JAX's compilation
    # cache can keep it), and XLA does not fold a constant seed's random draws at compile time, which took seconds
    return _init_carry(cfg.replace(seed=0), jax.random.PRNGKey(cfg.seed))


@partial(jax.jit, static_argnums=0)
def _init_carry(cfg: TrainConfig, key) -> Carry:
    # one compiled program: op by op, the initialisers' hundreds of small kernels took twice as long
    k_agent, k_run = jax.random.split(key)
    ac = cfg.agent_config
    agent = agents.get(cfg.agent)
    # fold_in: a run without a model keeps the keys it had before models existed
    model = dynamics.init(ac, jax.random.fold_in(key, 1))
    return Carry(agent.init(ac, k_agent), init_replay(ac), init_pools(ac, cfg.episode_steps),
                 agent.exploration(ac, cfg.plant.force_limit), k_run, jnp.int32(0), model)


def policy_params(cfg: TrainConfig, carry: Carry) -> dict:
    """The parameters of the run's deterministic policy now (a :func:`~invpend.agents.interface.policy_network`'s)."""
    return agents.get(cfg.agent).policy(carry.agent)


def actor_law(actor, actor_params, limit: float, guard_plant=None):
    """The deterministic policy (``actor``, a :func:`~invpend.agents.interface.policy_network`, with
    ``actor_params``) as a controller's law, ``(last commands, state) -> (last commands, force in N)``; the memory
    (the agent's ``past_commands`` last normalised commands) starts as :func:`no_commands`. ``guard_plant``: behind
    the track guard on that plant's numbers (``TrainConfig.policy_guard``), which reads the state the law is given."""

    def law(commands, s):
        a = actor.apply(actor_params, agent_observation(s, commands)[None, :])[0, 0]
        if guard_plant is not None:
            a = guard(a, s, guard_plant)
        return remember(commands, a), a.astype(float) * limit

    return law


def policy_wiring(cfg: TrainConfig) -> TaskWiring:
    """The task of the run's deterministic episodes (the success check, Q0's rollout): its plant's substeps, and the
    encoders' estimate when the run has them; no delay, no noise; the guard only where it is the policy's
    (``policy_guard``)."""
    return TaskWiring(rig.Wiring.of(cfg.plant, estimate=cfg.estimates_velocities), cfg.task,
                      cfg.plant if cfg.policy_guard else None)


def no_commands(cfg: TrainConfig):
    """The agent's memory of its commands at the start of an episode: none yet, zeros."""
    return jnp.zeros(cfg.agent_config.past_commands, jnp.float32)


def _deterministic_start(cfg: TrainConfig, start=None):
    """(the task's state, the agent's first observation) of a deterministic episode from ``start`` (default
    hanging), with the rig and wiring it runs on."""
    params, wiring = fixed({}, cfg.plant), policy_wiring(cfg)
    s0 = jnp.asarray(initial_state("hanging") if start is None else start, float)
    rig_state, reading = rig.reset(None, s0, params, wiring.rig)
    commands = no_commands(cfg)
    return TaskState(rig_state, commands), agent_observation(reading, commands), params, wiring


def make_policy_rollout(cfg: TrainConfig, start=None):
    """A deterministic episode of the task's steps from ``start`` (default hanging), which carries on past the
    track's end: ``actor params -> (states (T+1, 4), rewards (T,), terminated (T,))``."""
    actor = policy_network(cfg.agent_config)

    def rollout(actor_params):
        state0, obs0, params, wiring = _deterministic_start(cfg, start)

        def one(loop, _):
            state, obs = loop
            action = actor.apply(actor_params, obs[None, :])[0]
            state, obs, r, term, _ = transition(None, state, action, params, wiring)
            return (state, obs), (state.rig.plant, r, term)

        _, (states, rewards, terminated) = jax.lax.scan(one, (state0, obs0), None, length=cfg.episode_steps)
        return jnp.concatenate([state0.rig.plant[None], states]), rewards, terminated

    return rollout


def episode_success(states, cfg: TrainConfig):
    """:func:`invpend.envs.task.behavioural_success` with the run's plant and thresholds."""
    return behavioural_success(states, cfg.plant.track_limit, cfg.success_angle, cfg.success_within,
                               cfg.plant.control_period)


def make_success_check(cfg: TrainConfig):
    """The behavioural-success check, stopped as soon as its outcome is certain: ``actor params -> bool``.

    It fails at the first state that leaves the track, or that is outside ``success_angle`` at or after
    ``success_within``; otherwise it runs to the end. Same answer as :func:`episode_success` on the full
    rollout, for a fraction of the steps while the agent is in the local optimum.
    """
    actor = policy_network(cfg.agent_config)
    within = int(round(cfg.success_within / cfg.plant.control_period))

    def check(actor_params):
        state0, obs0, params, wiring = _deterministic_start(cfg)

        def running(loop):
            _, _, k, failed = loop
            return (~failed) & (k < cfg.episode_steps)

        def one(loop):
            state, obs, k, _ = loop
            action = actor.apply(actor_params, obs[None, :])[0]
            state, obs, _, terminated, _ = transition(None, state, action, params, wiring)
            outside = jnp.abs(wrap_angle(state.rig.plant[2])) >= cfg.success_angle
            failed = terminated | ((k + 1 >= within) & outside)  # off the track: the transition's own verdict
            return state, obs, k + 1, failed

        state, _, _, failed = jax.lax.while_loop(running, one, (state0, obs0, jnp.int32(0), jnp.bool_(False)))
        return (~failed) & (jnp.abs(wrap_angle(state.rig.plant[2])) < cfg.success_angle)

    return check


def make_true_q0(cfg: TrainConfig):
    """``agent state -> (true discounted return, critic's Q0)`` of the deterministic episode from hanging.

    The return is that of the episode as training sees it: rewards up to and including the step that
    leaves the track, then the bootstrapped ``terminal_value``; the 25 s cut is not terminal, and the value
    beyond it (discounted by gamma^1250, about 0.002 at 0.995) is left out. The critic's estimate is the
    smaller of the twin critics, as in its target.
    """
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    nets = agent_fns.networks(ac, cfg.plant.force_limit)
    rollout = make_policy_rollout(cfg)

    def true_q0(agent):
        _, rewards, terminated = rollout(agent_fns.policy(agent))
        alive = jnp.concatenate([jnp.ones(1, bool), ~jnp.cumsum(terminated).astype(bool)[:-1]])
        discounts = ac.discount ** jnp.arange(rewards.shape[0], dtype=float)
        ret = jnp.sum(jnp.where(alive, discounts * rewards, 0.0))
        ends = jnp.any(terminated)
        t_end = jnp.argmax(terminated) + 1
        ret = ret + jnp.where(ends, ac.discount ** t_end.astype(float) * ac.terminal_value, 0.0)
        s0 = jnp.asarray(initial_state("hanging"), float)
        q0 = agent_fns.q0(nets, agent, agent_observation(s0, no_commands(cfg)))
        return ret, q0

    return true_q0


def imagined_verdict(cfg: TrainConfig):
    """``(next obs, action) -> (reward, terminated)``: the task's reward and termination on an imagined observation
    (:func:`invpend.envs.transition.observed_outcome` with the run's plant)."""
    return partial(observed_outcome, force_limit=cfg.plant.force_limit, track_limit=cfg.plant.track_limit,
                   task=cfg.task)


def make_update(cfg: TrainConfig, nets):
    """``(agent state, model, explore, main pool, small pools, key, key) -> (agent state, (finite, metrics))``: one
    gradient update from its own minibatch, part of it imagined where the run has a learned model."""
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    imagined = int(round(ac.model_fraction * ac.minibatch)) if ac.model_ensemble else 0
    judge = imagined_verdict(cfg)

    def with_imagined(batch, agent, model, explore, key):
        def act(obs, k):
            return jax.vmap(lambda o, kk: agent_fns.act(ac, nets, agent, explore, o, kk, cfg.plant.control_period)[0])(
                obs, jax.random.split(k, obs.shape[0]))

        # the starts are the minibatch's own first observations, which the imagined ones replace
        fake = dynamics.imagine(ac, model, act, judge, batch.obs[:imagined], jax.random.fold_in(key, 1))
        if batch.horizon is not None:
            fake = fake._replace(horizon=jnp.ones(imagined, jnp.int32))
        if batch.last is not None:
            fake = fake._replace(last=fake.terminal)
        return jax.tree_util.tree_map(lambda f, b: jnp.concatenate([f, b[imagined:]]), fake, batch)

    def one_update(agent, model, explore, replay, pools, k_batch, k_update):
        batch = sample_minibatch(ac, replay, pools, k_batch)
        if imagined:
            batch = with_imagined(batch, agent, model, explore, k_batch)
        agent, metrics = agent_fns.update(ac, nets, agent, batch, k_update)
        return agent, (jnp.all(jnp.isfinite(jnp.stack(list(metrics.values())))), metrics)

    return one_update


def make_learning(cfg: TrainConfig, nets):
    """``(agent state, model, explore, main pool, small pools, key, key) -> (agent state, model, all metrics
    finite, metrics)``: the ``updates_per_step`` gradient updates of one environment step (:func:`make_update`);
    with a learned model first its own step."""
    ac = cfg.agent_config
    one_update = make_update(cfg, nets)

    def learn(agent, model, explore, replay, pools, k_batch, k_update):
        model_ok = jnp.bool_(True)
        if ac.model_ensemble:
            model, loss = dynamics.fit(ac, model, replay, jax.random.fold_in(k_update, 1))
            model_ok = jnp.isfinite(loss)
        if ac.updates_per_step == 1:
            agent, (ok, metrics) = one_update(agent, model, explore, replay, pools, k_batch, k_update)
            return agent, model, ok & model_ok, metrics
        keys = (jax.random.split(k_batch, ac.updates_per_step), jax.random.split(k_update, ac.updates_per_step))
        agent, (ok, metrics) = jax.lax.scan(lambda a, k: one_update(a, model, explore, replay, pools, *k), agent,
                                            keys)
        return agent, model, jnp.all(ok) & model_ok, jax.tree_util.tree_map(jnp.mean, metrics)

    return learn


def warmup_policy(cfg: TrainConfig, controller=None):
    """What acts during the warm-up (:attr:`TrainConfig.warmup`), ``(memory, state, key) -> (memory, action in
    [-1, 1])``, and its memory at an episode's start: uniformly random actions (no memory), or ``controller``, the
    classical controller of that name designed for the nominal plant (:mod:`invpend.runs` makes it), with its
    noise."""
    if cfg.warmup == "uniform":
        return lambda memory, s, key: (memory, jax.random.uniform(key, (1,), jnp.float32, -1.0, 1.0)), jnp.bool_(False)
    if controller is None:
        raise InvalidValue(f"warmup = {cfg.warmup!r} needs its controller (invpend.runs.runner.warmup_controller)")
    law, limit = controller.law(), cfg.plant.force_limit

    def noisy_law(memory, s, key):
        memory, force = law(memory, s)
        # fold_in: the uniform warm-up's draws from the same key are left as they were
        noise = cfg.warmup_noise * jax.random.normal(jax.random.fold_in(key, 1), (1,), jnp.float32)
        return memory, jnp.clip(force / limit + noise, -1.0, 1.0).astype(jnp.float32)

    return noisy_law, controller.initial_memory()


class StepKeys(NamedTuple):
    """The keys of one environment step, split from the run's key in :func:`split_keys`, as is every key of an
    episode."""

    carry: jax.Array
    """The run's key after the step."""
    explore: jax.Array
    batch: jax.Array
    update: jax.Array
    sensor: jax.Array | None
    """The rig's sensor noise; None where no rig is drawn (no noise is in the graph)."""


class StartKeys(NamedTuple):
    """The keys of an episode's start."""

    carry: jax.Array
    start: jax.Array
    plant: jax.Array | None
    sensor: jax.Array | None


def split_keys(key, drawn: bool, start: bool = False):
    """The keys of an environment step (:class:`StepKeys`) or of an episode's start (:class:`StartKeys`), split from
    the run's ``key``. ``drawn``: the episode's rig is drawn, and reads its sensors with noise. The only place an
    episode splits keys: their order is the run's numbers."""
    if start:
        if drawn:
            carry, begin, plant, sensor = jax.random.split(key, 4)
            return StartKeys(carry, begin, plant, sensor)
        carry, begin = jax.random.split(key)
        return StartKeys(carry, begin, None, None)
    if drawn:
        carry, explore, batch, update, sensor = jax.random.split(key, 5)
        return StepKeys(carry, explore, batch, update, sensor)
    carry, explore, batch, update = jax.random.split(key, 4)
    return StepKeys(carry, explore, batch, update, None)


def make_act(cfg: TrainConfig, nets, warmup=None):
    """What acts in a training episode, ``(carry, warm-up memory, state, obs, key) -> (action, explore, warm-up
    memory)``, and the warm-up's memory at an episode's start: the agent exploring, or the warm-up in its first
    ``random_steps`` steps (``warmup``: the controller of :attr:`TrainConfig.warmup`). The track guard is the
    transition's."""
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    warmup_act, warmup_start = warmup_policy(cfg, warmup)

    def act(carry: Carry, memory, s, obs, key):
        action, explore = agent_fns.act(ac, nets, carry.agent, carry.explore, obs, key, cfg.plant.control_period)
        if ac.random_steps > 0:
            memory, prior = warmup_act(memory, s, key)
            action = jnp.where(carry.steps < ac.random_steps, prior, action)
        return action, explore, memory

    return act, warmup_start


def store(cfg: TrainConfig, replay: Replay, tr: Transitions, t) -> Replay:
    """The main pool with the step's transition; with n-step returns, marked where its episode ends."""
    if cfg.agent_config.n_step > 1:
        ends = (tr.terminal.astype(bool) | (t + 1 >= cfg.episode_steps)).astype(jnp.float32)
        return replay_add(replay, tr._replace(last=ends))
    return replay_add(replay, tr)


def training_wiring(cfg: TrainConfig) -> TaskWiring:
    """The task of the training episodes: a drawn rig's sensor noise and delay are in the graph only when rigs are
    drawn, and the guard, where the run has one, acts on the nominal plant's numbers (a rig's software limit)."""
    ranges = bool(cfg.randomization)
    return TaskWiring(rig.Wiring.of(cfg.plant, delayed=ranges, noisy=ranges, estimate=cfg.estimates_velocities),
                      cfg.task, cfg.plant if cfg.track_guard else None)


def make_episode_fn(cfg: TrainConfig, log_losses: bool = True, warmup=None):
    """The compiled episode for one seed: ``(Carry, drawn) -> (Carry, EpisodeStats)``.

    With ``log_losses`` its statistics hold the means of the updates' metrics over the episode (the losses, the
    minibatches' mean Q, SAC's temperature); without, none (``bench/throughput.py`` measures what they cost).
    ``warmup`` is the controller of :attr:`TrainConfig.warmup` where that is not 'uniform'
    (:func:`invpend.runs.runner.warmup_controller`).

    With ``cfg.randomize`` each episode first draws its plant (:func:`invpend.rig.variation.draw`); the agent
    then sees the state through that plant's sensor noise, and its commands act after that plant's delay.
    Without it no random numbers are drawn for either, so a nominal run's numbers do not depend on this.
    ``drawn`` (default True) is read only with ``cfg.randomize_from = "success"``: False trains the episode on
    the nominal plant, with the same draws.
    """
    agent_fns = agents.get(cfg.agent)
    nets = agent_fns.networks(cfg.agent_config, cfg.plant.force_limit)
    wiring = training_wiring(cfg)
    logged = agent_fns.metrics if log_losses else ()
    act, warmup_start = make_act(cfg, nets, warmup)
    env_step = make_env_step(cfg, nets, act, wiring)
    begin = make_episode_start(cfg, nets, wiring, warmup_start, logged)
    finish = make_episode_end(cfg)

    def episode_fn(carry: Carry, drawn=True):
        init, plant, q0 = begin(carry, drawn)
        end = jax.lax.while_loop(lambda loop: (~loop.done) & (loop.t < cfg.episode_steps),
                                 lambda loop: env_step(plant, loop), init)
        return finish(end, q0)

    return episode_fn


def make_env_step(cfg: TrainConfig, nets, act, wiring: TaskWiring):
    """One step of a training episode, ``(the episode's rig, loop) -> loop``: act, transition, store, learn."""
    learn_or_wait = make_learn_or_wait(cfg, nets)
    drawn_rigs = bool(cfg.randomization)

    def env_step(plant, loop: EpisodeLoop) -> EpisodeLoop:
        keys = split_keys(loop.carry.key, drawn_rigs)
        # act
        action, explore, warm_memory = act(loop.carry, loop.warmup, loop.task.rig.plant, loop.obs, keys.explore)
        # transition
        task, obs, r, term, info = transition(keys.sensor, loop.task, action, plant, wiring)
        tr = Transitions(loop.obs, info["action"], r.astype(jnp.float32), obs, term.astype(jnp.float32))
        # store
        replay = store(cfg, loop.carry.replay, tr, loop.t)
        # learn
        ready, (agent, model, ok, metrics) = learn_or_wait(loop, replay, keys)
        carry = loop.carry._replace(agent=agent, replay=replay, explore=explore, key=keys.carry,
                                    steps=loop.carry.steps + 1, model=model)
        return loop._replace(
            carry=carry, task=task, obs=obs, t=loop.t + 1, done=term, reward=loop.reward + r,
            episode=jax.tree_util.tree_map(lambda buf, v: buf.at[loop.t].set(v), loop.episode, tr),
            finite=loop.finite & ok, warmup=warm_memory, learned=jax.tree_util.tree_map(jnp.add, loop.learned, metrics),
            learning_steps=loop.learning_steps + ready.astype(jnp.int32))

    return env_step


def make_learn_or_wait(cfg: TrainConfig, nets):
    """``(loop, main pool, keys) -> (ready, (agent, model, finite, metrics))``: the step's updates once the pool is
    ready and the step is due, else the agent as it was."""
    ac = cfg.agent_config
    learn = make_learning(cfg, nets)

    def learn_or_wait(loop: EpisodeLoop, replay: Replay, keys: StepKeys):
        carry = loop.carry
        ready = (replay.size >= max(ac.learning_starts, 1)) & ((carry.steps + 1) % ac.update_every == 0)

        def learned(a, m):
            a, m, ok, metrics = learn(a, m, carry.explore, replay, carry.pools, keys.batch, keys.update)
            return a, m, ok, {name: metrics[name].astype(jnp.float32) for name in loop.learned}

        def waited(a, m):
            return a, m, jnp.bool_(True), jax.tree_util.tree_map(jnp.zeros_like, loop.learned)

        return ready, jax.lax.cond(ready, learned, waited, carry.agent, carry.model)

    return learn_or_wait


def make_episode_start(cfg: TrainConfig, nets, wiring: TaskWiring, warmup_start, logged):
    """``(carry, drawn) -> (the loop's first state, the episode's rig, Q0 at the start)``: the rig drawn where the run
    draws them, the start, the first reading."""
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    ranges = cfg.randomization
    nominal = jax.tree_util.tree_map(jnp.asarray, fixed({}, cfg.plant))

    def begin(carry: Carry, drawn):
        keys = split_keys(carry.key, bool(ranges), start=True)
        plant = nominal
        if ranges:
            plant = draw(ranges, keys.plant, cfg.plant)
            if cfg.randomize_from != "start":
                plant = jax.tree_util.tree_map(lambda d, n: jnp.where(drawn, d, n), plant, nominal)
        s0 = initial_state(cfg.initial, keys.start, cfg.initial_noise)
        commands = no_commands(cfg)
        q0 = agent_fns.q0(nets, carry.agent, agent_observation(s0, commands))
        rig_state, reading = rig.reset(keys.sensor, s0, plant, wiring.rig)
        carry = carry._replace(explore=agent_fns.episode_start(carry.explore), key=keys.carry)
        loop = EpisodeLoop(
            carry=carry, task=TaskState(rig_state, commands), obs=agent_observation(reading, commands),
            t=jnp.int32(0), done=jnp.bool_(False), reward=jnp.asarray(0.0, float),
            episode=empty_transitions((cfg.episode_steps,), ac.obs_dim), finite=jnp.bool_(True),
            warmup=warmup_start, learned={name: jnp.float32(0.0) for name in logged}, learning_steps=jnp.int32(0))
        return loop, plant, q0

    return begin


def make_episode_end(cfg: TrainConfig):
    """``(the loop's last state, Q0) -> (carry, EpisodeStats)``: the small-pool settlement, the success check, the
    statistics."""
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    success_check = make_success_check(cfg)

    def finish(end: EpisodeLoop, q0):
        carry = end.carry
        if ac.small_pool:
            pools, _ = pools_settle(carry.pools, end.episode, end.t, ac.pool_splits)
            carry = carry._replace(pools=pools)
        stats = EpisodeStats(
            reward=end.reward, length=end.t, q0=q0, finite=end.finite & jnp.isfinite(q0),
            success=success_check(agent_fns.policy(carry.agent)),
            losses={name: jnp.where(end.learning_steps > 0, total / jnp.maximum(end.learning_steps, 1), jnp.nan)
                    for name, total in end.learned.items()},
        )
        return carry, stats

    return finish
