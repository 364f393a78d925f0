"""The cart-pole built in MuJoCo, an engine that is not this project's, for checking ``invpend.rig.plant`` and the
effects of real rigs against it (needs the ``compare`` extra's ``mujoco``).

The model is made from :class:`~invpend.rig.params.PlantParams` alone: a slider and a hinge, the pole's mass at
its centroid with its inertia J_c about it, viscous damping on both joints, MuJoCo's own dry friction
(``frictionloss``: a constraint with stiction, not invpend's smooth sign), and MuJoCo's first-order actuator
(``dyntype="filter"``) for the lag. The dead zone and the encoders are on the controller's side of the
amplifier and the sensor, so they are applied here around the engine with invpend's own functions.
MuJoCo integrates with its RK4 at ``timestep`` (0.5 ms by default).
"""

from __future__ import annotations

import math

import numpy as np

try:
    import mujoco
except ImportError as e:  # pragma: no cover - depends on the extra
    raise ImportError("invpend.evaluation.mujoco_engine needs mujoco: pip install 'invpend[compare]'") from e

from invpend._jax import float64
from invpend.rig import scalar
from invpend.rig.params import PlantParams, motor_terms

__all__ = ["MujocoCartPole", "model_xml", "simulate"]


def model_xml(p: PlantParams, timestep: float = 5e-4, end_stops: float | None = None) -> str:
    """The MJCF of the cart-pole ``p``: x > 0 to the right, theta = 0 upright, theta > 0 leans the top to +x; with
    ``end_stops``, the cart strikes stops at +-that many m (a stiff joint limit: MuJoCo's constraint, 5 ms to settle,
    critically damped), which invpend's plant does not hold."""
    j = max(p.pole_centroid_inertia, 1e-9)  # MuJoCo needs a positive inertia; 1e-9 stands for a point mass
    lag = f'dyntype="filter" dynprm="{p.actuator_lag}"' if p.actuator_lag > 0 else ""
    # a DC motor, as MuJoCo sees it: its back-EMF is damping on the slider, its voltage limit the control range
    per_volt, back_emf = motor_terms(p.motor_torque_constant, p.motor_resistance, p.motor_gear_ratio,
                                     p.motor_pinion_radius) if p.has_motor else (math.inf, 0.0)
    limit = min(p.force_limit, per_volt * p.motor_voltage_limit)
    stops = f'limited="true" range="{-end_stops} {end_stops}" solreflimit="0.005 1"' if end_stops else ""
    return f"""<mujoco model="invpend-cartpole">
  <option timestep="{timestep}" integrator="RK4" gravity="0 0 {-p.gravity}"/>
  <worldbody>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0" damping="{p.cart_friction + back_emf}"
             frictionloss="{p.coulomb_friction}" {stops}/>
      <inertial pos="0 0 0" mass="{p.cart_mass}" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="{p.pivot_friction}"/>
        <inertial pos="0 0 {p.pole_half_length}" mass="{p.pole_mass}" diaginertia="{j} {j} {j}"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="motor" joint="slider" gear="1" {lag} ctrllimited="true"
             ctrlrange="{-limit} {limit}"/>
  </actuator>
</mujoco>
"""


class MujocoCartPole:
    """The plant ``params`` in MuJoCo, stepped a control period at a time with the command held.

    :param params: the plant; its ``force_deadband`` is applied to each command before the engine
    :param timestep: MuJoCo's integration step in s
    :param end_stops: stops the cart strikes at +-this (m; :func:`model_xml`), or none
    """

    def __init__(self, params: PlantParams = PlantParams(), timestep: float = 5e-4, end_stops: float | None = None):
        self.params = params
        # invpend's actuator without its lag (MuJoCo's filter actuator lags): the dead zone and the limit
        self._amplifier = scalar.constants(params.replace(actuator_lag=0.0))
        self.model = mujoco.MjModel.from_xml_string(model_xml(params, timestep, end_stops))
        self.data = mujoco.MjData(self.model)
        self.substeps = int(round(params.control_period / timestep))

    def reset(self, state) -> np.ndarray:
        mujoco.mj_resetData(self.model, self.data)
        x, x_dot, theta, theta_dot = (float(v) for v in state)
        self.data.qpos[:] = (x, theta)
        self.data.qvel[:] = (x_dot, theta_dot)
        mujoco.mj_forward(self.model, self.data)
        return self.state()

    def state(self) -> np.ndarray:
        return np.array([self.data.qpos[0], self.data.qvel[0], self.data.qpos[1], self.data.qvel[1]])

    def step(self, command: float, disturbance: float = 0.0) -> np.ndarray:
        """One control period under ``command`` (N, before the dead zone and the limit) and a disturbance
        force on the cart; the state after it."""
        self.data.ctrl[0] = scalar.actuate(0.0, command, self._amplifier)[1]
        self.data.qfrc_applied[0] = disturbance
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        return self.state()


@float64
def simulate(controller, params: PlantParams = PlantParams(), disturbance=None, start=(0.0, 0.0, math.pi, 0.0),
             duration: float = 10.0, delay: int = 0, estimate: bool | None = None, timestep: float = 5e-4,
             end_stops: float | None = None):
    """:func:`invpend.evaluation.simulate.simulate` with MuJoCo as the plant: ``controller`` (any
    :class:`~invpend.controllers.base.Controller`) every control period behind the same encoders and velocity estimate,
    its command ``delay`` whole periods late, the cart striking ``end_stops`` if given (:func:`model_xml`); the
    :class:`~invpend.evaluation.simulate.Trajectory`."""
    from invpend.evaluation.simulate import Trajectory
    from invpend.rig import step as rig
    from invpend.rig.disturbances import NoDisturbance, pulse_onsets
    from invpend.rig.sensing import estimates_for
    from invpend.rig.variation import fixed

    disturbance = disturbance if disturbance is not None else NoDisturbance()
    if estimate is None:
        estimate = estimates_for(controller, params)
    period = params.control_period
    n = int(round(duration / period))
    forces = np.asarray(disturbance.forces(n, period, None), dtype=np.float64)
    engine = MujocoCartPole(params, timestep, end_stops)

    def engine_step(state, command, f_dist, c, substeps, dt):  # MuJoCo in place of the plant (its actuator inside)
        return engine.step(command, f_dist), float(engine.data.actuator_force[0])

    backend = rig.Backend(np, lambda motor, command, c, dt: (motor, command), engine_step)
    rig_params = fixed({"action_delay": delay}, params)
    wiring = rig.Wiring.of(params, delayed=delay > 0, estimate=estimate)
    states, applied = np.empty((n + 1, 4)), np.full(n + 1, np.nan)
    states[0] = engine.reset(start)
    state = rig.at_rest(states[0], rig_params, wiring, backend)
    controller.reset()
    for k in range(n):
        state, reading = rig.read(state, rig_params, wiring)
        state = rig.drive(state, float(controller(k * period, reading)), rig_params, wiring, forces[k],
                          backend)
        states[k + 1], applied[k] = state.plant, state.applied
    return Trajectory(t=np.arange(n + 1) * period, states=states, force=applied,
                      disturbance=np.append(forces, np.nan), pulse_onsets=pulse_onsets(disturbance, duration),
                      track_limit=params.track_limit)
