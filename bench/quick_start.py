"""How fast short jobs start: command-line calls that compile nothing, and making and stepping the Gymnasium
environment, each as a new process, against ``python -c "import numpy"`` in the same run (interleaved rounds, the
median of each; the ratio is what carries to another machine).

    python bench/quick_start.py [--rounds 5]
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time

import harness

ENV = ("import gymnasium as gym, invpend; env = gym.make(invpend.ENV_ID); env.reset(seed=0)\n"
       "for _ in range(1250): env.step(env.action_space.sample())")
CASES = {
    'python -c "import numpy"': [sys.executable, "-c", "import numpy"],
    "invpend --version": [sys.executable, "-m", "invpend", "--version"],
    "invpend --help": [sys.executable, "-m", "invpend", "--help"],
    "invpend simulate --help": [sys.executable, "-m", "invpend", "simulate", "--help"],
    "invpend frobnicate (a parse error)": [sys.executable, "-m", "invpend", "frobnicate"],
    "invpend simulate --set pole_mass=-1 (a bad value)": [sys.executable, "-m", "invpend", "simulate", "--set",
                                                          "pole_mass=-1"],
    "invpend simulate --controller lqr (10 s)": [sys.executable, "-m", "invpend", "simulate",
                                                               "--controller", "lqr"],
    "invpend simulate --controller energy-lqr (10 s)": [sys.executable, "-m", "invpend", "simulate"],
    "gym.make(invpend.ENV_ID) and 1250 steps": [sys.executable, "-c", ENV],
    'python -c "import jax"': [sys.executable, "-c", "import jax"],
}


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, INVPEND_COMPILATION_CACHE=cache)
        env.pop("JAX_COMPILATION_CACHE_DIR", None)
        for argv in CASES.values():  # fill the cache and the OS's file cache: every round then starts warm
            subprocess.run(argv, env=env, capture_output=True)
        times = {name: [] for name in CASES}
        for _ in range(args.rounds):
            for name, argv in CASES.items():
                start = time.perf_counter()
                subprocess.run(argv, env=env, capture_output=True)
                times[name].append(time.perf_counter() - start)
    base = statistics.median(times['python -c "import numpy"'])
    print(f"\nmedians of {args.rounds} interleaved rounds, each a new process\n")
    print(harness.head("call", "wall s:", '× `python -c "import numpy"`:'))
    for name, values in times.items():
        median = statistics.median(values)
        print(harness.row(name, f"{median:.2f}", f"{median / base:.1f}"))


if __name__ == "__main__":
    main()
