"""The robustness track's summary (baselines/benchmark/robustness.py) on records of known
values: per level the median ITAE*, and the degradation ratio paired against the ideal run."""

from __future__ import annotations

import dataclasses

import numpy as np

from baselines.benchmark.robustness import markdown, summarise_levels
from baselines.engine import EpisodeRecord


def _records(level: str, itae: np.ndarray, lost: np.ndarray) -> list[EpisodeRecord]:
    return [EpisodeRecord(policy="ANFITSM-TDE", scenario=f"e{i}", track="recoverable",
                          itae_star=float(x), lost=bool(lo), lost_at=1.0 if lo else None,
                          fidelity=level) for i, (x, lo) in enumerate(zip(itae, lost,
                                                                            strict=True))]


def test_degradation_is_the_paired_ratio_of_medians():
    rng = np.random.default_rng(0)
    ideal = rng.lognormal(-4.0, 0.5, 40)
    recs = _records("ideal", ideal, np.zeros(40, bool)) + \
        _records("worn", 3.0 * ideal, np.arange(40) < 2)
    rows = summarise_levels(recs, ["ideal", "worn"], n_resamples=199)
    assert [r["level"] for r in rows] == ["ideal", "worn"]
    assert rows[0]["degradation"] is None and rows[1]["lost"] == 2
    assert np.isclose(rows[0]["median_itae_star"].estimate, np.median(ideal))
    deg = rows[1]["degradation"]
    assert np.isclose(deg.estimate, 3.0) and np.isclose(deg.low, 3.0) and np.isclose(deg.high, 3.0)
    md = markdown(rows)
    assert "| ANFITSM-TDE | worn | 40 | 2 |" in md and "3.00 [3.00, 3.00]" in md


def test_a_baseline_pairs_each_policy_at_its_own_level():
    """vs_baseline: a policy's median over the baseline's at the same level, paired on
    their shared episodes (an agent against its base alone across the plants)."""
    rng = np.random.default_rng(1)
    base = rng.lognormal(-4.0, 0.5, 30)
    recs = []
    for lv, k in (("ideal", 1.0), ("worn", 4.0)):
        recs += _records(lv, k * base, np.zeros(30, bool))
        agent = _records(lv, (0.5 if lv == "ideal" else 0.8) * k * base, np.zeros(30, bool))
        recs += [dataclasses.replace(r, policy="agent") for r in agent]
    rows = summarise_levels(recs, ["ideal", "worn"], n_resamples=199, baseline="ANFITSM-TDE")
    by = {(r["policy"], r["level"]): r for r in rows}
    assert "vs_baseline" not in by[("ANFITSM-TDE", "worn")]
    assert np.isclose(by[("agent", "ideal")]["vs_baseline"].estimate, 0.5)
    assert np.isclose(by[("agent", "worn")]["vs_baseline"].estimate, 0.8)
    assert np.isclose(by[("agent", "worn")]["degradation"].estimate, 4.0 * 0.8 / 0.5)
    assert "ratio to ANFITSM-TDE" in markdown(rows, "ANFITSM-TDE")
