"""optimizers.reporting.tables: columns from row dicts, fitted to the terminal, all in CSV."""

import csv
import math

from optimizers.reporting.tables import (
    Column,
    comparison_columns,
    fit_columns,
    format_rows,
    number,
    text,
    write_rows,
)

ROWS = [
    {"optimizer": "ga+nelder-mead", "test_penalty_mean": 0.1709218123456,
     "test_penalty_std": 3.2e-4, "relative_rms_pct": 39.6, "iri_error_pct": 7.65,
     "frequency_penalty": 0.00275, "train_penalty_mean": 0.1377936, "evaluations": 100,
     "evals_to_1pct": 68, "reached_1pct": "2/2", "evals_to_0.1pct": None,
     "reached_0.1pct": "0/2", "wall_time_s": 0.46, "G": 20.0, "H_sprung": 9.333,
     "at_bounds": "G high"},
    # A row of another kind: keys it lacks, NaN where it has no value, a long name.
    {"optimizer": "kalman-smoother (reference)", "test_penalty_mean": 0.01709,
     "test_penalty_std": math.nan, "relative_rms_pct": 12.4, "G": math.nan},
]


def test_terminal_table_fits_100_columns_and_keeps_the_essential_ones():
    table = format_rows(ROWS, comparison_columns(["G", "H_sprung"]), width=100)
    lines = table.splitlines()
    assert max(map(len, lines)) <= 100
    assert "0.1709218 ± 3.2e-04" in table and "20 (hi)" in table  # bound marked on the gain
    assert "never (0/2)" not in table  # the 0.1 % column went first: it did not fit
    assert any(line.startswith("kalman-smoother ") for line in lines)
    assert any(line.strip() == "(reference)" for line in lines)  # wrapped, not cut
    reference = next(line for line in lines if line.startswith("kalman-smoother"))
    assert "0.01709" in reference and " ± " not in reference and reference.endswith("-")


def test_a_policys_gain_sets_on_a_bound_do_not_mark_its_base_gains():
    policy = dict(ROWS[0], optimizer="schedule", G=347.0, at_bounds="",
                  gain_sets_at_bounds="1 of 12 gain sets on a bound (G high, H_sprung high)")
    both = dict(policy, at_bounds="G high (BINDS)",
                gain_sets_at_bounds="1 of 12 gain sets on a bound (G high)")
    table = format_rows([policy, both], comparison_columns(["G", "H_sprung"]), width=100)
    lines = table.splitlines()
    first = next(line for line in lines if line.startswith("schedule "))
    assert " 347 " in first and "(hi)" not in first
    assert sum("347 (hi)" in line for line in lines) == 1  # the row whose own G is on it


def test_a_wide_table_drops_the_highest_priority_columns_first():
    columns = [Column("name", text("optimizer"), left=True),
               Column("a long optional header", number("G", ".3g"), priority=2),
               Column("kept", number("relative_rms_pct", ".1f"), priority=1)]
    assert fit_columns(ROWS, columns, 1000) == columns
    assert [c.header for c in fit_columns(ROWS, columns, 40)] == ["name", "kept"]
    assert [c.header for c in fit_columns(ROWS, columns, 5)] == ["name"]


def test_markdown_has_every_column_and_csv_every_key_at_full_precision(tmp_path):
    columns = comparison_columns(["G", "H_sprung"])
    markdown = format_rows(ROWS, columns, markdown=True)
    assert markdown.splitlines()[0].count("|") == len(columns) + 1
    path = write_rows(tmp_path / "t.csv", ROWS)
    with path.open() as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(ROWS[0])  # every key of every row
    assert float(rows[0]["test_penalty_mean"]) == ROWS[0]["test_penalty_mean"]
    assert rows[1]["evaluations"] == "" and rows[1]["G"] == "nan"


def test_caption_names_every_row_on_a_bound():
    from optimizers.reporting.captions import bounds_sentence

    class Stub:
        def __init__(self, rows):
            self._rows = rows

        def rows(self):
            return self._rows

    assert "No row's gains" in bounds_sentence(Stub([{"optimizer": "ga", "at_bounds": ""}]))
    text = bounds_sentence(Stub([{"optimizer": "ga", "at_bounds": "G high (BINDS)"},
                                 {"optimizer": "nelder-mead", "at_bounds": ""},
                                 {"optimizer": "schedule", "at_bounds": "",
                                  "gain_sets_at_bounds": "1 of 12 gain sets on a bound "
                                                         "(G high)"}]))
    assert "ga: G high (BINDS)" in text and "schedule: 1 of 12 gain sets" in text
    assert "nelder-mead" not in text


