"""Scores of calibrated detectors on the same episodes, with CIs and paired comparisons.

Shared by the per-plant FDI benchmark (:mod:`baselines.benchmark.fdi_plants`), the design
selection (:mod:`baselines.benchmark.fdi_select`) and the detectability curves
(:mod:`baselines.benchmark.fdi_curve`).  A detector is scored on held-out fault-free
episodes (false alarms: a run with any alarm after the warm-up) and faulty ones (the
post-onset peak of each faulty actuator's score against its threshold), as
:func:`baselines.benchmark.fdi.analyse` does.  Two statistics have bootstrap CIs
resampling the episodes (clean and faulty apart; paired: the same resample for both
detectors): the threshold-free AUC (Mann-Whitney) and the detection probability at a
matched false-alarm rate (the smallest threshold factor whose false-alarm rate is at most
``target``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.stats import rankdata

from baselines import stats
from baselines.benchmark.fdi import FACTORS, analyse, residual_peaks
from baselines.suites.benchmark import SuiteEpisode
from controllers.fdi_thresholds import Detector
from controllers.params import FDIParams

N_BOOT = 999
"""chosen: bootstrap resamples of the AUC and matched-detection CIs (percentile, 95 %)."""
BOOT_SEED = 20210
"""chosen: the bootstrap's seed (any fixed one: the CIs are reproducible)."""
MATCHED_FA = 0.05
"""The false-alarm rate at which designs are compared: the acceptance's 5 %."""


@dataclass
class Scored:
    """One detector on one set of episodes: the analysis and the raw peaks."""

    analysis: dict[str, Any]
    clean: np.ndarray  # (Nc, 4) largest score after the warm-up, held-out fault-free runs
    post: np.ndarray  # (Nf, 4) post-onset peak of each faulty actuator (NaN healthy)
    faulty: np.ndarray  # (Nf, 4) bool
    peak: np.ndarray  # (4,) the calibration peak
    floor: float


def evaluate(detector: Detector, clean_eps: Sequence[SuiteEpisode],
             faulty_eps: Sequence[SuiteEpisode], fidelity: str,
             progress: bool = False) -> Scored:
    """The detector on the episodes, on the plant of ``fidelity``."""
    p = FDIParams()
    zop = detector.thresholds
    clean = residual_peaks(clean_eps, progress, zop, p, fidelity, detector)
    faulty = residual_peaks(faulty_eps, progress, zop, p, fidelity, detector)
    peak = np.asarray(detector.doc["values"]["peak"])
    floor = detector.design.floor(p, detector.design_params)
    a = analyse([], clean, faulty, faulty_eps, p, peak, floor, detector.margin)
    return Scored(a, np.array([c["whole"] for c in clean]),
                  np.array([d["post"] for d in faulty]),
                  np.array([d["faulty"] for d in faulty], dtype=bool), peak, floor)


def flags(s: Scored, factors: np.ndarray = FACTORS) -> tuple[np.ndarray, np.ndarray]:
    """(factors, Nc) any-alarm of each clean run, (factors, pairs) detection of each faulty
    actuator-run, at the thresholds Z = max(factor · peak, floor) of each factor."""
    z = np.maximum(np.asarray(factors, dtype=np.float64)[:, None] * s.peak[None, :], s.floor)
    fa = (s.clean[None, :, :] > z[:, None, :]).any(axis=2)
    rows, acts = np.nonzero(s.faulty)
    det = s.post[rows, acts][None, :] > z[:, acts]
    return fa, det


def clean_ratios(s: Scored) -> np.ndarray:
    """(Nc,) max_i clean[r, i] / peak_i: the threshold factor at which fault-free run r is
    at its threshold (the floor aside), the AUC's negatives and the margin rule's ratios."""
    return (np.asarray(s.clean, dtype=np.float64) / np.asarray(s.peak)[None, :]).max(axis=1)


def _auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """P(pos > neg) + P(pos = neg) / 2 (the Mann-Whitney AUC)."""
    if not (pos.size and neg.size):
        return float("nan")
    ranks = rankdata(np.concatenate([neg, pos]))
    u = ranks[neg.size:].sum() - pos.size * (pos.size + 1) / 2
    return float(u / (pos.size * neg.size))


