"""The calibration margin rule (baselines.benchmark.fdi_margin) on synthetic scores: the
largest fault-free validation ratio over the levels, rounded up to 0.01; a run exactly at
the chosen margin raises no alarm (s > Z alarms, s = Z does not)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baselines.benchmark import fdi_margin as M
from baselines.benchmark.fdi_scores import Scored


def _scored(clean: list[list[float]], peak: list[float], post: list[list[float]] | None = None,
            floor: float = 0.0) -> Scored:
    post_a = np.array(post if post is not None else [[math.nan] * 4], float)
    return Scored({}, np.array(clean, float), post_a, np.isfinite(post_a),
                  np.array(peak, float), floor)


@pytest.mark.parametrize(("x", "want"), [(1.137, 1.14), (1.14, 1.14), (1.1400000001, 1.15),
                                         (0.999, 1.0), (1.0, 1.0), (2.0001, 2.01)])
def test_round_up_to_two_decimals(x: float, want: float) -> None:
    assert M.round_up(x) == want


def test_the_margin_is_the_largest_ratio_over_the_levels_rounded_up() -> None:
    peak = [2.0, 1.0, 4.0, 0.5]
    ideal = _scored([[1.0, 0.5, 2.0, 0.25], [2.1, 0.9, 1.0, 0.1]], peak)  # q: 0.5, 1.05
    # the worn level's largest ratio is on actuator 4: 0.5685 / 0.5 = 1.137
    worn = _scored([[1.0, 1.1, 3.0, 0.5685], [0.2, 0.2, 0.2, 0.2]], peak)
    np.testing.assert_allclose(M.ratios(ideal), [0.5, 1.05])
    np.testing.assert_allclose(M.ratios(worn), [1.137, 0.4])
    assert M.choose({"ideal": ideal, "worn": worn}) == 1.14
    assert M.choose({"ideal": ideal}) == 1.05
    sec = M.section({"ideal": ideal, "worn": worn}, "eq42", ["a", "b"])
    assert sec["chosen"] == 1.14 and sec["levels"]["worn"]["q_max_run"] == "a"
    assert sec["levels"]["worn"]["q_max"] == pytest.approx(1.137)
    # no validation run alarms at m* (the rule's construction), some do at a smaller one
    for s in (ideal, worn):
        assert M.rates(s, 1.14)["false_alarm_runs"]["k"] == 0
    assert M.rates(worn, 1.1)["false_alarm_runs"]["k"] == 1
    with pytest.raises(ValueError, match="at least one level"):
        M.choose({})


def test_a_run_exactly_at_the_margin_does_not_alarm() -> None:
    """Z = max(m* P, floor); a fault-free score s = Z is no alarm, the next float up is."""
    peak = np.array([0.7, 0.3, 1.1, 0.9])
    m = 1.23
    at = m * peak
    s = _scored([at.tolist()], peak.tolist(),
                post=[[at[0], np.nextafter(at[1], np.inf), math.nan, math.nan]])
    assert M.choose({"x": s}) == m
    r = M.rates(s, m)
    assert r["false_alarm_runs"]["k"] == 0 and r["false_alarm_runs"]["n"] == 1
    assert r["detection_pairs"]["k"] == 1 and r["detection_pairs"]["n"] == 2  # the one above


def test_the_floor_only_raises_a_threshold() -> None:
    s = _scored([[0.1, 0.1, 0.1, 0.1]], [0.05] * 4, post=[[0.15, math.nan, math.nan, math.nan]],
                floor=0.2)
    assert M.choose({"x": s}) == 2.0  # the ratio ignores the floor
    assert M.rates(s, 1.0)["false_alarm_runs"]["k"] == 0  # the floor holds the run below Z
    assert M.rates(s, 1.0)["detection_pairs"]["k"] == 0


def test_the_markdown_names_the_margin_and_both_factors() -> None:
    s = _scored([[1.0, 0.5, 0.5, 0.5]], [1.0] * 4, post=[[3.0, math.nan, math.nan, math.nan]])
    md = M.markdown(M.section({"ideal": s}, "eq42"))
    assert "m* = 1.00" in md and "detection at 1.5" in md and "| ideal | 1 | 1.000 |" in md
