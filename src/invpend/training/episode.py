"""The compiled training episode and the loop between episodes.

One call of :func:`make_episode_fn`'s function runs a whole episode, compiled: every environment
step (actor, exploration noise, the plant, the reward), its storage in the main pool and one gradient
update per step, then the small-pool settlement, Episode Q0 and the deterministic behavioural-success
episode. It is a ``lax.while_loop`` rather than a fixed-length ``lax.scan`` so that an episode that
leaves the track after 25 steps costs 25 steps, not 1250. Python runs only between episodes:
progress, stop rules, checkpoints (:mod:`invpend.runs.runner`).

Seeds are not vmapped together: a vmapped while-loop turns the per-step replay write into a copy of
the whole 1e6-transition pool (measured: 143 against 761 steps/s), and separate processes also make a
seed's numbers identical whether it is trained alone or beside others.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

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
from invpend.envs.task import (
    agent_observation,
    behavioural_success,
    initial_state,
    out_of_track,
    outcome,
    remember,
    reward,
    wrap_angle,
)
from invpend.rig import step as rig
from invpend.rig.params import CONTROL_PERIOD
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
    """The state of one episode's ``lax.while_loop``, step to step."""

    carry: Carry
    rig: rig.RigState
    """The rig's state: the plant's true state, the actuator's force, the delay line, the encoders' last reading."""
    obs: jax.Array
    """What the agent observes of it (the rig's reading and its past commands)."""
    commands: jax.Array
    """The agent's last ``past_commands`` normalised commands, newest first."""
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
    return Carry(agent.init(ac, k_agent), init_replay(ac), init_pools(ac, cfg.task.max_steps),
                 agent.exploration(ac, cfg.plant.force_limit), k_run, jnp.int32(0), model)


def policy_params(cfg: TrainConfig, carry: Carry) -> dict:
    """The parameters of the run's deterministic policy now (a :func:`~invpend.agents.interface.policy_network`'s)."""
    return agents.get(cfg.agent).policy(carry.agent)


def actor_law(actor, actor_params, limit: float):
    """The deterministic policy (``actor``, a :func:`~invpend.agents.interface.policy_network`, with
    ``actor_params``) as a controller's law, ``(last commands, state) -> (last commands, force in N)``; the memory
    (the agent's ``past_commands`` last normalised commands) starts as :func:`no_commands`."""

    def law(commands, s):
        a = actor.apply(actor_params, agent_observation(s, commands)[None, :])[0, 0]
        return remember(commands, a), a.astype(float) * limit

    return law


def policy_wiring(cfg: TrainConfig) -> rig.Wiring:
    """The rig of the run's deterministic episodes (the success check, Q0's rollout): its plant's substeps, and the
    encoders' estimate when the run has them; no delay, no noise."""
    return rig.Wiring(substeps=cfg.plant.substeps, estimate=cfg.estimates_velocities)


def no_commands(cfg: TrainConfig):
    """The agent's memory of its commands at the start of an episode: none yet, zeros."""
    return jnp.zeros(cfg.agent_config.past_commands, jnp.float32)


def make_policy_rollout(cfg: TrainConfig, start=None):
    """A deterministic episode of ``max_steps`` from ``start`` (default hanging), which carries on past the
    track's end: ``actor params -> (states (T+1, 4), rewards (T,), terminated (T,))``."""
    actor = policy_network(cfg.agent_config)
    params, wiring = fixed({}, cfg.plant), policy_wiring(cfg)
    limit = cfg.plant.force_limit

    s0 = jnp.asarray(initial_state("hanging") if start is None else start, float)

    def rollout(actor_params):
        law = actor_law(actor, actor_params, limit)

        def one(loop, _):
            state, memory = loop
            state, reading = rig.read(state, params, wiring)
            memory, command = law(memory, reading)
            state = rig.drive(state, command, params, wiring)
            r, term = outcome(state.plant, state.applied, cfg.task, cfg.plant.track_limit)
            return (state, memory), (state.plant, r, term)

        _, (states, rewards, terminated) = jax.lax.scan(one, (rig.at_rest(s0, params, wiring), no_commands(cfg)),
                                                        None, length=cfg.task.max_steps)
        return jnp.concatenate([s0[None], states]), rewards, terminated

    return rollout


