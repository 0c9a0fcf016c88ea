"""A sanity check of the whole-gain search (not a selection): Jin's stored point is at least as
good, episode by episode, as every admissible point of the coarse grid of its loop gains that
showed the frozen loop gains decided the verdict: M~ scale x (mu, c1, c2) scale in
{1, 1.5, 2}^2 around Table II, rho as stored before the loop gains were free (9.99).

Not marked ``stored``: both sides are computed here, on this CPU (the stored gains are an
input, no stored figure is compared); the stored gains' own figures are compared across CPUs
in test_tuning.py."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.tuning.evaluation import evaluate_gains, split_episodes, summary
from baselines.tuning.stability import VARIANTS_DIR
from controllers import registry
from controllers.params import TABLE_II_LOOP, TuningParams

SCALES = (1.0, 1.5, 2.0)


def grid() -> list[dict[str, float]]:
    """The 9 points: Table II's loop gains scaled, the adaptation-only variant's rho."""
    rho = json.loads((VARIANTS_DIR / "adaptation_only" / "variant.json").read_text())[
        "gains"]["jin"]["rho"]
    t = {k: v[0] for k, v in TABLE_II_LOOP.items()}
    return [{"m_bar": t["m_bar"] * a, "mu": t["mu"] * b, "c1": t["c1"] * b,
             "c2": t["c2"] * b, "rho": rho} for a in SCALES for b in SCALES]


@pytest.mark.slow
def test_jins_stored_point_is_as_good_as_every_admissible_grid_point() -> None:
    tp = TuningParams()
    val = split_episodes("validation")
    stored = registry.spec("jin").stored()
    ms = evaluate_gains("jin", [stored, *grid()], val, tp)
    assert summary(ms[0], tp)["admissible"], "the stored point breaks a rule on validation"
    judged = []
    for g, m in zip(grid(), ms[1:], strict=True):
        if summary(m, tp)["admissible"]:
            ratio = float(np.median(ms[0].itae_star / m.itae_star))
            judged.append((g, ratio))
    assert judged, "no admissible grid point: the check is empty"
    worse = [(g, r) for g, r in judged if r > 1.0]
    assert not worse, f"grid points better than the stored {stored}: {worse}"
