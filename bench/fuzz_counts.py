"""How many of the fuzzer's inputs are answered badly: the draws of ``tests/inputs/test_fuzz.py``'s strategies, each
fed to what it targets, counted by outcome (accepted, refused with invpend's own error, or another exception: a
traceback on the command line). Run it on two trees side by side to see what a change fixed:

    python bench/fuzz_counts.py                      # this tree
    PYTHONPATH=/path/to/other/src python bench/fuzz_counts.py
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

from hypothesis import given, settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "inputs"))

import harness  # noqa: E402
import test_fuzz as fuzz  # noqa: E402  (the fuzzer's own strategies)
from hypothesis import strategies as st  # noqa: E402

from invpend.errors import InvpendError  # noqa: E402


def count(strategy, target, n: int) -> Counter:
    outcomes: Counter = Counter()

    @settings(max_examples=n, derandomize=True, deadline=None, database=None)
    @given(strategy)
    def run(example):
        try:
            target(example)
            outcomes["accepted"] += 1
        except InvpendError:
            outcomes["refused in one line"] += 1
        except Exception as e:  # noqa: BLE001 - the point is to count them
            outcomes[f"other: {type(e).__name__}"] += 1

    run()
    return outcomes


def targets():
    from invpend.envs.gym_env import CartPoleSwingUpEnv
    from invpend.rig.params import PlantParams
    from invpend.runs.config_file import from_dict

    names = fuzz._plant_names() + ["mass", ""]
    values = st.one_of(fuzz.NUMBERS.map(fuzz._number_text), st.text(max_size=6))
    kwargs = st.fixed_dictionaries({}, optional={k: fuzz.VALUES for k in (
        "initial_noise", "max_episode_steps", "obs_noise", "action_delay", "render_mode")})
    return {
        "--set NAME=VALUE": (st.lists(st.tuples(st.sampled_from(names), values), max_size=4),
                             lambda a: PlantParams().with_assignments([f"{k}={v}" for k, v in a])),
        "config tables": (fuzz.tables(), from_dict),
        "environment arguments": (kwargs, lambda kw: CartPoleSwingUpEnv(**kw)),
    }


def main() -> None:
    ap = harness.parser(__doc__)
    ap.add_argument("--examples", type=int, default=150, help="draws per target (the fuzzer's budget)")
    args = ap.parse_args()
    total = Counter()
    print(harness.head("target", "drawn:", "accepted:", "refused in one line:", "other exceptions"))
    for name, (strategy, target) in targets().items():
        c = count(strategy, target, args.examples)
        others = {k: v for k, v in c.items() if k.startswith("other")}
        total.update(c)
        print(f"| {name} | {sum(c.values())} | {c['accepted']} | {c['refused in one line']} | "
              f"{sum(others.values())} {dict(others) if others else ''} |")
    bad = sum(v for k, v in total.items() if k.startswith("other"))
    print(f"\n{sum(total.values())} drawn, {bad} answered with another exception")


if __name__ == "__main__":
    main()
