"""The campaign checks' summaries against plain reference computations: the
clipped-run finder against a loop over every run of equal samples, and a
table's cached extremes and time steps against numpy on the columns."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from triadcal.formats.campaign_checks import clipped_runs
from triadcal.formats.campaign_table import Table


def reference_clipped_run(x, run_length):
    """The first run (start, stop) of at least ``run_length`` equal samples at
    the maximum, then at the minimum, with samples on both sides more than ten
    typical (median non-zero) steps away; a plain loop over the samples."""
    values = [float(v) for v in x]
    steps = [abs(b - a) for a, b in zip(values, values[1:]) if b != a]
    if not steps:
        return None
    typical = float(np.median(steps))
    for extreme in (max(values), min(values)):
        k = 0
        while k < len(values):
            if values[k] != extreme:
                k += 1
                continue
            s = k
            while k < len(values) and values[k] == extreme:
                k += 1
            e = k
            inside = s > 0 and e < len(values)
            if e - s >= run_length and inside:
                if min(abs(values[s - 1] - extreme), abs(values[e] - extreme)) > 10 * typical:
                    return s, e
    return None


# Quantized readings (A/D steps) with a chance of flat runs at a rail.
levels = st.lists(st.integers(-6, 6), min_size=1, max_size=60)


@settings(max_examples=300, deadline=None)
@given(levels, st.integers(1, 6), st.sampled_from([0.0, 40.0, -40.0]), st.integers(0, 59))
def test_clipped_runs_matches_a_loop_over_the_runs(codes, run_length, rail, at):
    x = 0.01 * np.array(codes, dtype=float)
    if rail and len(codes) > 2:  # a flat top (or bottom) far from the signal
        s = min(at, len(codes) - 2)
        x[s : s + run_length] = rail
    assert clipped_runs(x, run_length) == reference_clipped_run(x, run_length)
    extremes = (x.min(), x.max())
    assert clipped_runs(x, run_length, extremes) == reference_clipped_run(x, run_length)


def test_table_summaries_are_the_columns():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 200))
    ax = rng.normal(0.0, 1.0, 200)
    q1 = rng.integers(-5, 5, 200)
    table = Table("a.csv", ["t", "ax", "q1"], {"t": t, "ax": ax, "q1": q1})
    assert table.extremes("ax") == (min(ax.tolist()), max(ax.tolist()))
    assert table.extremes("q1") == (min(q1.tolist()), max(q1.tolist()))
    assert np.array_equal(table.steps("t"), [b - a for a, b in zip(t.tolist(), t.tolist()[1:])])
    assert table.steps("t") is table.steps("t")  # computed once
