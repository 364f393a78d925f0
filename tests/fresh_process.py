"""Code run in a new Python process, for what a fresh process does (what importing something imports)."""

import subprocess
import sys

JAX_LOADED = "print(any(m == 'jax' or m.startswith('jax.') for m in sys.modules))"


def loads_jax(code: str) -> bool:
    """Whether running ``code`` in a new process imports JAX (the code must succeed)."""
    done = subprocess.run([sys.executable, "-c", f"import sys\n{code}\n{JAX_LOADED}"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()[-1] == "True"