def episode_success(states, cfg: TrainConfig):
    """:func:`invpend.envs.task.behavioural_success` with the run's plant and thresholds."""
    return behavioural_success(states, cfg.plant.track_limit, cfg.success_angle, cfg.success_within)


def make_success_check(cfg: TrainConfig):
    """The behavioural-success check, stopped as soon as its outcome is certain: ``actor params -> bool``.

    It fails at the first state that leaves the track, or that is outside ``success_angle`` at or after
    ``success_within``; otherwise it runs to the end. Same answer as :func:`episode_success` on the full
    rollout, for a fraction of the steps while the agent is in the local optimum.
    """
    actor = policy_network(cfg.agent_config)
    params, wiring = fixed({}, cfg.plant), policy_wiring(cfg)
    limit = cfg.plant.force_limit
    within = int(round(cfg.success_within / CONTROL_PERIOD))

    s0 = jnp.asarray(initial_state("hanging"), float)

    def check(actor_params):
        law = actor_law(actor, actor_params, limit)

        def running(loop):
            _, _, k, failed = loop
            return (~failed) & (k < cfg.task.max_steps)

        def one(loop):
            state, memory, k, _ = loop
            state, reading = rig.read(state, params, wiring)
            memory, command = law(memory, reading)
            state = rig.drive(state, command, params, wiring)
            s2 = state.plant
            outside = jnp.abs(wrap_angle(s2[2])) >= cfg.success_angle
            failed = (jnp.abs(s2[0]) > cfg.plant.track_limit) | ((k + 1 >= within) & outside)
            return state, memory, k + 1, failed

        state, _, _, failed = jax.lax.while_loop(
            running, one, (rig.at_rest(s0, params, wiring), no_commands(cfg), jnp.int32(0), jnp.bool_(False)))
        return (~failed) & (jnp.abs(wrap_angle(state.plant[2])) < cfg.success_angle)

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


def imagined_outcome(cfg: TrainConfig):
    """``(next obs, action) -> (reward, terminated)``: the task's reward and termination on an imagined observation
    (:mod:`invpend.agents.model`), the state read back from its features and the force the commanded one."""
    limit, track = cfg.plant.force_limit, cfg.plant.track_limit

    def outcome(obs, action):
        state = jnp.stack([obs[..., 3], obs[..., 4], jnp.arctan2(obs[..., 0], obs[..., 1]), obs[..., 2]], axis=-1)
        return reward(state, action[..., 0] * limit, cfg.task, track), out_of_track(state, track)

    return outcome


def make_learning(cfg: TrainConfig, nets):
    """``(agent state, model, explore, main pool, small pools, key, key) -> (agent state, model, all metrics
    finite)``: the ``updates_per_step`` gradient updates of one environment step, each from its own minibatch;
    with a learned model first its own step, and part of each minibatch imagined."""
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    imagined = int(round(ac.model_fraction * ac.minibatch)) if ac.model_ensemble else 0
    outcome = imagined_outcome(cfg)

    def one_update(agent, model, explore, replay, pools, k_batch, k_update):
        batch = sample_minibatch(ac, replay, pools, k_batch)
        if imagined:
            def act(obs, key):
                return jax.vmap(lambda o, k: agent_fns.act(ac, nets, agent, explore, o, k)[0])(
                    obs, jax.random.split(key, obs.shape[0]))

            # the starts are the minibatch's own first observations, which the imagined ones replace
            fake = dynamics.imagine(ac, model, act, outcome, batch.obs[:imagined], jax.random.fold_in(k_batch, 1))
            if batch.horizon is not None:
                fake = fake._replace(horizon=jnp.ones(imagined, jnp.int32))
            if batch.last is not None:
                fake = fake._replace(last=fake.terminal)
            batch = jax.tree_util.tree_map(lambda f, b: jnp.concatenate([f, b[imagined:]]), fake, batch)
        agent, metrics = agent_fns.update(ac, nets, agent, batch, k_update)
        return agent, (jnp.all(jnp.isfinite(jnp.stack(list(metrics.values())))), metrics)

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


