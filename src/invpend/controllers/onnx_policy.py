"""An exported ONNX policy as a controller (``invpend simulate --controller onnx:FILE``), run by
onnxruntime (the optional ``export`` extra): the same experiments on what would go to the hardware."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from invpend.controllers.base import Controller
from invpend.errors import PolicyError, UsageError


class OnnxController(Controller):
    """The force from an ONNX graph with input ``state`` [batch, 4] (or ``positions`` and ``past_positions``
    [batch, 2] for a policy that estimates velocities) and output ``force`` [batch, 1] (N); a further input
    ``past_forces`` [batch, K] gets the controller's last K forces (newest first)."""

    name = "onnx"

    def __init__(self, path: str | Path):
        try:
            import onnxruntime
        except ImportError:
            raise UsageError("running an ONNX policy needs onnxruntime: pip install 'invpend[export]'") from None
        path = Path(path)
        if not path.is_file():
            raise PolicyError(f"no ONNX policy at {path}")
        try:
            self.session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        except Exception as e:  # onnxruntime raises its own exception types for an unreadable graph
            raise PolicyError(f"{path} is not a readable ONNX policy ({type(e).__name__})") from None
        inputs = self.session.get_inputs()
        self.estimates_velocities = bool(inputs) and inputs[0].name == "positions"
        """The graph takes encoder positions and estimates the velocities itself (``onnx_graph``)."""
        sensed = inputs[:2] if self.estimates_velocities else inputs[:1]
        rest = inputs[len(sensed):]
        if not sensed or any(i.shape[-1] != (2 if self.estimates_velocities else 4) for i in sensed) or (
                self.estimates_velocities and len(sensed) != 2) or len(rest) > 1 or (
                rest and not isinstance(rest[0].shape[-1], int)):
            raise PolicyError(f"{path} does not take a state [batch, 4] or positions and past positions [batch, 2] "
                              "(and past forces [batch, K])")
        self.inputs = [i.name for i in sensed]
        self.past = (rest[0].name, rest[0].shape[-1]) if rest else None
        self.reset()

    def reset(self) -> None:
        self.past_forces = np.zeros((1, self.past[1] if self.past else 0), np.float32)
        self.past_positions = None

    def forces(self, sensed: list[np.ndarray], past_forces: np.ndarray | None = None) -> np.ndarray:
        """Forces (N) for a batch: ``sensed`` is [states (batch, 4)], or [positions, past positions (batch, 2)]
        for a graph that estimates velocities; and, for a graph that reads them, the past forces."""
        feed = {name: np.asarray(v, dtype=np.float32) for name, v in zip(self.inputs, sensed, strict=True)}
        if self.past:
            feed[self.past[0]] = np.asarray(past_forces, dtype=np.float32)
        return self.session.run(None, feed)[0][:, 0]

    def __call__(self, t, state):
        state = np.asarray(state, dtype=np.float32)[None, :]
        if self.estimates_velocities:  # the closed loop's state holds the encoders' readings; the graph estimates
            positions = state[:, [0, 2]]
            past = positions if self.past_positions is None else self.past_positions
            sensed, self.past_positions = [positions, past], positions
        else:
            sensed = [state]
        force = float(self.forces(sensed, self.past_forces)[0])
        self.past_forces = np.concatenate([[[force]], self.past_forces], axis=1)[:, :self.past_forces.shape[1]]
        return force
