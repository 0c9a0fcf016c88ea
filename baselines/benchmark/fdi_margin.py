"""The calibration margin of the FDI's thresholds, chosen on the validation split.

A thresholds file holds Z_i = max(m · P_i, floor), P_i the largest fault-free score of
actuator i over the calibration (train) episodes and m
``FDIDesignParams.calibration_margin``.  The rule (:data:`RULE`), applied by
:mod:`baselines.benchmark.fdi_select` to the chosen design: calibrate on each level's train
split, and for each fault-free validation run r take its ratio q_r = max_i s_r,i / P_i (the
smallest factor at which r raises no alarm); m* is the largest q_r over every level's
fault-free validation runs, rounded up to two decimals (:func:`round_up`).

Why: the runs are exchangeable, so a new fault-free run's ratio exceeds the largest of n
with probability 1/(n + 1), 3.6 % for the n = 27 fault-free validation runs of a level,
under the 5 % false-alarm allowance; rounding up only lowers it.  Taking the largest over
the three levels gives one margin for every plant: the margin is a property of the rule a
user applies to their own machine's calibration runs, not of one plant.  The floor only
raises a threshold, so it does not enter the rule.  A run whose ratio is exactly m* raises
no alarm (the detector alarms on s > Z, :class:`controllers.fdi_thresholds.Detector`).
The test split is never read.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from typing import Any

import numpy as np

from baselines import stats
from baselines.benchmark.fdi_scores import Scored, clean_ratios, flags, pct
from controllers.params import FDIParams

DECIMALS = 2
"""chosen: m* is rounded up to 0.01 (a factor the thresholds file states legibly; rounding
up keeps every validation run below its threshold)."""
COMPARED = FDIParams().margin
"""The former margin (``FDIParams.margin``, the paper detector's), reported beside m*."""
RULE = ("m* = the largest ratio max_i s_r,i / P_i over every level's fault-free validation "
        "runs r (P_i: the level's train-split calibration peak), rounded up to 0.01: "
        "P(a new exchangeable run exceeds the largest of n) = 1/(n + 1), 3.6 % for n = 27 "
        "< 5 %; the largest over the levels is one margin for every plant")


ratios = clean_ratios
"""(Nc,) q_r = max_i clean[r, i] / peak_i (:func:`baselines.benchmark.fdi_scores.clean_ratios`)."""


def round_up(x: float, decimals: int = DECIMALS) -> float:
    """x rounded up to ``decimals`` decimals (1.137 -> 1.14; 1.14 stays 1.14: the product
    is rounded to 9 digits first, so a float's last bit does not add a step)."""
    scale = 10 ** decimals
    return math.ceil(round(x * scale, 9)) / scale


def choose(scored: Mapping[str, Scored], decimals: int = DECIMALS) -> float:
    """m* from each level's scored fault-free validation runs (:data:`RULE`)."""
    if not scored:
        raise ValueError("the margin rule needs at least one level's validation runs")
    return round_up(max(float(ratios(s).max()) for s in scored.values()), decimals)


def rates(s: Scored, margin: float) -> dict[str, Any]:
    """False alarms (runs with any s > Z) and detection (faulty actuator-runs whose
    post-onset peak > Z) at thresholds Z = max(margin · peak, floor), Wilson 95 % CIs."""
    fa_at, det_at = flags(s, np.array([margin]))  # the benchmark's own sweep, at one factor
    fa, det = int(fa_at[0].sum()), int(det_at[0].sum())

    def rate(k: int, n: int) -> dict[str, Any]:
        return asdict(stats.wilson_ci(k, n)) | {"k": k, "n": n}

    return {"margin": float(margin), "false_alarm_runs": rate(fa, len(s.clean)),
            "detection_pairs": rate(det, det_at.shape[1])}


def section(scored: Mapping[str, Scored], design: str,
            ids: Sequence[str] | None = None) -> dict[str, Any]:
    """The margin section of ``fdi_select.json``: per level the largest ratio (and its run,
    given the fault-free runs' ``ids``), the rates at m* and at :data:`COMPARED`; m*."""
    m = choose(scored)
    levels = {}
    for lv, s in scored.items():
        q = ratios(s)
        j = int(np.argmax(q))
        levels[lv] = {"n_clean": len(q), "q_max": float(q.max()),
                      "q_max_run": None if ids is None else ids[j],
                      "q_quantiles": {k: float(np.quantile(q, v)) for k, v in
                                      (("median", 0.5), ("q90", 0.9))},
                      "at_chosen": rates(s, m), "at_compared": rates(s, COMPARED)}
    return {"design": design, "rule": RULE, "decimals": DECIMALS, "levels": levels,
            "chosen": m, "compared": COMPARED}


def markdown(sec: dict[str, Any]) -> str:
    """The margin section's table."""
    m, c = sec["chosen"], sec["compared"]
    lines = [f"## Calibration margin (design `{sec['design']}`)", "", f"Rule: {sec['rule']}. "
             f"**m* = {m:.2f}** (FDIDesignParams.calibration_margin).", "",
             f"| level | fault-free runs | largest ratio q (run) | median q | "
             f"false alarms at {m:.2f} | detection at {m:.2f} | false alarms at {c:g} | "
             f"detection at {c:g} |", "|---|---:|---:|---:|---:|---:|---:|---:|"]
    for lv, r in sec["levels"].items():
        run = f" ({r['q_max_run']})" if r["q_max_run"] else ""
        lines.append(f"| {lv} | {r['n_clean']} | {r['q_max']:.3f}{run} | "
                     f"{r['q_quantiles']['median']:.3f} | "
                     f"{pct(r['at_chosen']['false_alarm_runs'])} | "
                     f"{pct(r['at_chosen']['detection_pairs'])} | "
                     f"{pct(r['at_compared']['false_alarm_runs'])} | "
                     f"{pct(r['at_compared']['detection_pairs'])} |")
    return "\n".join(lines) + "\n"


__all__ = ["COMPARED", "DECIMALS", "RULE", "choose", "markdown", "rates", "ratios",
           "round_up", "section"]
