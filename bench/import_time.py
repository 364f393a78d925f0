"""How long the package takes to import, and what of it is JAX's and its dtypes' (``ml_dtypes``, whose 0.7.0 took a
second to load on the project's machines): each module imported in a fresh process, several times, the median wall
seconds and the installed versions reported, and each as a multiple of ``invpend --help``'s (which imports neither JAX
nor scipy).

    python bench/import_time.py [--repeats 5]
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time
from importlib.metadata import version

import harness

MODULES = ("numpy", "ml_dtypes", "jax", "invpend", "invpend.identify.fit", "invpend.training.episode")


def seconds(code: list[str]) -> float:
    """The wall seconds of ``python CODE`` in a fresh process."""
    start = time.perf_counter()
    subprocess.run([sys.executable, *code], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(", ".join(f"{p} {version(p)}" for p in ("numpy", "ml_dtypes", "jax", "scipy")) + "\n")
    base = statistics.median(seconds(["-c", "pass"]) for _ in range(args.repeats))
    cli = statistics.median(seconds(["-m", "invpend", "--help"]) for _ in range(args.repeats)) - base
    print(harness.head("import", "s (median, the interpreter's start taken off):", "× `invpend --help`'s"))
    for module in MODULES:
        s = statistics.median(seconds(["-c", f"import {module}"]) for _ in range(args.repeats)) - base
        print(harness.row(f"`{module}`", f"{s:.2f}", f"{s / cli:.1f}"))
    print(harness.row("`invpend --help`", f"{cli:.2f}", "1"))


if __name__ == "__main__":
    main()
