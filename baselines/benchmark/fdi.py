"""FDI as its own benchmark: the TDE residual (Eq. 42) scored over suite v1.

The residual runs inside :func:`baselines.engine.runner.run_suite` (``residual=TDEResidual()``,
``logs=("residual",)``) under ANFITSM-TDE, the controller under which the paper evaluates
it (Section 6.2, Fig. 11).  Three disjoint sets of suite episodes (:func:`fdi_episodes`):

* **calibration** — the *train* split's fault-free, uncertainty and noise episodes (every
  path): the thresholds are Z_i = max(factor · P_i, floor) with P_i the largest filtered
  residual |r_f,i| after the warm-up over all of them (Eq. 43 as
  :func:`controllers.fdi.calibrate_thresholds`, one threshold set for the robot, the noisiest
  level included); the operating point is ``FDIParams().margin`` (1.5; with a thresholds
  file, the margin it was calibrated with, ``FDIDesignParams.calibration_margin``);
* **held-out fault-free** — the *test* split's fault-free, uncertainty and noise episodes:
  the false-alarm rate (fraction of runs with any alarm after the warm-up; per actuator:
  with an alarm on that actuator);
* **faulty** — the *test* split's single, combo and Eq. 44 episodes (both tracks; a lost run
  is scored up to its loss): detection, delay, detectability and isolation.

Scores: ROC curves (detection probability against false-alarm rate as the factor sweeps;
per actuator over (run, faulty actuator) pairs and overall), the threshold-free AUC
(Mann-Whitney: P(peak post-onset residual of a faulty actuator / P_i > peak residual of
the same actuator in a held-out fault-free run / P_i)); detection delays (first alarm at or
after the fault's onset) per kind; detectability per (kind, magnitude level, actuator) on
the single-fault episodes and the smallest level detected in ≥ 95 % of runs; isolation by
exact match (the set of actuators with any alarm after the warm-up equals the faulty set)
and micro-F1 over (run, actuator).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as sps

from baselines import stats
from baselines.benchmark import calibrate as cal
from baselines.engine.runner import run_suite
from baselines.suites.benchmark import (
    FAULT_FREE_FAMILIES,
    KINDS,
    LEVELS,
    PATHS,
    Suite,
    SuiteEpisode,
    suite_sha256,
)
from controllers.fdi import TDEResidual
from controllers.fdi_designs import ResidualRun
from controllers.fdi_thresholds import Detector, check_match, gains_sha256, read_thresholds
from controllers.params import FDIDesignParams, FDIParams
from controllers.registry import make_controller
from schonflies_env.task import observation as O

CONTROLLER = cal.CONTROLLER
"""The controller under which the residual runs (as in the paper)."""
CALIB_FAMILIES = FAULT_FREE_FAMILIES
FAULTY_FAMILIES = ("single", "combo", "paper")
FACTORS = np.geomspace(0.25, 64.0, 97)
"""chosen: the threshold factor's sweep (the ROC), 0.25-64 x the calibration peak."""
DETECT_LEVEL = 0.95
"""A magnitude is "detectable" on an actuator when detected in >= 95 % of its runs."""
MIN_RUNS = 3
"""chosen: a level needs >= 3 runs on an actuator before "detected in >= 95 %" is claimed."""
CHUNK = 96
"""chosen: episodes per run_suite call (bounds the residual logs to ~100 MB)."""


def fdi_episodes(suite: Suite, quick: bool = False
                 ) -> tuple[list[SuiteEpisode], list[SuiteEpisode], list[SuiteEpisode]]:
    """(calibration, held-out fault-free, faulty) episodes; disjoint by construction (train
    vs test split) and checked here.  --quick: the paper path, every 4th scored episode."""
    def pick(split: str, families: Sequence[str]) -> list[SuiteEpisode]:
        eps = [e for e in suite.select(split=split) if e.family in families]
        return [e for e in eps if e.path == "paper"] if quick else eps

    calib = pick("train", CALIB_FAMILIES)
    clean = pick("test", CALIB_FAMILIES)
    faulty = pick("test", FAULTY_FAMILIES)
    if quick:
        clean, faulty = clean[::2], faulty[::4]
    ids = {e.id for e in calib}
    seeds = {e.seed for e in calib}
    scored = clean + faulty
    if ids & {e.id for e in scored} or seeds & {e.seed for e in scored}:
        raise AssertionError("an FDI calibration episode is also scored")
    return calib, clean, faulty


