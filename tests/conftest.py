"""Shared fixtures, and one JAX compilation cache for the test session.

Many tests train the same small configurations, each in a new ``jax.jit`` (the trainer builds its episode
per run) or a new process (the CLI's tests), and so compile the same programs again and again. JAX's
persistent cache, in a folder that lives as long as the session, compiles each once: measured on
``tests/training/test_training.py`` and ``tests/training/test_validation.py``, 431 s without it, 261 s with it. A
compiled program is the same program from the cache, so no number changes (``bench/compile_cache.py`` checks that).
Subprocesses inherit the folder through the environment; a cache the caller set is left alone.
"""

import atexit
import os
import shutil
import sys
import tempfile

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # before JAX is imported, which reads it
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="invpend-test-jax-cache-")
    atexit.register(shutil.rmtree, os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
    if "jax" in sys.modules:  # imported already (by a plugin): tell it too
        sys.modules["jax"].config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])

import numpy as np
import pytest

from invpend.rig.params import PlantParams

SHARED_RUNS = ("trained_run", "patient_guarded_run", "efficient_run")
"""The session's training runs that tests of several files share."""
LONGEST_FIRST = ("tests/reproduction/test_report.py", *SHARED_RUNS)
"""The groups of tests that take longest, started first so that no worker is left with one at the end."""


def pytest_collection_modifyitems(config, items):
    """With pytest-xdist (``-n 2 --dist loadgroup``, as CI runs): the tests of one file run in one worker, and so do
    the tests that share a session's run, which a worker of their own would train again; the longest groups first."""
    if not config.pluginmanager.hasplugin("xdist"):
        return
    for item in items:
        shared = [name for name in SHARED_RUNS if name in item.fixturenames]
        item.add_marker(pytest.mark.xdist_group(shared[0] if shared else item.nodeid.split("::")[0]))

    def order(item):
        group = next(m.args[0] for m in item.iter_markers("xdist_group"))
        return LONGEST_FIRST.index(group) if group in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=order)


@pytest.fixture
def params():
    return PlantParams()


@pytest.fixture
def rng():
    return np.random.default_rng(0)


@pytest.fixture(scope="session")
def trained_run(tmp_path_factory):
    """Improved DDPG, fast preset, trained to its first behavioural success within its budget (the setup
    ``nominal`` of ``learning_setups.py``; about half a minute): ``(RunResult, TrainConfig)``. Shared by the
    learning and the export tests."""
    from learning_setups import SETUPS

    from invpend.runs.runner import train

    cfg = SETUPS["nominal"].config()
    return train(cfg, tmp_path_factory.mktemp("trained") / "run"), cfg


@pytest.fixture(scope="session")
def patient_guarded_run(tmp_path_factory):
    """Improved DDPG, fast preset with the track's ends guarded in training, trained on with patience after its
    first success (the setup ``nominal-patience``): ``(RunResult, TrainConfig)``. Up to its first success it is
    the run of the setup ``guard`` (the patience acts only after it), so the guard's learning test and the
    kept-policy test share it."""
    from learning_setups import SETUPS

    from invpend.runs.runner import train

    cfg = SETUPS["nominal-patience"].config()
    return train(cfg, tmp_path_factory.mktemp("patient") / "run"), cfg


@pytest.fixture(scope="session")
def efficient_run(tmp_path_factory):
    """Improved DDPG, ``--preset efficient``, stopped at its first controller (the setup ``efficient``): a policy
    that holds the validation suite. Shared by the learning test and the rig's (``tests/deploy``)."""
    from learning_setups import SETUPS

    from invpend.runs.runner import train

    return train(SETUPS["efficient"].config(), tmp_path_factory.mktemp("efficient") / "run")


@pytest.fixture
def float64():
    """JAX's float64 for tests of the building blocks (the plant, the episode, the pools), in the precision the
    trainer runs them in. invpend's entry points enter this scope themselves; nothing is set globally."""
    import jax

    with jax.enable_x64(True):
        yield
