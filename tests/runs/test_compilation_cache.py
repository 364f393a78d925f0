"""The command line's JAX compilation cache: on by default, off on request, and never a number changed."""

import csv
import os
import subprocess
import sys

import pytest

from invpend.host.xla import CACHE_SWITCH, compilation_cache_folder, use_compilation_cache


def test_the_cache_is_in_the_users_cache_folder_unless_placed_or_off(monkeypatch, tmp_path):
    monkeypatch.delenv(CACHE_SWITCH, raising=False)
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR", raising=False)
    # use_compilation_cache sets it for the process it runs in: restored after the test, as the others are
    monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "1")
    import platformdirs

    assert compilation_cache_folder().startswith(platformdirs.user_cache_dir("invpend"))
    monkeypatch.setenv(CACHE_SWITCH, str(tmp_path))
    use_compilation_cache()
    assert os.environ["JAX_COMPILATION_CACHE_DIR"] == str(tmp_path)
    monkeypatch.setenv(CACHE_SWITCH, "off")
    monkeypatch.delenv("JAX_COMPILATION_CACHE_DIR")
    use_compilation_cache()
    assert "JAX_COMPILATION_CACHE_DIR" not in os.environ
    monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", "/the/users/own")
    monkeypatch.setenv(CACHE_SWITCH, str(tmp_path))
    use_compilation_cache()
    assert os.environ["JAX_COMPILATION_CACHE_DIR"] == "/the/users/own"


def _train(out, cache):
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", CACHE_SWITCH)}
    env[CACHE_SWITCH] = str(cache) if cache else "off"
    subprocess.run([sys.executable, "-m", "invpend", "train", "--preset", "efficient", "--seed", "1",
                    "--max-episodes", "3", "--out", str(out)], env=env, check=True, capture_output=True)
    with open(out / "progress.csv") as f:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(f)]


@pytest.mark.slow
def test_a_run_from_the_cache_gives_the_same_numbers(tmp_path):
    cache = tmp_path / "cache"
    without = _train(tmp_path / "without", None)
    filling = _train(tmp_path / "filling", cache)
    assert any(cache.iterdir()), "the run wrote nothing into the cache"
    from_cache = _train(tmp_path / "from-cache", cache)
    assert len(without) == 3 and without == filling == from_cache


LIBRARY_RUN = """
import sys, pathlib, jax, invpend
from invpend.envs.task import TaskConfig
tmp, cache = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
assert jax.config.jax_compilation_cache_dir is None
least = jax.config.jax_persistent_cache_min_compile_time_secs
cfg = invpend.make_config(preset="efficient").replace(max_episodes=1, task=TaskConfig(duration=1.0), true_q0_every=100)
invpend.train(cfg, tmp / "run-off", compilation_cache=False)
print("off", cache.exists() and any(cache.iterdir()))
invpend.train(cfg, tmp / "run")
written = set(cache.iterdir())
print("on", len(written) > 0, jax.config.jax_compilation_cache_dir is None,
      jax.config.jax_persistent_cache_min_compile_time_secs == least)
jax.jit(lambda a: a * 3.25 + 1.5)(jax.numpy.arange(7.0)).block_until_ready()  # compiled after the run
print("after", set(cache.iterdir()) == written)
"""


def test_the_librarys_train_keeps_a_cache_for_the_run_only_and_restores_jax(tmp_path):
    """invpend.train caches its compiled programs in the command line's folder and leaves JAX's configuration as it
    found it: a program compiled after the run is not cached; ``compilation_cache=False`` caches nothing."""
    env = {k: v for k, v in os.environ.items() if k not in ("JAX_COMPILATION_CACHE_DIR", CACHE_SWITCH)}
    env[CACHE_SWITCH] = str(tmp_path / "cache")
    done = subprocess.run([sys.executable, "-c", LIBRARY_RUN, str(tmp_path), str(tmp_path / "cache")], env=env,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split("\n")[:3] == ["off False", "on True True True", "after True"], done.stdout


def test_the_librarys_train_leaves_a_callers_own_cache_alone(monkeypatch, tmp_path):
    import jax

    import invpend
    from invpend.envs.task import TaskConfig

    theirs = jax.config.jax_compilation_cache_dir  # the test suite's own (tests/conftest.py)
    assert theirs is not None
    monkeypatch.setenv(CACHE_SWITCH, str(tmp_path / "cache"))
    cfg = invpend.make_config(preset="efficient").replace(max_episodes=1, task=TaskConfig(duration=1.0),
                                                          true_q0_every=100)
    invpend.train(cfg, tmp_path / "run")
    assert jax.config.jax_compilation_cache_dir == theirs and not (tmp_path / "cache").exists()
    with pytest.raises(TypeError, match="compilation_cache must be True or False"):
        invpend.train(cfg, tmp_path / "run-bad", compilation_cache="yes")
