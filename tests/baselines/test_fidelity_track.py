"""The robustness track's summary (baselines/fidelity_track.py) on runs of known values:
per level the median ITAE*, and the degradation ratio paired against the ideal run."""

from __future__ import annotations

import numpy as np

from baselines.fidelity_track import markdown, summarise_levels


def test_degradation_is_the_paired_ratio_of_medians():
    rng = np.random.default_rng(0)
    ideal = rng.lognormal(-4.0, 0.5, 40)
    runs = {"ideal": {"anfitsm": ideal}, "worn": {"anfitsm": 3.0 * ideal},
            "lost:ideal": {"anfitsm": np.zeros(40, bool)},
            "lost:worn": {"anfitsm": np.arange(40) < 2}}
    rows = summarise_levels(runs, ["anfitsm"], ["ideal", "worn"], n_resamples=199)
    assert [r["level"] for r in rows] == ["ideal", "worn"]
    assert rows[0]["degradation"] is None and rows[1]["lost"] == 2
    assert np.isclose(rows[0]["median_itae_star"].estimate, np.median(ideal))
    deg = rows[1]["degradation"]
    assert np.isclose(deg.estimate, 3.0) and np.isclose(deg.low, 3.0) and np.isclose(deg.high, 3.0)
    md = markdown(rows)
    assert "| ANFITSM-TDE | worn | 40 | 2 |" in md and "3.00 [3.00, 3.00]" in md
