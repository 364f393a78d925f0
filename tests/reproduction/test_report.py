"""invpend reproduce: a report built from a tiny run has every figure and table, and the controller
table's numbers are recomputed from the saved trajectories."""

import csv
import math

import pytest

from invpend.evaluation.metrics import metrics
from invpend.evaluation.simulate import Trajectory
from invpend.reproduction.reproduce import Plan, jobs, reproduce
from invpend.rig.disturbances import Pulse
from invpend.runs.sweep import run_sweep

pytestmark = pytest.mark.slow


def _tiny_plan() -> Plan:
    """One seed and two episodes a group: every group trained, every figure drawn."""
    return Plan(seeds=[0], paper_episodes=2, fast_episodes=2, quick=True)


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    docs = tmp_path_factory.mktemp("docs")
    reproduce(out, _tiny_plan(), log=lambda _: None, command="invpend reproduce --quick", publish=docs)
    return out


CONTROLLERS = ("ddpg", "improved-ddpg", "td3", "sac", "pid", "lqr", "energy-lqr")


def test_every_figure_table_and_trajectory(tiny_report):
    out = tiny_report
    for name in ("report.md", "report.html"):
        assert (out / name).stat().st_size > 1000
    figures = {p.name for p in (out / "figures").iterdir()}
    assert {"training-paper.png", "training-fast.png", "overlay-white-noise.png", "overlay-pulse.png"} <= figures
    for c in CONTROLLERS:
        for exp in ("white-noise", "pulse"):
            assert f"response-{c}-{exp}.png" in figures
            assert (out / "trajectories" / f"{c}-{exp}.csv").exists()
    tables = {p.name for p in (out / "tables").iterdir()}
    assert tables == {"a_paper_vs_ours.csv", "b_episodes_to_solve.csv", "c_ablation.csv", "d_controllers.csv",
                      "e_statistics.csv", "f_settled_intervals.csv", "g_overestimation.csv", "h_robustness.csv",
                      "h_randomised.csv", "i_kept_vs_first_success.csv", "j_agents.csv",
                      "j_agents_pairs.csv", "k_rig.csv"}
    assert {"solved-fast.png", "solved-paper.png", "overestimation-fast.png", "overestimation-paper.png"} <= figures
    md = (out / "report.md").read_text()
    assert "QUICK RUN" in md and "## Verdict" in md and "Where we disagree with the paper" in md
    assert "## (h) Robustness" in md and "figures/robustness-mass-friction-energy-lqr.png" in md
    assert "Domain randomisation, over seeds" in md and "## (i) The kept policy against the first success" in md
    assert "## (j) Every agent with the fast preset" in md and "## (k) The effects of real rigs" in md
    with open(out / "tables" / "k_rig.csv") as f:
        rig = list(csv.DictReader(f))
    assert {r["grid"] for r in rig} == {"rig-actuator", "rig-sensing", "rig-all"}
    assert {r["controller"] for r in rig} >= {"energy-LQR", "improved DDPG, hardware (kept)"}
    with open(out / "tables" / "j_agents.csv") as f:
        assert [r["agent"] for r in csv.DictReader(f)] == ["ddpg", "improved-ddpg", "td3", "sac"]
    with open(out / "tables" / "j_agents_pairs.csv") as f:
        pairs = list(csv.DictReader(f))
    assert len(pairs) == 6 * (3 + 2) and {p["metric"] for p in pairs} >= {"episodes to success",
                                                                           "held fraction, mass-friction"}
    for fig in figures:
        assert f"figures/{fig}" in md
    html = (out / "report.html").read_text()
    assert "<table>" in html and "figures/overlay-pulse.png" in html
    with open(out / "tables" / "c_ablation.csv") as f:
        assert len(list(csv.reader(f))) == 1 + 4
    with open(out / "tables" / "a_paper_vs_ours.csv") as f:
        rows = list(csv.reader(f))
    assert rows[1][:2] == ["training episodes to its criterion", "235"]


def test_the_results_page_names_what_produced_it_and_is_published_with_its_figures(tiny_report):
    page = (tiny_report / "results.md").read_text()
    assert page.startswith("# Results\n") and "| command | `invpend reproduce --quick` |" in page
    assert "| commit | `" in page and "| machine | " in page and "1 seeds per fast-preset group" in page
    assert "\n### Verdict" in page and "# invpend: reproduction" not in page  # the report, one level down
    docs = next(p for p in tiny_report.parent.iterdir() if p.name.startswith("docs"))
    assert (docs / "results.md").read_text() == page
    shown = {line.split("](figures/")[1].rstrip(")") for line in page.splitlines() if "](figures/" in line}
    assert shown and shown <= {p.name for p in (docs / "figures").iterdir()}


def test_controller_table_recomputed_from_trajectories(tiny_report):
    out = tiny_report
    with open(out / "tables" / "d_controllers.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(CONTROLLERS) * 2
    for row in rows:
        onsets = Pulse().onsets(10.0) if row["experiment"] == "pulse" else ()
        traj = Trajectory.load_csv(out / "trajectories" / f"{row['controller']}-{row['experiment']}.csv", onsets=onsets)
        m = metrics(traj)
        for key in ("swing_up_time", "max_abs_x_dot", "max_abs_theta", "max_abs_theta_dot", "max_abs_x",
                    "recovery_time", "rms_force", "settled_max_abs_theta", "recovery_time_10pct"):
            table_value = float(row[key])
            if math.isnan(m[key]):
                assert math.isnan(table_value), (row["controller"], key)
            else:
                assert table_value == pytest.approx(m[key], rel=1e-6), (row["controller"], key)
        assert row["balanced"] == str(m["balanced"])
    pid = next(r for r in rows if r["controller"] == "pid" and r["experiment"] == "white-noise")
    assert pid["balanced"] == "True" and float(pid["max_abs_theta"]) < 0.04


def test_rerun_reuses_finished_training(tiny_report, capsys):
    """A second run over the same folder trains nothing anew: progress files stay as they were."""
    out = tiny_report
    before = {p: p.read_text() for p in (out / "runs").rglob("progress.csv")}
    # the sweep reproduce runs, with the jobs of the same plan: the experiments and maps after it are the fixture's
    run_sweep(jobs(_tiny_plan()), out / "runs", replace_mismatched=True)
    after = {p: p.read_text() for p in (out / "runs").rglob("progress.csv")}
    assert before == after and len(before) == 11
