"""The actor as an ONNX graph (opset 17), observation and force scaling inside: input ``state``
``[batch, 4]`` float32 (x, x_dot, theta, theta_dot), output ``force`` ``[batch, 1]`` in newtons. A policy
that reads its own last K commands (``past_commands``) takes a second input, ``past_forces`` ``[batch, K]``:
the forces it returned at the last K calls, newest first, zeros at the start; the graph holds no state.

A policy trained on velocities estimated from encoder positions (``velocities = "estimated"``) takes what
the encoders give instead of ``state``: ``positions`` [batch, 2] (x in m, theta in rad, as read now) and
``past_positions`` [batch, 2] (as read at the last call; at the first, the first reading itself), and
estimates the velocities inside the graph as the closed loops in training did (:mod:`invpend.rig.sensing`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from invpend import __version__
from invpend.controllers.policy import PolicyController
from invpend.envs.guard import deceleration, recorded_numbers
from invpend.host.files import atomic_write

OPSET = 17


def graph(policy: PolicyController, meta: dict) -> onnx.ModelProto:
    """The checked ONNX model of ``policy``; its metadata names the run, agent, preset and plant."""
    inits = [
        numpy_helper.from_array(np.array([2], np.int64), "theta_col"),
        numpy_helper.from_array(np.array([3, 0, 1], np.int64), "rest_cols"),
        numpy_helper.from_array(np.array(float(meta["force_limit"]), np.float32), "force_limit"),
    ]
    inputs = [helper.make_tensor_value_info("state", TensorProto.FLOAT, ["batch", 4])]
    nodes: list = []
    if policy.estimates_velocities:
        inputs, nodes = _velocity_estimator(inits, policy.control_period)
    nodes += [
        helper.make_node("Gather", ["state", "theta_col"], ["theta"], axis=1),
        helper.make_node("Sin", ["theta"], ["sin_theta"]),
        helper.make_node("Cos", ["theta"], ["cos_theta"]),
        helper.make_node("Gather", ["state", "rest_cols"], ["theta_dot_x_x_dot"], axis=1),
    ]
    features = ["sin_theta", "cos_theta", "theta_dot_x_x_dot"]
    if policy.past_commands:
        nodes.append(helper.make_node("Div", ["past_forces", "force_limit"], ["past_commands"]))
        features.append("past_commands")
        inputs.append(helper.make_tensor_value_info("past_forces", TensorProto.FLOAT, ["batch", policy.past_commands]))
    nodes.append(helper.make_node("Concat", features, ["h0"], axis=1))
    h = "h0"
    for i, ((w, b), act) in enumerate(zip(policy.weights, policy.activations, strict=True)):
        inits += [numpy_helper.from_array(w.astype(np.float32), f"W{i}"),
                  numpy_helper.from_array(b.astype(np.float32), f"B{i}")]
        nodes += [helper.make_node("MatMul", [h, f"W{i}"], [f"z{i}"]),
                  helper.make_node("Add", [f"z{i}", f"B{i}"], [f"a{i}"]),
                  helper.make_node("Relu" if act == "relu" else "Tanh", [f"a{i}"], [f"h{i + 1}"])]
        h = f"h{i + 1}"
    nodes.append(helper.make_node("Mul", [h, "force_limit"], ["force" if not policy.guard else "unguarded"]))
    if policy.guard:
        nodes += _guard(inits, policy.guard)
    g = helper.make_graph(
        nodes, "invpend_policy", inputs,
        [helper.make_tensor_value_info("force", TensorProto.FLOAT, ["batch", 1])],
        initializer=inits,
    )
    model = helper.make_model(g, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="invpend",
                              producer_version=__version__, doc_string=_doc(policy))
    model.ir_version = 8  # readable by onnxruntime releases of the last few years
    helper.set_model_props(model, {k: str(v) for k, v in meta.items()})
    onnx.checker.check_model(model, full_check=True)
    return model


def _guard(inits: list, record: dict) -> list:
    """The nodes of the track guard the policy acts behind (:func:`invpend.envs.guard.guard`): ``unguarded`` becomes
    ``force``, full force toward the centre where the cart, moving outward, could no longer stop."""
    numbers, margin, braking = recorded_numbers(record)
    inits += [numpy_helper.from_array(np.array([0], np.int64), "guard_x_col"),
              numpy_helper.from_array(np.array([1], np.int64), "guard_v_col"),
              numpy_helper.from_array(np.array(0.0, np.float32), "zero"),
              numpy_helper.from_array(np.array(2.0 * deceleration(numbers, braking), np.float32),
                                      "twice_deceleration"),
              numpy_helper.from_array(np.array(numbers.track_limit - margin, np.float32), "room")]
    return [helper.make_node("Gather", ["state", "guard_x_col"], ["guard_x"], axis=1),
            helper.make_node("Gather", ["state", "guard_v_col"], ["guard_v"], axis=1),
            helper.make_node("Mul", ["guard_x", "guard_v"], ["x_v"]),
            helper.make_node("Greater", ["x_v", "zero"], ["outward"]),
            helper.make_node("Mul", ["guard_v", "guard_v"], ["v_v"]),
            helper.make_node("Abs", ["guard_x"], ["abs_x"]),
            helper.make_node("Sub", ["room", "abs_x"], ["room_left"]),
            helper.make_node("Mul", ["twice_deceleration", "room_left"], ["stopping"]),
            helper.make_node("GreaterOrEqual", ["v_v", "stopping"], ["too_fast"]),
            helper.make_node("And", ["outward", "too_fast"], ["guarded"]),
            helper.make_node("Sign", ["guard_v"], ["direction"]),
            helper.make_node("Neg", ["direction"], ["inward"]),
            helper.make_node("Mul", ["inward", "force_limit"], ["full_inward"]),
            helper.make_node("Where", ["guarded", "full_inward", "unguarded"], ["force"])]


def _velocity_estimator(inits: list, period: float) -> tuple[list, list]:
    """The inputs ``positions`` and ``past_positions`` and the nodes that make ``state`` of them:
    (x, (x - x_past) / Ts, theta, (theta - theta_past) / Ts)."""
    inits += [numpy_helper.from_array(np.array(period, np.float32), "period"),
              numpy_helper.from_array(np.array([0], np.int64), "x_col"),
              numpy_helper.from_array(np.array([1], np.int64), "angle_col")]
    inputs = [helper.make_tensor_value_info(name, TensorProto.FLOAT, ["batch", 2])
              for name in ("positions", "past_positions")]
    nodes = [helper.make_node("Sub", ["positions", "past_positions"], ["moved"]),
             helper.make_node("Div", ["moved", "period"], ["rates"]),
             helper.make_node("Gather", ["positions", "x_col"], ["x_read"], axis=1),
             helper.make_node("Gather", ["rates", "x_col"], ["x_rate"], axis=1),
             helper.make_node("Gather", ["positions", "angle_col"], ["theta_read"], axis=1),
             helper.make_node("Gather", ["rates", "angle_col"], ["theta_rate"], axis=1),
             helper.make_node("Concat", ["x_read", "x_rate", "theta_read", "theta_rate"], ["state"], axis=1)]
    return inputs, nodes


def _doc(policy: PolicyController) -> str:
    period = f"call every {policy.control_period * 1000:g} ms, hold the force"
    if policy.estimates_velocities:
        return ("positions [x (m), theta (rad, 0 upright)] as the encoders read them now, past_positions as read "
                f"at the last call -> force on the cart (N); velocities estimated inside; {period}")
    return f"state [x (m), x_dot (m/s), theta (rad, 0 upright), theta_dot (rad/s)] -> force on the cart (N); {period}"


def write_onnx(policy: PolicyController, meta: dict, out: Path) -> list[Path]:
    data = graph(policy, meta).SerializeToString()
    atomic_write(Path(out), lambda f: f.write(data))
    return [Path(out)]
