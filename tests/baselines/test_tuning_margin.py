"""The chatter margin's statistics on synthetic draws whose truth is known: a point whose
train statistic sits at 1 - margin holds on an independent test-like draw at the stated
rate, and a point on the boundary fails about half the time."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.tuning import margin as TM


@pytest.mark.parametrize("sigma", [0.005, 0.02])
def test_the_margin_holds_at_its_level_on_fresh_synthetic_draws(sigma: float) -> None:
    """Statistics of independent draws, log-normal about the truth c with spread sigma (the
    test-like draw has twice the episodes: spread sigma / sqrt 2): the margin measured from
    20 draws makes a train statistic of 1 - m imply a test statistic <= 1 in ~95 % of fresh
    pairs (binomial 4 sigma band on 20,000 pairs; the 20-draw estimate's own error is what
    the band also has to hold, so it is widened to +-2.5 points)."""
    rng = np.random.default_rng(7)
    c = 0.97

    def draws(n: int, s: float) -> np.ndarray:
        return c * np.exp(rng.normal(0.0, s, n))

    hits = []
    for _ in range(20):
        t, q = draws(20, sigma), draws(20, sigma / np.sqrt(2))
        m = TM.margin_of(TM._ratios(q, t))
        # a fresh train draw scaled to sit on 1 - m; its test draw scaled alike
        t2, q2 = draws(1000, sigma), draws(1000, sigma / np.sqrt(2))
        hits.append(np.mean(q2 / t2 * (1.0 - m) <= 1.0))
    assert np.mean(hits) == pytest.approx(TM.LEVEL, abs=0.025)
    # the exact margin for log-normal ratios: 1 - exp(-z_0.95 sigma sqrt(3/2))
    exact = 1.0 - np.exp(-1.6449 * sigma * np.sqrt(1.5))
    assert TM.margin_of(TM._ratios(draws(400, sigma / np.sqrt(2)), draws(400, sigma))) \
        == pytest.approx(exact, rel=0.15)


def test_ratios_pair_independent_draws_only() -> None:
    assert TM._ratios([2.0, 4.0], [1.0, 2.0]) == [4.0, 1.0]  # 4/1 (b=1,a=0), 2/2 (b=0,a=1)


def test_too_few_draws_is_refused() -> None:
    with pytest.raises(ValueError, match="draws must be >= 2"):
        TM.measure(draws=1, progress=False)


def test_spread_is_the_largest_ratio_over_runs_position_by_position() -> None:
    assert TM.spread([[1.0, 2.0], [1.1, 2.0], [1.0, 1.0]]) == pytest.approx(1.0)
    assert TM.spread([[1.0, 2.0], [1.1, 2.0]]) == pytest.approx(0.1)
    assert TM.spread([[0.0, 3.0], [0.0, 3.0]]) == 0.0  # 0 everywhere: no spread
    assert TM.spread([[0.0], [1e-9]]) == float("inf")  # 0 against not 0: unbounded


def test_spreads_take_the_recorded_figures_where_a_gains_file_has_them() -> None:
    def run(itae, gm, lim):
        return {"law": {"train": {"itae_star": itae, "summary": {
            "gmean_ITAE": gm, "median_ITAE": gm, "mean_ITAE": gm,
            "rules": {"limit": {"statistic": lim}, "chatter": {"statistic": 0.5}}}}}}

    native, other = run([1.0, 2.0], 1.0, 0.010), run([1.02, 2.0], 1.0, 0.0105)
    recorded = {"law": {"train": {"summary": {"median_ITAE": 1.01, "gmean_ITAE": None,
                                              "rules": {"limit": {"statistic": 0.009},
                                                        "chatter": {"statistic": 0.5}}}}}}
    d = TM.spreads(native, {"v": other}, recorded)["law"]
    assert d["episode_itae_star"] == pytest.approx(0.02)
    assert d["aggregate_itae_star"] == pytest.approx(0.01)  # the recorded median
    assert d["limit_statistic"] == pytest.approx(0.0105 / 0.009 - 1.0)
    assert d["chatter_statistic"] == 0.0


def test_the_cpu_summary_compares_only_what_both_runs_hold() -> None:
    """A recorded split the native run does not have (--quick: train only) is left out of
    the admissibility flips; a flip on a shared split is reported."""
    def run(lim_ok):
        rules = {"limit": {"statistic": 0.01, "ok": lim_ok},
                 "chatter": {"statistic": 0.5, "ok": True}}
        summ = {"gmean_ITAE": 1.0, "median_ITAE": 1.0, "mean_ITAE": 1.0, "rules": rules,
                "admissible": lim_ok}
        return {"law": {"train": {"itae_star": [1.0], "summary": summ}}}

    recorded = {"law": {"train": run(False)["law"]["train"],
                        "validation": run(True)["law"]["train"]}}
    res = TM.summarise_cpu(run(True), {"v": run(True)}, recorded)
    assert res["admissibility_flips"] == [{"variant": "recorded", "law": "law",
                                           "split": "train"}]


def test_the_limit_margin_is_the_one_the_cpu_tolerance_implies() -> None:
    """TuningParams (controllers, below baselines) stores the margin; it must be the one
    baselines.engine.portability's measured limit tolerance gives, 1 - 1/(1 + tol)."""
    from baselines.engine.portability import TOLERANCE
    from controllers.params import TuningParams

    tol = TOLERANCE["limit_statistic"]
    assert TuningParams().limit_train_margin == pytest.approx(1.0 - 1.0 / (1.0 + tol), abs=5e-4)
