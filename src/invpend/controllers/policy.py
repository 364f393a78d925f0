"""A trained actor as a controller, run with numpy alone (no JAX): the form to take it out of Python.

``policy.npz`` holds the dense layers as ``w0, b0, w1, b1, ...`` (kernels shaped (inputs, outputs));
``policy.json`` names the observation layout, the activations and the force limit.
"""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path

import numpy as np

from invpend.controllers.base import Controller


class PolicyError(ValueError):
    """A policy folder is missing or unreadable."""


class PolicyController(Controller):
    name = "policy"

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], activations: list[str], force_limit: float):
        self.weights = weights
        self.activations = activations
        self.force_limit = float(force_limit)

    def action(self, obs: np.ndarray) -> float:
        """The normalised action in [-1, 1] for one observation."""
        h = np.asarray(obs, dtype=np.float32)
        for (w, b), act in zip(self.weights, self.activations):
            h = h @ w + b
            h = np.maximum(h, 0) if act == "relu" else np.tanh(h)
        return float(h[0])

    def __call__(self, t, state):
        x, x_dot, theta, theta_dot = (float(v) for v in state)
        obs = np.array([math.sin(theta), math.cos(theta), theta_dot, x, x_dot], dtype=np.float32)
        return self.action(obs) * self.force_limit


def load_policy(run_dir: str | Path) -> PolicyController:
    run_dir = Path(run_dir)
    meta_path, weights_path = run_dir / "policy.json", run_dir / "policy.npz"
    if not meta_path.is_file() or not weights_path.is_file():
        raise PolicyError(f"no trained policy in {run_dir} (expected policy.json and policy.npz)")
    try:
        meta = json.loads(meta_path.read_text())
        with np.load(weights_path, allow_pickle=False) as z:
            layers = [(z[f"w{i}"], z[f"b{i}"]) for i in range(int(meta["layers"]))]
        if meta.get("format") != "invpend-policy-1":
            raise PolicyError(f"policy in {run_dir} has an unknown format {meta.get('format')!r}")
        return PolicyController(layers, list(meta["activations"]), float(meta["force_limit"]))
    except PolicyError:
        raise
    except (OSError, KeyError, ValueError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise PolicyError(f"policy in {run_dir} is corrupt or unreadable ({type(e).__name__})") from None


def load_policy_controller(run_dir: str | Path, params=None) -> PolicyController:
    """``policy:DIR`` of ``invpend simulate``; the force limit is the plant's if given."""
    ctl = load_policy(run_dir)
    if params is not None:
        ctl.force_limit = params.force_limit
    return ctl
