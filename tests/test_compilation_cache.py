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
