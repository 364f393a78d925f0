"""The actor as an ONNX graph (opset 17), observation and force scaling inside: input ``state``
``[batch, 4]`` float32 (x, x_dot, theta, theta_dot), output ``force`` ``[batch, 1]`` in newtons. A policy
that reads its own last K commands (``past_commands``) takes a second input, ``past_forces`` ``[batch, K]``:
the forces it returned at the last K calls, newest first, zeros at the start; the graph holds no state."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from invpend.controllers.policy import PolicyController
from invpend.files import atomic_write

OPSET = 17


def graph(policy: PolicyController, meta: dict) -> onnx.ModelProto:
    """The checked ONNX model of ``policy``; its metadata names the run, agent, preset and plant."""
    inits = [
        numpy_helper.from_array(np.array([2], np.int64), "theta_col"),
        numpy_helper.from_array(np.array([3, 0, 1], np.int64), "rest_cols"),
        numpy_helper.from_array(np.array(float(meta["force_limit"]), np.float32), "force_limit"),
    ]
    nodes = [
        helper.make_node("Gather", ["state", "theta_col"], ["theta"], axis=1),
        helper.make_node("Sin", ["theta"], ["sin_theta"]),
        helper.make_node("Cos", ["theta"], ["cos_theta"]),
        helper.make_node("Gather", ["state", "rest_cols"], ["theta_dot_x_x_dot"], axis=1),
    ]
    features = ["sin_theta", "cos_theta", "theta_dot_x_x_dot"]
    inputs = [helper.make_tensor_value_info("state", TensorProto.FLOAT, ["batch", 4])]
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
    nodes.append(helper.make_node("Mul", [h, "force_limit"], ["force"]))
    g = helper.make_graph(
        nodes, "invpend_policy", inputs,
        [helper.make_tensor_value_info("force", TensorProto.FLOAT, ["batch", 1])],
        initializer=inits,
    )
    model = helper.make_model(g, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="invpend",
                              doc_string="state [x (m), x_dot (m/s), theta (rad, 0 upright), theta_dot (rad/s)] "
                                         "-> force on the cart (N); call every 20 ms, hold the force")
    model.ir_version = 8  # readable by onnxruntime releases of the last few years
    helper.set_model_props(model, {k: str(v) for k, v in meta.items()})
    onnx.checker.check_model(model, full_check=True)
    return model


def write_onnx(policy: PolicyController, meta: dict, out: Path) -> list[Path]:
    data = graph(policy, meta).SerializeToString()
    atomic_write(Path(out), lambda f: f.write(data))
    return [Path(out)]