def _onsets(ep: SuiteEpisode) -> np.ndarray:
    """Per actuator the earliest onset of a fault on it (inf: healthy)."""
    on = np.full(4, math.inf)
    for f in ep.scenario.faults:
        on[f.actuator] = min(on[f.actuator], f.onset)
    return on


def _scores(res: Any, t: np.ndarray, p: FDIParams, detector: Detector | None,
            alpha: float) -> np.ndarray:
    """(K+1, S, 4) scores of a run_suite result: |r_f| (NaN as 0, 0 before the warm-up;
    Eq. 43's statistic) or the detector's design score."""
    if detector is None:
        r = np.abs(res.logs["residual"][CONTROLLER])  # (K+1, S, 4), NaN after a loss
        r = np.where(np.isfinite(r), r, 0.0)
        r[t < p.warmup] = 0.0
        return r
    filt = res.logs["residual"][CONTROLLER]
    rates = res.logs["obs"][CONTROLLER][..., O.THETA_DOT] if "obs" in res.logs else None
    return np.stack([detector.score(ResidualRun(t, filt[:, j], None if rates is None
                                                else rates[:, j], alpha))
                     for j in range(filt.shape[1])], axis=1)


def residual_peaks(episodes: Sequence[SuiteEpisode], progress: bool | str = False,
                   thresholds: np.ndarray | None = None,
                   params: FDIParams | None = None,
                   fidelity: Any = None,
                   detector: Detector | None = None) -> list[dict[str, Any]]:
    """Per episode (run under ANFITSM-TDE with the residual, on the plant of ``fidelity``):
    ``whole`` (4,) max |r_f| after the warm-up, ``pre`` (4,) before the first onset,
    ``post`` (4,) from each faulty actuator's onset (NaN for a healthy one), ``lost_at``,
    and with ``thresholds`` the ``delay`` (4,) of the first alarm at or after the onset
    (NaN: healthy or missed).  With a ``detector`` (a thresholds file's design) its score
    replaces |r_f|."""
    p = params or FDIParams()
    ctrl = {CONTROLLER: make_controller(CONTROLLER)}
    out: list[dict[str, Any]] = []
    rates = detector is not None and detector.design.needs_rates
    logs, chunk = (("residual", "obs"), CHUNK // 4) if rates else (("residual",), CHUNK)
    by_path: dict[str, list[int]] = {}
    for i, e in enumerate(episodes):
        by_path.setdefault(e.path, []).append(i)
    rows: dict[int, dict[str, Any]] = {}
    for path, idx in by_path.items():
        for lo in range(0, len(idx), chunk):
            part = [episodes[i] for i in idx[lo:lo + chunk]]
            residual = TDEResidual(params=p)
            res = run_suite(ctrl, [e.scenario for e in part], trajectory=PATHS[path],
                            residual=residual, logs=logs, fidelity=fidelity,
                            progress=f"FDI {path}" if progress else False)
            k1 = res.logs["residual"][CONTROLLER].shape[0]
            t = np.arange(k1) * (PATHS[path].duration / (k1 - 1))
            r = _scores(res, t, p, detector, residual.alpha)
            for j, e in enumerate(part):
                on = _onsets(e)
                x = r[:, j]
                first = on.min()
                d = {"id": e.id, "whole": x.max(axis=0), "faulty": np.isfinite(on),
                     "pre": x[t < first].max(axis=0) if (t < first).any() else np.zeros(4),
                     "post": np.array([x[t >= on[a], a].max() if np.isfinite(on[a]) and
                                       (t >= on[a]).any() else math.nan for a in range(4)]),
                     "lost_at": None if math.isnan(res.loss_time[0, j])
                     else float(res.loss_time[0, j]), "delay": np.full(4, math.nan)}
                if thresholds is not None:
                    for a in np.flatnonzero(d["faulty"]):
                        hit = np.flatnonzero((t >= on[a]) & (x[:, a] > thresholds[a]))
                        if hit.size:
                            d["delay"][a] = float(t[hit[0]] - on[a])
                rows[idx[lo + j]] = d
    out = [rows[i] for i in range(len(episodes))]
    return out


def _smallest(levels: dict[str, list[dict[str, Any]]], a: int) -> float | None:
    """The smallest magnitude level from which on actuator ``a`` is detected in >= 95 % of
    its runs at that level and at every larger level with runs (each with >= MIN_RUNS)."""
    best = None
    for mag in sorted(levels, key=float, reverse=True):
        c = levels[mag][a]
        if not c["n"]:
            continue
        if c["n"] < MIN_RUNS or c["p"] < DETECT_LEVEL:
            break
        best = float(mag)
    return best


def _rate(k: int, n: int) -> dict[str, Any]:
    return asdict(stats.wilson_ci(k, n)) | {"k": int(k), "n": int(n)}


def _detectability(faulty: list[dict[str, Any]], faulty_eps: Sequence[SuiteEpisode],
                   zop: np.ndarray) -> dict[str, Any]:
    """Detection per (kind, level, actuator) on the single-fault episodes, and the smallest
    level detected with 95 % confidence."""
    det: dict[str, Any] = {}
    for kind in KINDS:
        lv = {}
        for li, mag in enumerate(LEVELS[kind]):
            cells = []
            for a in range(4):
                hits = [bool(d["post"][a] > zop[a]) for d, e in zip(faulty, faulty_eps,
                                                                   strict=True)
                        if e.family == "single" and e.kind == kind and e.level == li + 1
                        and d["faulty"][a]]
                cells.append({"n": len(hits), "detected": int(sum(hits)),
                              "p": (sum(hits) / len(hits)) if hits else None})
            lv[str(mag)] = cells
        smallest = [_smallest(lv, a) for a in range(4)]
        det[kind] = {"levels": lv, "smallest_detected_95": smallest}
    return det


def analyse(calib: list[dict[str, Any]], clean: list[dict[str, Any]],
            faulty: list[dict[str, Any]], faulty_eps: Sequence[SuiteEpisode],
            params: FDIParams | None = None, peak: np.ndarray | None = None,
            floor: float | None = None, margin: float | None = None) -> dict[str, Any]:
    """Every FDI score from the per-episode peaks (see the module docstring); ``peak``,
    ``floor`` and ``margin``: a thresholds file's calibration peak, its design's floor and
    the factor it was calibrated with, the operating point (default: the peak over
    ``calib``, ``FDIParams.floor``, ``FDIParams.margin``)."""
    p = params or FDIParams()
    peak = np.max([c["whole"] for c in calib], axis=0) if peak is None else np.asarray(peak)
    low = p.floor if floor is None else floor

    def z(f: float) -> np.ndarray:
        return np.maximum(f * peak, low)

    W = np.array([c["whole"] for c in clean])  # (Nc, 4)
    POST = np.array([d["post"] for d in faulty])  # (Nf, 4), NaN healthy
    F = np.array([d["faulty"] for d in faulty])
    WF = np.array([d["whole"] for d in faulty])
    PRE = np.array([d["pre"] for d in faulty])
    roc: dict[str, Any] = {"factor": FACTORS.tolist()}
    for a in range(4):
        roc[f"a{a + 1}"] = {
            "false_alarm": [float(np.mean(W[:, a] > z(f)[a])) for f in FACTORS],
            "detection": [float(np.mean(POST[F[:, a], a] > z(f)[a])) if F[:, a].any()
                          else None for f in FACTORS]}
    post_any = np.where(F, POST, -np.inf)
    roc["overall"] = {
        "false_alarm": [float(np.mean((W > z(f)).any(axis=1))) for f in FACTORS],
        "detection": [float(np.mean((post_any > z(f)).any(axis=1))) for f in FACTORS]}
    auc = {}
    for a in range(4):
        pos, neg = POST[F[:, a], a] / peak[a], W[:, a] / peak[a]
        auc[f"a{a + 1}"] = (None if not (len(pos) and len(neg)) else float(
            sps.mannwhitneyu(pos, neg, alternative="greater").statistic / (len(pos) * len(neg))))
    pos = np.concatenate([POST[F[:, a], a] / peak[a] for a in range(4)])
    neg = (W / peak).max(axis=1)
    auc["overall"] = float(sps.mannwhitneyu(pos, neg, alternative="greater").statistic
                           / (len(pos) * len(neg)))

    factor = p.margin if margin is None else float(margin)
    zop = z(factor)
    op = {"factor": factor, "thresholds": zop.tolist(), "calibration_peak": peak.tolist(),
          "false_alarm_runs": _rate(int((W > zop).any(axis=1).sum()), len(W)),
          "false_alarm_per_actuator": [_rate(int((W[:, a] > zop[a]).sum()), len(W))
                                       for a in range(4)],
          "pre_onset_alarm_in_faulty_runs": _rate(int((PRE > zop).any(axis=1).sum()),
                                                  len(PRE)),
          "detection_pairs": _rate(int((POST[F] > np.broadcast_to(zop, F.shape)[F]).sum()),
                                   int(F.sum())),
          "detection_per_actuator": [_rate(int((POST[F[:, a], a] > zop[a]).sum()),
                                           int(F[:, a].sum())) for a in range(4)]}
    # delays per group
    delays: dict[str, list[float]] = {}
    for d, e in zip(faulty, faulty_eps, strict=True):
        g = "combo" if e.family == "combo" else e.kind
        delays.setdefault(g, []).extend(float(x) for x in d["delay"] if np.isfinite(x))
    delay_summary = {g: {"n": len(v), "median_ms": 1e3 * float(np.median(v)) if v else None,
                         "p90_ms": 1e3 * float(np.percentile(v, 90)) if v else None,
                         "median_ci_ms": None if len(v) < 2 else
                         {k: (None if x is None else 1e3 * x) for k, x in
                          asdict(stats.median_ci(v, n_resamples=1999)).items()
                          if k != "method"}}
                     for g, v in sorted(delays.items())}
    det = _detectability(faulty, faulty_eps, zop)
    # isolation
    flagged = WF > zop
    exact = (flagged == F).all(axis=1)
    tp, fp, fn = int((flagged & F).sum()), int((flagged & ~F).sum()), int((~flagged & F).sum())
    prec = tp / (tp + fp) if tp + fp else math.nan
    rec = tp / (tp + fn) if tp + fn else math.nan
    f1 = 2 * tp / (2 * tp + fp + fn) if tp + fp + fn else math.nan
    iso = {"exact_match": _rate(int(exact.sum()), len(exact)), "precision": prec,
           "recall": rec, "f1": f1, "tp": tp, "fp": fp, "fn": fn}
    return {"controller": CONTROLLER, "roc": roc, "auc": auc, "operating_point": op,
            "delays": delay_summary, "delays_raw_s": delays, "detectability": det,
            "isolation": iso, "params": asdict(p)}


def _pct(d: dict[str, Any]) -> str:
    return (f"{100 * d['estimate']:.1f} % [{100 * d['low']:.1f}, {100 * d['high']:.1f}] "
            f"({d['k']}/{d['n']})")


def markdown(r: dict[str, Any], n: dict[str, int]) -> str:
    """The FDI section (``fdi.md``)."""
    op, iso = r["operating_point"], r["isolation"]
    lines = ["# FDI benchmark (TDE residual, Eq. 42, under ANFITSM-TDE)", "",
             f"Calibration: {n['calib']} fault-free/uncertainty/noise episodes of the *train* "
             f"split; false alarms: {n['clean']} such episodes of the *test* split; faults: "
             f"{n['faulty']} single/combo/Eq. 44 test episodes (both tracks, scored up to a "
             "loss). No calibration episode is scored. Rates: Wilson 95 % CIs.", "",
             f"Thresholds at factor {op['factor']:g} × the calibration peak: "
             + ", ".join(f"{x:.3f}" for x in op["thresholds"]) + " N m.", "",
             "## Operating point", "",
             "| measure | value |", "|---|---|",
             f"| false-alarm rate (held-out fault-free runs with any alarm) | "
             f"{_pct(op['false_alarm_runs'])} |",
             f"| alarms before the onset in faulty runs | "
             f"{_pct(op['pre_onset_alarm_in_faulty_runs'])} |",
             f"| detection probability (faulty actuator-runs) | {_pct(op['detection_pairs'])} |"]
    for a in range(4):
        lines.append(f"| detection probability, actuator {a + 1} | "
                     f"{_pct(op['detection_per_actuator'][a])} |")
    lines += [f"| isolation exact match | {_pct(iso['exact_match'])} |",
              f"| isolation precision / recall / F1 (micro, run × actuator) | "
              f"{iso['precision']:.3f} / {iso['recall']:.3f} / {iso['f1']:.3f} |", "",
              "## ROC (threshold factor swept 0.25-64)", "",
              "AUC (threshold-free, Mann-Whitney): " + ", ".join(
                  f"{k} {'—' if v is None else f'{v:.3f}'}" for k, v in r["auc"].items())
              + ". Curves: `fdi_roc.png`.", "",
              "## Detection delay at the operating point", "",
              "| fault kind | detected actuator-runs | median (ms) [95 % CI] | 90th pct (ms) |",
              "|---|---:|---:|---:|"]
    for g, d in r["delays"].items():
        ci = d["median_ci_ms"]
        med = "—" if d["median_ms"] is None else f"{d['median_ms']:.1f}"
        cis = "" if not ci or ci["low"] is None else f" [{ci['low']:.1f}, {ci['high']:.1f}]"
        p90 = "—" if d["p90_ms"] is None else f"{d['p90_ms']:.1f}"
        lines.append(f"| {g} | {d['n']} | {med}{cis} | {p90} |")
    lines += ["", "Distributions: `fdi_delays.png`.", "",
              "## Detectability against magnitude (single-fault episodes)", "",
              "Detected/runs per actuator at each magnitude level (bias, intermittent, stuck: "
              "N m; loss of effectiveness: lost fraction; drift: N m/s); smallest level "
              f"detected in ≥ {100 * DETECT_LEVEL:.0f} % of runs at it and every larger level "
              f"(each with ≥ {MIN_RUNS} runs; \"none\": no such level).", "",
              "| kind | level | a1 | a2 | a3 | a4 |", "|---|---:|---:|---:|---:|---:|"]
    for kind, d in r["detectability"].items():
        for mag, cells in d["levels"].items():
            lines.append(f"| {kind} | {mag} | " + " | ".join(
                f"{c['detected']}/{c['n']}" for c in cells) + " |")
        lines.append(f"| {kind} | **smallest ≥ 95 %** | " + " | ".join(
            "none" if s is None else f"{s:g}" for s in d["smallest_detected_95"]) + " |")
    lines += ["", "Curves: `fdi_detectability.png`.", ""]
    return "\n".join(lines)


def figures(r: dict[str, Any], out: Path) -> list[Path]:
    """fdi_roc.png, fdi_delays.png, fdi_detectability.png."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    paths = []
    fig = Figure(figsize=(5.5, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for k, d in r["roc"].items():
        if k == "factor":
            continue
        det = np.array([np.nan if v is None else v for v in d["detection"]], dtype=float)
        ax.plot(d["false_alarm"], det, "-" if k == "overall" else "--",
                lw=2 if k == "overall" else 1, label=f"{k} (AUC {r['auc'][k] or math.nan:.3f})")
    op = r["operating_point"]
    ax.plot(op["false_alarm_runs"]["estimate"], op["detection_pairs"]["estimate"], "ko",
            label=f"operating point (factor {op['factor']:g})")
    ax.set_xlabel("false-alarm rate (held-out fault-free runs)")
    ax.set_ylabel("detection probability")
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("ROC of the TDE residual (factor swept)", fontsize=10)
    fig.tight_layout()
    paths.append(out / "fdi_roc.png")
    fig.savefig(paths[-1], dpi=110)

    fig = Figure(figsize=(10, 4))
    FigureCanvasAgg(fig)
    a1, a2 = fig.subplots(1, 2)
    groups = [g for g, v in r["delays_raw_s"].items() if v]
    data = [1e3 * np.array(r["delays_raw_s"][g]) for g in groups]
    if data:
        a1.boxplot(data, positions=np.arange(1, len(data) + 1), widths=0.5)
        a1.set_xticks(np.arange(1, len(data) + 1), groups, rotation=30, ha="right")
        allv = np.sort(np.concatenate(data))
        a2.step(allv, np.arange(1, len(allv) + 1) / len(allv), where="post")
    a1.set_ylabel("detection delay [ms]")
    a1.set_yscale("log")
    a2.set_xscale("log")
    a2.set_xlabel("detection delay [ms]")
    a2.set_ylabel("empirical CDF (detected actuator-runs)")
    for a in (a1, a2):
        a.grid(alpha=0.3)
    fig.suptitle("Detection delay at the operating point", fontsize=10)
    fig.tight_layout()
    paths.append(out / "fdi_delays.png")
    fig.savefig(paths[-1], dpi=110)

    kinds = list(r["detectability"])
    fig = Figure(figsize=(3.2 * len(kinds), 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(kinds))
    for ax, kind in zip(np.atleast_1d(axes), kinds, strict=True):
        lv = r["detectability"][kind]["levels"]
        mags = [float(m) for m in lv]
        for a in range(4):
            pr = [np.nan if c[a]["p"] is None else c[a]["p"] for c in lv.values()]
            ax.plot(mags, pr, "o-", ms=4, label=f"a{a + 1}")
        ax.axhline(DETECT_LEVEL, color="0.5", ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_ylim(-0.05, 1.05)
        ax.set_title(kind, fontsize=9)
        ax.set_xlabel("magnitude level")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("detection probability")
    np.atleast_1d(axes)[0].legend(fontsize=7)
    fig.tight_layout()
    paths.append(out / "fdi_detectability.png")
    fig.savefig(paths[-1], dpi=110)
    return paths


def load_detector(path: Path, suite: Suite, fidelity: str, transfer: bool = False,
                  design_params: FDIDesignParams | None = None) -> Detector:
    """The detector of a thresholds file, refused unless it was made for this suite, this
    plant (``transfer``: another plant's, the robustness row), ANFITSM-TDE with its gains
    and these FDI parameters (:func:`controllers.fdi_thresholds.check_match`)."""
    doc = read_thresholds(path)
    dp = design_params or FDIDesignParams()
    check_match(doc, str(path), suite_version=suite.version, suite_sha256=suite_sha256(),
                plant=None if transfer else fidelity, controller=CONTROLLER,
                gains_sha256=gains_sha256(make_controller(CONTROLLER)),
                fdi_params=FDIParams(), design_params=dp)
    return Detector(doc, design_params=dp)


def _calibration(doc: dict[str, Any] | None, path: Path | None) -> dict[str, Any]:
    """What fdi.json says about the thresholds: their file (or the built-in calibration)."""
    if doc is None:
        return {"source": "built-in: the ideal train split, Eq. 43", "design": "eq42",
                "plant": "ideal"}
    return {"file": str(path), "design": doc["design"], "plant": doc["plant"],
            "source": doc["source"], "split": doc["split"], "n_episodes": len(doc["episodes"]),
            "date": doc["date"], "command": doc["command"], "values": doc["values"]}


def score(detector: Detector | None, clean_eps: Sequence[SuiteEpisode],
          faulty_eps: Sequence[SuiteEpisode], calib: list[dict[str, Any]] | None,
          fidelity: str, progress: bool = False) -> dict[str, Any]:
    """Every FDI score of a detector (None: Eq. 42 with ``calib``'s peaks) on the held-out
    episodes on the plant of ``fidelity``."""
    p = FDIParams()
    if detector is None:
        peak = np.max([c["whole"] for c in calib], axis=0)
        zop, floor, margin = np.maximum(p.margin * peak, p.floor), None, None
    else:
        peak = np.asarray(detector.doc["values"]["peak"])
        zop = detector.thresholds
        floor = detector.design.floor(p, detector.design_params)
        margin = detector.margin
    clean = residual_peaks(clean_eps, progress, zop, p, fidelity, detector)
    faulty = residual_peaks(faulty_eps, progress, zop, p, fidelity, detector)
    return analyse(calib or [], clean, faulty, faulty_eps, p, peak, floor, margin)


def run(suite: Suite, out: Path, quick: bool = False, progress: bool = True,
        fidelity: str = "ideal", thresholds: Path | None = None,
        transfer: bool = False) -> dict[str, Any]:
    """Score the FDI on test on the plant of ``fidelity``; write fdi.md, fdi.json and the
    figures (``fdi_<level>.md``/``.json`` and ``<level>/`` figures for a level other than
    ideal).  Thresholds: calibrated on train on the ideal plant (the thresholds the FDI
    ships with), or a thresholds file's (``thresholds``; ``transfer`` admits another
    plant's file; the outputs are tagged ``_<level>_<design>_cal-<plant>``)."""
    p = FDIParams()
    calib_eps, clean_eps, faulty_eps = fdi_episodes(suite, quick)
    detector = None if thresholds is None else load_detector(thresholds, suite, fidelity,
                                                             transfer)
    calib = residual_peaks(calib_eps, progress, params=p) if detector is None else None
    r = score(detector, clean_eps, faulty_eps, calib, fidelity, progress)
    r["fidelity"] = fidelity
    r["calibration"] = _calibration(None if detector is None else detector.doc, thresholds)
    r["calibration_ids"] = ([e.id for e in calib_eps] if detector is None else
                            [e["id"] for e in detector.doc["episodes"]])
    r["scored_ids"] = [e.id for e in clean_eps + faulty_eps]
    out.mkdir(parents=True, exist_ok=True)
    tag = "" if fidelity == "ideal" else f"_{fidelity}"
    if detector is not None:
        tag = f"_{fidelity}_{detector.doc['design']}_cal-{detector.doc['plant']}"
    (out / f"fdi{tag}.json").write_text(json.dumps(r, indent=1, default=float))
    c = r["calibration"]
    head = "" if not tag else (f"Plant fidelity: **{fidelity}** (thresholds calibrated on the "
                               "ideal plant's training split, as shipped).\n\n")
    if detector is not None:
        head = (f"Plant fidelity: **{fidelity}**; thresholds: design `{c['design']}` "
                f"calibrated on the {c['plant']} plant's {c['split'] or 'own'} fault-free "
                f"runs ({c['n_episodes']} episodes, `{c['file']}`).\n\n")
    (out / f"fdi{tag}.md").write_text(head + markdown(r, {"calib": len(r["calibration_ids"]),
                                                          "clean": len(clean_eps),
                                                          "faulty": len(faulty_eps)}))
    if tag:
        (out / tag[1:]).mkdir(exist_ok=True)
    figures(r, out if not tag else out / tag[1:])
    return r


__all__ = ["CONTROLLER", "analyse", "fdi_episodes", "load_detector", "residual_peaks", "run",
           "score"]