def _pos_neg(s: Scored, ci: np.ndarray, fi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    post, f = s.post[fi], s.faulty[fi]
    pos = np.concatenate([post[f[:, a], a] / s.peak[a] for a in range(4)])
    neg = clean_ratios(s)[ci]
    return pos, neg


def _matched(fa: np.ndarray, det: np.ndarray, target: float) -> float:
    """Detection at the smallest factor with a false-alarm rate <= target."""
    ok = np.flatnonzero(fa.mean(axis=1) <= target)
    return float(det[ok[0]].mean()) if ok.size and det.shape[1] else float("nan")


def _pairs_of(s: Scored, fi: np.ndarray) -> np.ndarray:
    """Columns of flags' detection array that belong to the faulty runs ``fi`` (with
    repeats)."""
    start = np.concatenate([[0], np.cumsum(s.faulty.sum(axis=1))])
    return np.concatenate([np.arange(start[i], start[i + 1]) for i in fi]) if len(fi) \
        else np.zeros(0, int)


def statistics(s: Scored, target: float = MATCHED_FA) -> dict[str, Any]:
    """AUC (overall) and detection at the matched false-alarm rate, with bootstrap CIs."""
    fa, det = flags(s)
    nc, nf = len(s.clean), len(s.post)
    all_c, all_f = np.arange(nc), np.arange(nf)
    auc = _auc(*_pos_neg(s, all_c, all_f))
    matched = _matched(fa, det, target)
    rng = np.random.default_rng(BOOT_SEED)
    boot = np.empty((N_BOOT, 2))
    for b in range(N_BOOT):
        ci, fi = rng.integers(0, nc, nc), rng.integers(0, nf, nf)
        boot[b] = (_auc(*_pos_neg(s, ci, fi)),
                   _matched(fa[:, ci], det[:, _pairs_of(s, fi)], target))
    lo, hi = np.nanpercentile(boot, [2.5, 97.5], axis=0)
    return {"auc": {"estimate": auc, "low": float(lo[0]), "high": float(hi[0])},
            "matched_fa": target,
            "detection_at_matched_fa": {"estimate": matched, "low": float(lo[1]),
                                        "high": float(hi[1])}}


def paired(a: Scored, b: Scored, target: float = MATCHED_FA) -> dict[str, Any]:
    """b - a on the same episodes: ΔAUC and Δ detection at the matched false-alarm rate,
    bootstrap CIs with one resample of the episodes for both."""
    if a.clean.shape != b.clean.shape or a.faulty.tolist() != b.faulty.tolist():
        raise ValueError("a paired comparison needs the same episodes")
    fa_a, det_a = flags(a)
    fa_b, det_b = flags(b)
    nc, nf = len(a.clean), len(a.post)

    def diff(ci: np.ndarray, fi: np.ndarray) -> tuple[float, float]:
        pairs = _pairs_of(a, fi)
        return (_auc(*_pos_neg(b, ci, fi)) - _auc(*_pos_neg(a, ci, fi)),
                _matched(fa_b[:, ci], det_b[:, pairs], target)
                - _matched(fa_a[:, ci], det_a[:, pairs], target))

    est = diff(np.arange(nc), np.arange(nf))
    rng = np.random.default_rng(BOOT_SEED)
    boot = np.array([diff(rng.integers(0, nc, nc), rng.integers(0, nf, nf))
                     for _ in range(N_BOOT)])
    lo, hi = np.nanpercentile(boot, [2.5, 97.5], axis=0)
    return {"delta_auc": {"estimate": est[0], "low": float(lo[0]), "high": float(hi[0])},
            "delta_detection_at_matched_fa": {"estimate": est[1], "low": float(lo[1]),
                                              "high": float(hi[1])}}


def summary(s: Scored) -> dict[str, Any]:
    """The operating point's rates (Wilson CIs), delay, isolation, AUC and matched detection
    (bootstrap CIs): one row of a table."""
    op, iso = s.analysis["operating_point"], s.analysis["isolation"]
    delays = [x for v in s.analysis["delays_raw_s"].values() for x in v]
    med = None if len(delays) < 2 else {k: (None if x is None else 1e3 * x) for k, x in asdict(
        stats.median_ci(delays, n_resamples=1999)).items() if k != "method"}
    return {"false_alarm_runs": op["false_alarm_runs"], "detection_pairs": op["detection_pairs"],
            "detection_delay_median_ms": med, "isolation_exact": iso["exact_match"],
            "thresholds": op["thresholds"], **statistics(s)}


def pct(d: dict[str, Any]) -> str:
    """A rate with its interval, in %."""
    if d is None or d.get("estimate") is None or not np.isfinite(d["estimate"]):
        return "—"
    k = f" ({d['k']}/{d['n']})" if "k" in d else ""
    return f"{100 * d['estimate']:.1f} % [{100 * d['low']:.1f}, {100 * d['high']:.1f}]{k}"


def num(d: dict[str, Any] | None, fmt: str = ".3f") -> str:
    """A number with its interval."""
    if d is None or d.get("estimate") is None or not np.isfinite(d["estimate"]):
        return "—"
    return f"{d['estimate']:{fmt}} [{d['low']:{fmt}}, {d['high']:{fmt}}]"


__all__ = ["MATCHED_FA", "Scored", "evaluate", "num", "paired", "pct", "statistics", "summary"]