def warmup_policy(cfg: TrainConfig):
    """What acts during the warm-up (:attr:`TrainConfig.warmup`), ``(memory, state, key) -> (memory, action in
    [-1, 1])``, and its memory at an episode's start: uniformly random actions (no memory), or the controller
    designed for the nominal plant with its noise."""
    if cfg.warmup == "uniform":
        return lambda memory, s, key: (memory, jax.random.uniform(key, (1,), jnp.float32, -1.0, 1.0)), jnp.bool_(False)
    from invpend.controllers.registry import make_controller

    controller: Any = make_controller(cfg.warmup, cfg.plant)  # a feedback controller: it has a law (WARMUPS)
    law, limit = controller.law(), cfg.plant.force_limit

    def noisy_law(memory, s, key):
        memory, force = law(memory, s)
        # fold_in: the uniform warm-up's draws from the same key are left as they were
        noise = cfg.warmup_noise * jax.random.normal(jax.random.fold_in(key, 1), (1,), jnp.float32)
        return memory, jnp.clip(force / limit + noise, -1.0, 1.0).astype(jnp.float32)

    return noisy_law, controller.initial_memory()


def make_behaviour(cfg: TrainConfig, nets):
    """What acts in a training episode, ``(carry, warm-up memory, state, obs, key) -> (action, explore, warm-up
    memory)``, and the warm-up's memory at an episode's start: the agent exploring, or the warm-up in its first
    ``random_steps`` steps, and the track guard over either."""
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    warmup_act, warmup_start = warmup_policy(cfg)

    def behave(carry: Carry, memory, s, obs, key):
        action, explore = agent_fns.act(ac, nets, carry.agent, carry.explore, obs, key)
        if ac.random_steps > 0:
            memory, prior = warmup_act(memory, s, key)
            action = jnp.where(carry.steps < ac.random_steps, prior, action)
        if cfg.track_guard:
            action = guard(action, s, cfg.plant)
        return action, explore, memory

    return behave, warmup_start


