"""Do two versions of invpend compute the same numbers? Short runs of every agent and preset, runs with every rig
effect on, ``simulate`` and ``robustness`` outputs with rig effects, and steps of the Gymnasium, vector and gymnax
environments, made by this tree and by another commit side by side in one run, then compared file by file (a
run's ``progress.csv`` without its wall-time column and ``policy.json`` by the columns and keys both write,
``policy.npz`` array by array, the rest byte for byte).

    python bench/same_numbers.py --against 7f77597            # exit 1 and the differing files if any differ

A move or a rewrite of wiring must leave every file identical on the machine it runs on. A change of arithmetic (numpy
for XLA) may not: ``--approximate 'sim-*'`` compares the files it names number by number within ``--atol``, and every
differing file's largest difference is printed.
"""

from __future__ import annotations

import csv
import filecmp
import fnmatch
import json
import os
import subprocess
import sys
import tempfile
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import harness
import numpy as np

HERE = Path(__file__).resolve().parents[1]
AGENTS = ("ddpg", "improved-ddpg", "td3", "sac")
PRESETS = ("paper", "fast", "efficient", "hardware")
EFFECTS = ["actuator_lag=0.02", "force_deadband=0.3", "coulomb_friction=0.4", "x_resolution=5e-5",
           "theta_counts=2048", "pivot_friction=0.002"]
EFFECTS_CONFIG = """\
randomize = ["pole_mass=0.5x:2x", "actuator_lag=0:0.05", "obs_noise=0:0.005", "action_delay=0:2",
             "theta_counts=1024:4096", "coulomb_friction=0:1"]
eval_every = 1
validate_on = "randomised"
track_guard = true
[agent_config]
past_commands = 2
[plant]
x_resolution = 5e-5
force_deadband = 0.2
"""

STEPS = textwrap.dedent("""\
    import sys, numpy as np, gymnasium as gym, invpend
    try:  # the layout by layer, or the flat one before it
        from invpend.rig.params import PlantParams
    except ImportError:
        from invpend.params import PlantParams
    out = sys.argv[1]
    p = PlantParams(actuator_lag=0.02, force_deadband=0.3, coulomb_friction=0.4, pivot_friction=0.002)
    rng = np.random.default_rng(0)
    env = gym.make(invpend.ENV_ID, params=p, initial="random-hanging")
    env.reset(seed=1)
    rows = []
    for _ in range(400):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 1).astype(np.float32))
        rows.append(np.concatenate([obs, [r, info["force"]], info["state"]]))
        if term or trunc:
            env.reset()
    np.save(out + "/gym.npy", np.array(rows))
    venv = gym.make_vec(invpend.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point",
                        params=[p, p.replace(pole_mass=0.3), PlantParams()])
    venv.reset(seed=2)
    rows = []
    for _ in range(200):
        obs, r, term, trunc, info = venv.step(rng.uniform(-1, 1, (3, 1)).astype(np.float32))
        rows.append(np.concatenate([obs.ravel(), r, info["force"], info["state"].ravel()]))
    np.save(out + "/vector.npy", np.array(rows))
    try:
        import jax
        try:
            from invpend.envs.gymnax_env import CartPoleSwingUp
        except ImportError:
            from invpend.functional import CartPoleSwingUp
    except ImportError:
        sys.exit(0)
    fenv = CartPoleSwingUp(initial="random-hanging")
    params = fenv.default_params
    key = jax.random.PRNGKey(3)
    obs, state = fenv.reset(key, params)
    rows = []
    for i in range(200):
        a = jax.numpy.asarray(rng.uniform(-1, 1, 1), jax.numpy.float32)
        obs, state, r = fenv.step(jax.random.fold_in(key, i), state, a, params)[:3]
        rows.append(np.concatenate([np.asarray(obs), [float(r)]]))
    np.save(out + "/gymnax.npy", np.array(rows))
""")


def cases() -> list[list[str]]:
    """The invpend commands of one side, each writing into the current folder."""
    runs = []
    for agent in AGENTS:
        for preset in PRESETS:
            runs.append(["train", "--agent", agent, "--preset", preset, "--seed", "1", "--max-episodes", "2",
                         "--stop", "none", "--out", f"train-{agent}-{preset}"])
        runs.append(["train", "--agent", agent, "--preset", "fast", "--config", "effects.toml", "--seed",
                     "2", "--max-episodes", "2", "--stop", "none", "--out", f"train-{agent}-effects"])
    return runs


def after_training() -> list[list[str]]:
    sets = [a for e in EFFECTS for a in ("--set", e)]
    policy = "policy:train-improved-ddpg-effects"
    sims = []
    for name, ctl, scenario in (("energy", "energy-lqr", "pulse"), ("pid", "pid", "white-noise"),
                                ("lqr", "lqr", "pulse"), ("policy", policy, "white-noise")):
        sims.append(["simulate", "--controller", ctl, "--scenario", scenario, *sets, "--out", f"sim-{name}.csv",
                     "--json"])
    for name, grid in (("lag-noise", ["actuator_lag=0:0.05:3", "obs_noise=0:0.01:2"]),
                       ("delay-encoder", ["action_delay=0:1:2", "theta_counts=1024:4096:2"])):
        axes = [a for g in grid for a in ("--grid", g)]
        sims.append(["robustness", "--controller", "energy-lqr", "--controller", policy, *axes, "--duration", "6",
                     "--out", f"robust-{name}"])
    return sims


