"""Each classical controller exported as C for a rig (``invpend export --controller NAME --rig RIG.toml``): its
largest difference from its Python twin over 25 s in the rig's unit, its size and its cost per call, on the paper's
plant and on the shared real rig's fit.

    python bench/export_controllers.py [--calls 200000]

- difference: the C and the Python twin (the law, then ``invpend run``'s supervisor, float64) fed the same readings
  of the C's own closed loop (25 s from hanging, the balance controllers from 0.1 rad), the largest gap in the
  rig's unit, and beside it the rig's full command;
- size: the compiled object's text (code and constants) and the state (``sizeof(invpend_t)``), from ``size`` on the
  object built by this machine's ``cc -O2`` (this host's instruction set: a Cortex-M build differs, and is not made
  here);
- cost: ns a call of the C (a loop over the run's recorded readings, timed by the C itself) and of the Python twin,
  side by side in one run, and their ratio.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "export"))

import harness  # noqa: E402
from test_controllers_c import CONTROLLERS, REAL_FIT, Exported, Twin, _start  # noqa: E402

from invpend.cli import main as invpend  # noqa: E402
from invpend.evaluation.simulate import simulate  # noqa: E402
from invpend.rig.params import PlantParams  # noqa: E402
from invpend.rig.rigfile import RigFile, load_rig, write_rig  # noqa: E402

TIMER = r"""#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "controller.h"
int main(int argc, char **argv)
{
    int n = atoi(argv[1]), calls = atoi(argv[2]), i;
    float *x = malloc(sizeof(float) * n), *th = malloc(sizeof(float) * n), sink = 0.0f;
    struct timespec a, b;
    invpend_t c;
    for (i = 0; i < n; ++i) if (scanf("%f %f", &x[i], &th[i]) != 2) return 1;
    invpend_init(&c);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (i = 0; i < calls; ++i) {
        if (i % n == 0) invpend_init(&c);
        sink += invpend_step(&c, x[i % n], th[i % n]);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%.3f %zu %f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / calls, sizeof(invpend_t),
           (double)sink);
    return 0;
}
"""


def measure(folder: Path, name: str, rig_path: Path, calls: int) -> dict:
    rig = load_rig(rig_path)
    folder = folder / f"{rig_path.stem}-{name}"  # a library of its own: the loader keeps the first of a path
    folder.mkdir()
    out = folder / "controller.c"
    assert invpend(["export", "--controller", name, "--rig", str(rig_path), "--format", "c", "--out", str(out)]) == 0
    flags = ["-std=c99", "-O2", f"-I{folder}"]
    subprocess.run(["cc", *flags, "-shared", "-fPIC", str(out), "-o", str(folder / "lib.so"), "-lm"], check=True)
    subprocess.run(["cc", *flags, "-c", str(out), "-o", str(folder / "controller.o")], check=True)
    text = int(subprocess.run(["size", str(folder / "controller.o")], capture_output=True, text=True, check=True)
               .stdout.splitlines()[1].split()[0])
    (folder / "timer.c").write_text(TIMER)
    subprocess.run(["cc", *flags, str(folder / "timer.c"), str(out), "-o", str(folder / "timer"), "-lm"], check=True)
    exported = Exported(folder / "lib.so", rig.command.gain)
    run = simulate(exported, rig.plant, initial_state=_start(name), duration=25.0, estimate=True)
    twin = Twin(name, rig)
    exported.reset()
    period = rig.plant.control_period
    previous, worst, states = None, 0.0, []
    for x, _, theta, _ in run.states[:-1]:
        now = np.array([x, theta])
        rates = np.zeros(2) if previous is None else (now - previous) * (1.0 / period)
        previous = now
        states.append(np.array([x, rates[0], theta, rates[1]]))
        c = exported.command(float(np.float32(x)), float(np.float32(theta)))
        worst = max(worst, abs(c - twin(0.0, states[-1]) / rig.command.gain))
    readings = "\n".join(f"{x:.9g} {theta:.9g}" for x, _, theta, _ in run.states[:-1])
    timed = subprocess.run([str(folder / "timer"), str(len(states)), str(calls)], input=readings, capture_output=True,
                           text=True, check=True).stdout.split()
    twin.reset()
    start = time.perf_counter()
    for s in states:
        twin(0.0, s)
    python_ns = (time.perf_counter() - start) / len(states) * 1e9
    return {"worst": worst, "limit": rig.command.limit(rig.plant), "unit": rig.command.unit, "text": text,
            "state": int(timed[1]), "c_ns": float(timed[0]), "python_ns": python_ns}


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--calls", type=int, default=200_000, help="calls of the C timed (default 200000)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        paper = folder / "paper.toml"
        write_rig(paper, RigFile(PlantParams()))
        print(harness.head("rig", "controller", "largest difference from Python", "text, bytes", "state, bytes",
                           "C ns a call", "Python µs a call", "Python / C"))
        for label, rig_path in (("paper's plant (N)", paper), ("real rig's fit (duty)", REAL_FIT)):
            for name in CONTROLLERS:
                m = measure(folder, name, rig_path, args.calls)
                print(f"| {label} | {name} | {m['worst']:.2g} {m['unit']} of ±{m['limit']:g} | {m['text']} | "
                      f"{m['state']} | {m['c_ns']:.0f} | {m['python_ns'] / 1000:.1f} | "
                      f"{m['python_ns'] / m['c_ns']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
