"""An exported ONNX policy as a controller (``invpend simulate --controller onnx:FILE``), run by
onnxruntime (the optional ``export`` extra): the same experiments on what would go to the hardware."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from invpend.controllers.base import Controller
from invpend.errors import PolicyError, UsageError


class OnnxController(Controller):
    """The force from an ONNX graph with input ``state`` [batch, 4] and output ``force`` [batch, 1] (N); a
    second input ``past_forces`` [batch, K] gets the controller's last K forces (newest first)."""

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
        if not 1 <= len(inputs) <= 2 or inputs[0].shape[-1] != 4 or (
                len(inputs) == 2 and not isinstance(inputs[1].shape[-1], int)):
            raise PolicyError(f"{path} does not take a state [batch, 4] (and past forces [batch, K])")
        self.input = inputs[0].name
        self.past = (inputs[1].name, inputs[1].shape[-1]) if len(inputs) == 2 else None
        self.reset()

    def reset(self) -> None:
        self.past_forces = np.zeros((1, self.past[1] if self.past else 0), np.float32)

    def forces(self, states: np.ndarray, past_forces: np.ndarray | None = None) -> np.ndarray:
        """Forces (N) for a batch of states (batch, 4) and, for a graph that reads them, the past forces."""
        feed = {self.input: np.asarray(states, dtype=np.float32)}
        if self.past:
            feed[self.past[0]] = np.asarray(past_forces, dtype=np.float32)
        return self.session.run(None, feed)[0][:, 0]

    def __call__(self, t, state):
        force = float(self.forces(np.asarray(state, dtype=np.float32)[None, :], self.past_forces)[0])
        self.past_forces = np.concatenate([[[force]], self.past_forces], axis=1)[:, :self.past_forces.shape[1]]
        return force