def test_convergence_draws_the_same_runs_once_named_for_all(tmp_path, monkeypatch):
    import numpy as np

    from optimizers.base import Result
    from optimizers.reporting import figures

    def result(name, seed, history):
        history = np.asarray(history, dtype=float)
        return Result(name, seed, np.ones(2), float(history.min()), history.size,
                      history.size, 0.1, np.minimum.accumulate(history))

    shared = [[3.0, 2.0, 1.0], [4.0, 1.5, 1.2]]
    runs = {name: [result(name, s, h) for s, h in enumerate(shared)]
            for name in ("nelder-mead", "schedule", "rl")}
    runs["random"] = [result("random", s, [5.0, 4.0, 3.0]) for s in range(2)]
    figures_seen = []
    monkeypatch.setattr(figures, "_save",
                        lambda fig, path, dpi=120: figures_seen.append(fig) or path)
    figures.plot_convergence(runs, tmp_path / "c.png")
    labels = [t.get_text() for t in figures_seen[0].legends[0].get_texts()]
    assert labels == ["nelder-mead = schedule = rl (1.0e-01)",
                      "random (2.0e+00)"]


def test_paired_lead_is_the_wilcoxon_signed_rank_test_of_the_drives():
    import numpy as np
    import pytest

    from optimizers.comparison import paired_lead

    other = np.linspace(1.0, 2.0, 10)
    # Ahead on all 10 drives: the exact one-sided p-value is 1 / 2^10.
    relative, p = paired_lead(other - 0.01 * np.arange(1, 11), other)
    assert p == pytest.approx(1 / 2**10)
    assert relative == pytest.approx(1 - (other.mean() - 0.055) / other.mean())
    assert paired_lead(other, other) == (0.0, 1.0)
    # Ahead on the mean by one drive's luck, behind on the nine others: no lead (the
    # signed ranks give W+ = 10 of 55; p = 0.98).
    mixed = other + np.array([-0.5, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01, 0.01])
    relative, p = paired_lead(mixed, other)
    assert relative > 0 and p > 0.9


def test_caption_says_whether_the_test_drives_bear_the_winner_out():
    from optimizers.comparison import Lead
    from optimizers.reporting.captions import lead_clause

    class Stub:
        def __init__(self, lead):
            self.lead = lead

    clear = lead_clause(Stub(Lead("cmaes", 0.05, 0.001, 32)))
    assert clear.startswith(", 5 % below cmaes: a lead the test drives bear out")
    assert "32 test drives, p = 0.001" in clear
    assert "not a lead" in lead_clause(Stub(Lead("ga", 0.002, 0.4, 32)))
    assert lead_clause(Stub(None)) == ""


def _comparison_of(test_per_drive: dict, adaptive_per_drive: dict, policies=()):
    """A Comparison of one seed per method with these per-drive scores, by hand."""
    import numpy as np

    from optimizers.adaptive import AdaptiveScore
    from optimizers.base import Result
    from optimizers.comparison import Comparison, Run
    from optimizers.problem import ProblemSettings, TestScore

    def adaptive(values, is_policy):
        values = np.asarray(values, dtype=float)
        return AdaptiveScore(float(values.mean()), 10.0, values, 0, is_policy)

    runs = {}
    for name, per_road in test_per_drive.items():
        per_road = np.asarray(per_road, dtype=float)
        result = Result(name, 0, np.ones(2), float(per_road.mean()), 10, 10, 0.1,
                        np.array([1.0]), policy=object() if name in policies else None)
        test = TestScore(float(per_road.mean()), 10.0, 0.0, True, per_road)
        held = adaptive(adaptive_per_drive[name], False)
        runs[name] = [Run(result, test, adaptive(adaptive_per_drive[name], True), held)
                      if name in policies else Run(result, test, held)]
    return Comparison(ProblemSettings(), 10, (0,), runs, 0.0, (len(next(iter(
        adaptive_per_drive.values()))), 60.0))


def test_lead_passes_over_equal_rows_and_the_adaptive_caption_pairs_the_drives():
    import numpy as np

    from optimizers.reporting.captions import adaptive_verdict

    base = np.linspace(0.05, 0.08, 8)
    comparison = _comparison_of(
        {"nelder-mead": base, "schedule": base, "rl": base, "ga": base * 1.05},
        {"nelder-mead": base, "schedule": base * 0.9, "rl": base * 0.92, "ga": base * 1.01},
        policies=("schedule", "rl"))
    lead = comparison.lead
    # schedule and rl have nelder-mead's gains (equal rows): the runner-up is ga, behind on
    # all 8 drives, so p = 1 / 2^8.
    assert lead.runner_up == "ga" and lead.n_drives == 8
    assert np.isclose(lead.p_value, 1 / 2**8)
    assert comparison.adaptive_paired("schedule", "rl") == (8, np.float64(1 / 2**8))
    text = adaptive_verdict(comparison)
    assert "beats the best static gains (nelder-mead) by 10.00 %" in text
    assert "lower on 8 of 8 drives, one-sided Wilcoxon p = 0.0039" in text
    assert "schedule is 2.17 % below rl (lower on 8 of 8 drives" in text
