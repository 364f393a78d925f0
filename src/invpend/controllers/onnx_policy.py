"""An exported ONNX policy as a controller (``invpend simulate --controller onnx:FILE``), run by
onnxruntime (the optional ``export`` extra): the same experiments on what would go to the hardware."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from invpend.controllers.base import Controller
from invpend.errors import PolicyError, UsageError


class OnnxController(Controller):
    """The force from an ONNX graph with input ``state`` [batch, 4] and output ``force`` [batch, 1] (N)."""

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
        if len(inputs) != 1 or inputs[0].shape[-1] != 4:
            raise PolicyError(f"{path} does not take a state [batch, 4]")
        self.input = inputs[0].name

    def forces(self, states: np.ndarray) -> np.ndarray:
        """Forces (N) for a batch of states (batch, 4)."""
        return self.session.run(None, {self.input: np.asarray(states, dtype=np.float32)})[0][:, 0]

    def __call__(self, t, state):
        return float(self.forces(np.asarray(state, dtype=np.float32)[None, :])[0])