def run_side(root: Path, out: Path, workers: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "effects.toml").write_text(EFFECTS_CONFIG)
    env = {**os.environ, "PYTHONPATH": str(root / "src")}

    def call(args):
        name = args[args.index("--out") + 1] if "--out" in args else args[0]
        done = subprocess.run([sys.executable, "-m", "invpend", *args], env=env, cwd=out, capture_output=True,
                              text=True)
        if done.returncode:
            raise SystemExit(f"{root}: invpend {' '.join(args)} failed:\n{done.stderr[-2000:]}")
        if "--json" in args:
            (out / name).with_suffix(".json").write_text(done.stdout)

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(call, cases()))
        list(pool.map(call, after_training()))
    script = out / "steps.py"
    script.write_text(STEPS)
    subprocess.run([sys.executable, str(script), str(out)], env=env, check=True)


def same(a: Path, b: Path) -> bool:
    if a.name == "progress.csv":
        # the columns both versions write: a column one of them adds is new, not a changed number
        shared = set(next(csv.reader(a.open()))) & set(next(csv.reader(b.open()))) - {"wall_s"}

        def rows(p):
            return [{k: v for k, v in r.items() if k in shared} for r in csv.DictReader(p.open())]
        return rows(a) == rows(b)
    if a.name.endswith("policy.json"):
        # the keys both versions write: a key one of them adds (a new fact recorded) is new, not a changed number
        x, y = json.loads(a.read_text()), json.loads(b.read_text())
        return all(x[k] == y[k] for k in set(x) & set(y))
    if a.suffix in (".npz", ".npy"):
        x, y = np.load(a, allow_pickle=False), np.load(b, allow_pickle=False)
        if a.suffix == ".npy":
            return x.shape == y.shape and x.tobytes() == y.tobytes()
        return sorted(x.files) == sorted(y.files) and all(x[k].tobytes() == y[k].tobytes() for k in x.files)
    return filecmp.cmp(a, b, shallow=False)


def numbers(path: Path) -> np.ndarray:
    """Every number in a CSV or JSON file, in order (NaN for a value that is not one)."""
    if path.suffix == ".json":
        values: list = []

        def walk(v):
            if isinstance(v, dict):
                for k in sorted(v):
                    walk(v[k])
            elif isinstance(v, list):
                for x in v:
                    walk(x)
            elif isinstance(v, bool) or v is None:
                values.append(float(bool(v)))
            elif isinstance(v, (int, float)):
                values.append(float(v))
        walk(json.loads(path.read_text()))
        return np.asarray(values)
    if path.suffix == ".npy":
        return np.load(path, allow_pickle=False).astype(float).ravel()
    rows = list(csv.reader(path.open()))[1:]
    return np.asarray([float(x) if _is_number(x) else np.nan for r in rows for x in r])


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def largest_difference(a: Path, b: Path) -> float:
    """The largest absolute difference between the two files' numbers (inf if they hold different counts)."""
    try:
        x, y = numbers(a), numbers(b)
    except (ValueError, OSError):
        return float("inf")
    if x.shape != y.shape:
        return float("inf")
    both_nan = np.isnan(x) & np.isnan(y)
    return float(np.max(np.where(both_nan, 0.0, np.abs(x - y)), initial=0.0))


COMPARED = ("progress.csv", "policy.npz", "last-policy.npz", "policy.json", ".csv", ".json", ".npy")
SKIPPED = ("config.toml", "checkpoint", "metadata", "steps.py", "effects.toml")


def compare(left: Path, right: Path, approximate: tuple[str, ...] = (), atol: float = 1e-9) -> list[str]:
    """The files of ``left`` that differ from ``right``'s (those matching a glob of ``approximate`` by more than
    ``atol`` in a number), each printed with its largest difference."""
    differ, close, checked = [], 0, 0
    for a in sorted(left.rglob("*")):
        rel = a.relative_to(left)
        if a.is_dir() or any(s in a.name for s in SKIPPED) or not a.name.endswith(COMPARED):
            continue
        b = right / rel
        checked += 1
        if b.exists() and same(a, b):
            continue
        gap = largest_difference(a, b) if b.exists() else float("inf")
        within = any(fnmatch.fnmatch(str(rel), g) for g in approximate) and gap <= atol
        close += within
        print(f"{'within --atol' if within else 'differs'}: {rel} (largest difference {gap:.3g})")
        if not within:
            differ.append(str(rel))
    print(f"{checked} files compared, {len(differ)} differ, {close} more within {atol:g} where approximate")
    return differ


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--against", required=True, metavar="COMMIT", 
                    help="the other version (a commit of this repository)")
    ap.add_argument("--out", type=Path, help="keep both sides' files here (default: a temporary folder)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--approximate", action="append", default=[], metavar="GLOB",
                    help="files (relative paths, shell globs) compared number by number within --atol")
    ap.add_argument("--atol", type=float, default=1e-9, help="the largest difference an approximate file may hold")
    args = ap.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="same-numbers-"))
    other = work / "other-tree"
    if not other.exists():
        subprocess.run(["git", "-C", str(HERE), "worktree", "add", "--detach", str(other), args.against], check=True,
                       capture_output=True)
    try:
        with ThreadPoolExecutor(2) as pool:
            jobs = [pool.submit(run_side, HERE, work / "this", max(1, args.workers // 2))]
            if not (work / "other" / "steps.py").exists():  # kept from an earlier call with the same --out
                jobs.append(pool.submit(run_side, other, work / "other", max(1, args.workers // 2)))
            for job in jobs:
                job.result()
    finally:
        subprocess.run(["git", "-C", str(HERE), "worktree", "remove", "--force", str(other)], capture_output=True)
    differ = compare(work / "this", work / "other", tuple(args.approximate), args.atol)
    sys.exit(1 if differ else 0)


if __name__ == "__main__":
    main()
