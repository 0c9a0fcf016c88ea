"""The robustness track's summary (baselines/benchmark/robustness.py) on records of known
values: per level the median ITAE*, and the degradation ratio paired against the ideal run."""

from __future__ import annotations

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