def make_episode_fn(cfg: TrainConfig, log_losses: bool = True):
    """The compiled episode for one seed: ``(Carry, drawn) -> (Carry, EpisodeStats)``.

    With ``log_losses`` its statistics hold the means of the updates' metrics over the episode (the losses, the
    minibatches' mean Q, SAC's temperature); without, none (``bench/throughput.py`` measures what they cost).

    With ``cfg.randomize`` each episode first draws its plant (:func:`invpend.rig.variation.draw`); the agent
    then sees the state through that plant's sensor noise, and its commands act after that plant's delay.
    Without it no random numbers are drawn for either, so a nominal run's numbers do not depend on this.
    ``drawn`` (default True) is read only with ``cfg.randomize_from = "success"``: False trains the episode on
    the nominal plant, with the same draws.
    """
    ac = cfg.agent_config
    agent_fns = agents.get(cfg.agent)
    nets = agent_fns.networks(ac, cfg.plant.force_limit)
    task = cfg.task
    limit = cfg.plant.force_limit
    steps_max = task.max_steps
    success_check = make_success_check(cfg)
    ranges = cfg.randomization
    nominal = jax.tree_util.tree_map(jnp.asarray, fixed({}, cfg.plant))
    learn = make_learning(cfg, nets)

    # a drawn rig's sensor noise and delay are in the graph only when rigs are drawn
    wiring = rig.Wiring(substeps=cfg.plant.substeps, delayed=bool(ranges), noisy=bool(ranges),
                        estimate=cfg.estimates_velocities)
    behave, warmup_start = make_behaviour(cfg, nets)
    logged = agent_fns.metrics if log_losses else ()

    def env_step(plant, loop: EpisodeLoop) -> EpisodeLoop:
        carry, s, obs, commands, t = loop.carry, loop.rig.plant, loop.obs, loop.commands, loop.t
        if ranges:
            key, k_noise, k_batch, k_update, k_sensor = jax.random.split(carry.key, 5)
        else:
            (key, k_noise, k_batch, k_update), k_sensor = jax.random.split(carry.key, 4), None
        action, explore, warm_memory = behave(carry, loop.warmup, s, obs, k_noise)
        state, reading = rig.step(k_sensor, loop.rig, action[0].astype(float) * limit, plant, wiring)
        r, term = outcome(state.plant, state.applied, task, plant.track_limit)
        commands = remember(commands, action)
        obs2 = agent_observation(reading, commands)
        tr = Transitions(obs, action, r.astype(jnp.float32), obs2, term.astype(jnp.float32))
        if ac.n_step > 1:
            ends = (term | (t + 1 >= steps_max)).astype(jnp.float32)
            replay = replay_add(carry.replay, tr._replace(last=ends))
        else:
            replay = replay_add(carry.replay, tr)
        steps = carry.steps + 1
        ready = (replay.size >= max(ac.learning_starts, 1)) & (steps % ac.update_every == 0)

        def learned(a, m):
            a, m, ok, metrics = learn(a, m, carry.explore, replay, carry.pools, k_batch, k_update)
            return a, m, ok, {name: metrics[name].astype(jnp.float32) for name in loop.learned}

        agent, model, ok, metrics = jax.lax.cond(
            ready, learned, lambda a, m: (a, m, jnp.bool_(True), jax.tree_util.tree_map(jnp.zeros_like, loop.learned)),
            carry.agent, carry.model)
        episode = jax.tree_util.tree_map(lambda buf, v: buf.at[t].set(v), loop.episode, tr)
        carry = carry._replace(agent=agent, replay=replay, explore=explore, key=key, steps=steps, model=model)
        sums = jax.tree_util.tree_map(jnp.add, loop.learned, metrics)
        return EpisodeLoop(carry, state, obs2, commands, t + 1, term, loop.reward + r, episode, loop.finite & ok,
                           warm_memory, sums, loop.learning_steps + ready.astype(jnp.int32))

    def episode_fn(carry: Carry, drawn=True):
        if ranges:
            key, k_start, k_plant, k_sensor = jax.random.split(carry.key, 4)
            plant = draw(ranges, k_plant, cfg.plant)
            if cfg.randomize_from != "start":
                plant = jax.tree_util.tree_map(lambda d, n: jnp.where(drawn, d, n), plant, nominal)
        else:
            (key, k_start), plant = jax.random.split(carry.key), nominal
        s0 = initial_state(cfg.initial, k_start, cfg.initial_noise)
        commands = no_commands(cfg)
        q0 = agent_fns.q0(nets, carry.agent, agent_observation(s0, commands))
        state0, reading0 = rig.reset(k_sensor if ranges else None, s0, plant, wiring)
        carry = carry._replace(explore=agent_fns.episode_start(carry.explore), key=key)
        init = EpisodeLoop(carry, state0, agent_observation(reading0, commands), commands, jnp.int32(0),
                           jnp.bool_(False), jnp.asarray(0.0, float), empty_transitions((steps_max,), ac.obs_dim),
                           jnp.bool_(True), warmup_start, {name: jnp.float32(0.0) for name in logged},
                           jnp.int32(0))
        end = jax.lax.while_loop(lambda loop: (~loop.done) & (loop.t < steps_max), lambda loop: env_step(plant, loop),
                                 init)
        carry, length, ep_reward, episode, finite = end.carry, end.t, end.reward, end.episode, end.finite
        if ac.small_pool:
            pools, _ = pools_settle(carry.pools, episode, length, ac.pool_splits)
            carry = carry._replace(pools=pools)
        stats = EpisodeStats(
            reward=ep_reward,
            length=length,
            q0=q0,
            finite=finite & jnp.isfinite(q0),
            success=success_check(agent_fns.policy(carry.agent)),
            losses={name: jnp.where(end.learning_steps > 0, total / jnp.maximum(end.learning_steps, 1), jnp.nan)
                    for name, total in end.learned.items()},
        )
        return carry, stats

    return episode_fn
