"""The report's split: analysis computes typed tables and claims, the report only renders them, and the prose
reads its numbers from the constants that define them."""

import csv
import math

from invpend.evaluation import metrics
from invpend.reproduction import analysis, report, stats
from invpend.reproduction.analysis import Column, Count, Table, Versus
from invpend.reproduction.stats import Estimate


def test_a_claim_decides_only_where_its_interval_excludes_one_half():
    fewer, more = [3, 4, 5, 4, 3, 5, 4, 3], [20, 25, 30, 22, 27, 24, 26, 21]
    decided = analysis.claim(fewer, more, "A", "B", "needs fewer episodes than")
    assert decided.decision == "decided" and decided.winner == ("A", "B")
    assert report.sentence(decided).endswith("so A needs fewer episodes than B.")
    reversed_ = analysis.claim(more, fewer, "B", "A", "needs fewer episodes than")
    assert reversed_.winner == ("A", "B")
    same = analysis.claim([3, 20, 4, 25], [4, 21, 3, 24], "A", "B", "needs fewer episodes than")
    assert same.decision == "undecided" and "no difference is claimed" in report.sentence(same)
    assert analysis.claim([], [1.0], "A", "B", "x").decision == "unmeasurable"


def test_cells_render_by_type_and_csv_keeps_plain_numbers(tmp_path):
    table = Table("t", (Column("name"), Column("value"), Column("estimate", digits=2), Column("held", style="percent"),
                        Column("lower", style="of"), Column("balanced"), Column("against")),
                  [("x", 0.123456, Estimate(0.5123, 0.41, 0.62, 8), [0.5, 1.0], Count(3, 5), Count(2, 4),
                    Versus("DDPG", Estimate(0.7, 0.55, 0.81, 8)))])
    md = report.md_table(table)
    assert "| x | 0.1235 | 0.51 [0.41–0.62] | 50% 100% | 3 of 5 | 2/4 | vs DDPG: 0.7 [0.55–0.81] |" in md
    report.write_csv(tmp_path / "t.csv", table)
    row = list(csv.reader(open(tmp_path / "t.csv")))[1]
    assert row[1] == "0.123456" and row[2] == "0.51 [0.41–0.62]"  # the CSV keeps a measured float whole


def test_no_value_renders_as_a_dash():
    assert report.cell(math.nan, Column("v")) == "—"
    assert report.cell(stats.NAN, Column("v")) == "—"
    assert report.cell(Versus("DDPG", None), Column("v")) == "—"


def test_the_prose_reads_the_recovery_band_from_evaluation(monkeypatch):
    text = report._recovery_terms()
    assert f"{metrics.RESIDUAL_BAND * 100:g} % of the pulse's peak" in text
    monkeypatch.setattr(metrics, "RESIDUAL_BAND", 0.25)
    monkeypatch.setattr(metrics, "RECOVERY_FRACTION", 0.05)
    text = report._recovery_terms()
    assert "25 % of the pulse's peak" in text and "recovery in a 5 % band" in text


def test_the_prose_reads_the_validation_suite(monkeypatch):
    from invpend.training import validation

    assert report._suite().startswith("32 episodes of 25 s drawn with seed 31415: 12 near hanging")
    monkeypatch.setattr(validation, "PUSHES", 3)
    assert "with 3 pushes of 2 to 4 N" in report._suite()


def test_the_verdict_names_the_bootstrap(monkeypatch):
    from invpend.reproduction.results import Plan

    plan = Plan(seeds=[0], quick=True)
    empty = analysis.Analysis({k: Table(k, (Column("c"),), []) for k in "abcdefg"}, [], [], [], {})
    monkeypatch.setattr(stats, "RESAMPLES", 1234)
    md = report.markdown(plan, 0.0, empty, [], report.TrainConfig())
    assert "stratified bootstrap, 1234 resamples" in md and "95 % confidence" in md


def test_a_quick_runs_table_a_shows_the_fast_preset_where_the_paper_preset_balanced_none():
    """In a quick run an agent whose paper-preset seeds balanced none shows its fast preset's policies in table (a),
    and says so; one that balanced, and every agent of a full run, shows the paper preset's."""
    from invpend.reproduction.analysis import table_a_runs
    from invpend.reproduction.results import ControllerRuns

    def runs(label, balanced):
        return ControllerRuns(label, "hanging", {"pulse": [{"balanced": b} for b in balanced]})

    faithful = [runs("ddpg", [False, False]), runs("improved-ddpg", [False, True])]
    fast = [runs("ddpg", [True, True]), runs("improved-ddpg", [True, True]), runs("sac", [True])]
    shown, substituted = table_a_runs(fast, faithful, quick=True)
    assert substituted == ["ddpg"] and shown["ddpg"] is fast[0] and shown["improved-ddpg"] is faithful[1]
    shown, substituted = table_a_runs(fast, faithful, quick=False)
    assert substituted == [] and shown["ddpg"] is faithful[0]
