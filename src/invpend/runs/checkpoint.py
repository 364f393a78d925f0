"""Checkpoints: everything a run needs to continue exactly where it stopped, written atomically.

A checkpoint is one ``.npz`` file (a zip, whose CRC catches corruption): the leaves of the run's
:class:`~invpend.training.episode.Carry` (agent, optimisers, replay pools, noise and RNG state) and a JSON
record of the progress rows and the configuration it belongs to. It is written to a temporary file in
the same folder, flushed to disk and renamed over the old one, so a kill at any moment leaves either
the old checkpoint or the new one, never half of one.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

from invpend._jax import jax, jnp
from invpend.errors import CheckpointError
from invpend.host.files import atomic_write

FORMAT = "invpend-checkpoint-1"

__all__ = ["FORMAT", "CheckpointError", "load", "save"]


def _trim(carry):
    """The replay pool is saved only up to its fill level (it is mostly empty early in a run)."""
    size = int(carry.replay.size)
    data = type(carry.replay.data)(*(None if a is None else np.asarray(a)[:size] for a in carry.replay.data))
    return carry._replace(replay=carry.replay._replace(data=data))


def save(path: Path, carry, meta: dict, extra=None) -> None:
    """Write ``carry``, the JSON-able ``meta`` and ``extra`` (any pytree of arrays, such as kept policies)."""
    leaves = jax.tree_util.tree_leaves(jax.device_get(_trim(carry)))
    arrays = {f"leaf_{i:04d}": np.asarray(a) for i, a in enumerate(leaves)}
    for i, a in enumerate(jax.tree_util.tree_leaves(jax.device_get(extra))):
        arrays[f"extra_{i:04d}"] = np.asarray(a)
    arrays["meta"] = np.array(json.dumps({"format": FORMAT, **meta}))
    atomic_write(Path(path), lambda f: np.savez(f, **arrays))  # type: ignore[arg-type]  # numpy stubs: kwds


def load(path: Path, template, extra_template=None):
    """The carry stored at ``path``, shaped like ``template`` (a fresh carry of the same config), its
    metadata and its extra pytree, shaped like ``extra_template`` (None if it has none). Raises
    :class:`CheckpointError` with a one-line reason."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            stored = [z[name] for name in sorted(f for f in z.files if f.startswith("leaf_"))]
            stored_extra = [z[name] for name in sorted(f for f in z.files if f.startswith("extra_"))]
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError, json.JSONDecodeError) as e:
        raise CheckpointError(f"checkpoint {path} is corrupt or unreadable ({type(e).__name__})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"checkpoint {path} has format {meta.get('format')!r}, expected {FORMAT}")
    leaves, treedef = jax.tree_util.tree_flatten(template)
    if len(stored) != len(leaves):
        raise CheckpointError(f"checkpoint {path} does not match this configuration (different agent structure)")
    size = None
    out = []
    replay_leaves = {id(a) for a in jax.tree_util.tree_leaves(template.replay.data)}
    for ref, got in zip(leaves, stored, strict=False):
        ref_np = np.asarray(ref)
        if id(ref) in replay_leaves:
            if got.shape[1:] != ref_np.shape[1:] or got.shape[0] > ref_np.shape[0]:
                raise CheckpointError(f"checkpoint {path} does not match this configuration (replay shape)")
            full = np.zeros_like(ref_np)
            full[: got.shape[0]] = got
            size = got.shape[0]
            got = full
        elif got.shape != ref_np.shape or got.dtype != ref_np.dtype:
            raise CheckpointError(f"checkpoint {path} does not match this configuration "
                                  f"(array {got.shape} vs {ref_np.shape})")
        out.append(jnp.asarray(got))
    carry = jax.tree_util.tree_unflatten(treedef, out)
    if size is not None and int(carry.replay.size) != size:
        raise CheckpointError(f"checkpoint {path} is inconsistent (replay size)")
    return carry, meta, _extra(path, stored_extra, extra_template)


def _extra(path, stored: list, template):
    if template is None or not stored:
        return None
    leaves, treedef = jax.tree_util.tree_flatten(template)
    if len(stored) != len(leaves) or any(np.shape(a) != np.shape(b) for a, b in zip(stored, leaves, strict=True)):
        raise CheckpointError(f"checkpoint {path} does not match this configuration (kept policies)")
    return jax.tree_util.tree_unflatten(treedef, [jnp.asarray(a) for a in stored])
