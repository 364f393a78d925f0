"""Control steps per second of the plant: invpend's JAX plant against a plain vectorised numpy RK4
of the same equations, side by side in one run, one plant and 10,000 plants batched.

    python bench/plant.py [--plants 10000] [--steps 200] [--repeats 5]

Prints a Markdown table with the ratio JAX / numpy. Ratios, not absolute times, are what carry
from one machine to another: the two run in the same process, one after the other.
"""

from __future__ import annotations

import time

import harness
import jax
import jax.numpy as jnp
import numpy as np

from invpend.rig.params import PlantParams
from invpend.rig.plant import constants, rollout


def numpy_rk4_rollout(state, forces, p: PlantParams, dt=0.02):
    """A straightforward numpy RK4 (state arrays of shape (4, N)), the baseline."""
    M, m, l, b, bp, g, J = (p.cart_mass, p.pole_mass, p.pole_half_length, p.cart_friction,
                            p.pivot_friction, p.gravity, p.pole_centroid_inertia)
    h = dt / p.substeps

    def f(s, u):
        xd, th, thd = s[1], s[2], s[3]
        sn, cs = np.sin(th), np.cos(th)
        a11, a12, a22 = M + m, m * l * cs, J + m * l * l
        r1 = u - b * xd + m * l * sn * thd**2
        r2 = m * g * l * sn - bp * thd
        det = a11 * a22 - a12 * a12
        return np.stack([xd, (a22 * r1 - a12 * r2) / det, thd, (a11 * r2 - a12 * r1) / det])

    s = state
    for u in forces:
        u = np.clip(u, -p.force_limit, p.force_limit)
        for _ in range(p.substeps):
            k1 = f(s, u)
            k2 = f(s + 0.5 * h * k1, u)
            k3 = f(s + 0.5 * h * k2, u)
            k4 = f(s + h * k3, u)
            s = s + (h / 6) * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


def best_time(fn, repeats):
    fn()  # warm up (and compile)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main():
    with jax.enable_x64(True):  # the plant as invpend's entry points run it
        _main()


def _main():
    ap = harness.parser(__doc__)
    ap.add_argument("--plants", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()

    p = PlantParams()
    c = constants(p)
    rng = np.random.default_rng(0)
    rows = []
    for n in (1, args.plants):
        forces = rng.uniform(-15, 15, (args.steps, n))
        s0 = np.tile(np.array([[0.0], [0.0], [np.pi - 0.1], [0.0]]), (1, n))
        batched = jax.jit(jax.vmap(lambda s, u: rollout(s, u, jnp.zeros_like(u), c, p.substeps), in_axes=(1, 1)))
        s0_j, f_j = jnp.asarray(s0), jnp.asarray(forces)
        t_jax = best_time(lambda b=batched, s=s0_j, f=f_j: b(s, f).block_until_ready(), args.repeats)
        t_np = best_time(lambda s=s0, f=forces: numpy_rk4_rollout(s, f, p), args.repeats)
        final_jax = np.asarray(batched(s0_j, f_j))[:, -1, :].T
        agree = np.max(np.abs(final_jax - numpy_rk4_rollout(s0, forces, p)))
        steps = args.steps * n
        rows.append((n, steps / t_jax, steps / t_np, t_np / t_jax, agree))

    print(f"plant control steps per second ({args.steps} steps, 10 RK4 substeps each, best of {args.repeats})\n")
    print(harness.head("plants:", "JAX (steps/s):", "numpy (steps/s):", "JAX / numpy:", "max state difference:"))
    for n, sj, sn, ratio, agree in rows:
        print(harness.row(f"{n:,}", f"{sj:,.0f}", f"{sn:,.0f}", f"{ratio:.1f}x", f"{agree:.1e}"))


if __name__ == "__main__":
    main()
