"""Detection probability against fault size: per fault kind, the magnitude at which the
calibrated detector reaches 50 % and 90 % detection, at each plant fidelity level.

    python -m baselines.benchmark.fdi_curve [--quick] [--design eq42] [--out DIR]

Fresh single-fault scenarios (seeds :data:`SEED0`+, none of the suite's), the magnitude
drawn log-uniformly over :data:`RANGES` (random sign but for a loss of effectiveness), the
onset uniformly in :data:`ONSET`, the uncertainty and noise from the random ranges
(``ScenarioFamily``'s defaults), the paths in turn; run under ANFITSM-TDE on the level's
plant with thresholds calibrated on that level's train fault-free runs.  A run counts as
detected when the faulty actuator's score exceeds its threshold at or after the onset
(scored up to a loss).  Curve: logistic regression of detection on log magnitude
(maximum likelihood); M50, M90 from it; 95 % CIs by bootstrap over the runs.  Writes
``fdi_curve.json`` and ``fdi_curve.md``.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import optimize

from baselines.benchmark.calibrate import calibrate_level
from baselines.benchmark.fdi import residual_peaks
from baselines.suites.benchmark import KINDS, PATHS, SuiteEpisode, load_suite
from controllers.fdi_designs import names
from controllers.fdi_thresholds import Detector
from controllers.params import FDIParams
from schonflies_env.sim.families import ScenarioFamily
from schonflies_env.sim.fidelity import LEVEL_NAMES

SEED0 = 7_000_000
"""chosen: the curve's scenario seeds (SEED0 + i), outside every split's range."""
RANGES = {"bias": (0.1, 24.0), "intermittent": (0.1, 24.0),
          "loss_of_effectiveness": (0.02, 0.9), "stuck": (0.05, 6.0), "drift": (0.05, 10.0)}
"""chosen: from well below the suite's smallest level (LEVELS / 25) to its largest, so the
50 % and 90 % points fall inside the range (units as LEVELS: N m, lost fraction, N m/s)."""
ONSET = (0.65, 2.35)
"""chosen: the suite's onsets' span (0.75-2.25 s, ±0.1)."""
N_RUNS = {False: 150, True: 12}
"""chosen: runs per kind and level (full, --quick): 150 runs over the range put ~40 of them
within a factor 2 of M50 when the curve is steep, a binomial SE of <= 8 points there."""
N_BOOT = 499
"""chosen: bootstrap resamples of M50 / M90."""


def curve_episodes(kind: str, n: int, seed0: int = SEED0) -> list[SuiteEpisode]:
    """n fresh single-fault episodes of ``kind`` over its magnitude range."""
    lo, hi = RANGES[kind]
    out = []
    for i in range(n):
        seed = seed0 + 10_000 * KINDS.index(kind) + i
        rng = np.random.default_rng(seed)
        m = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        sign = 1.0 if kind == "loss_of_effectiveness" or rng.random() < 0.5 else -1.0
        fam = ScenarioFamily(name=f"curve-{kind}", kinds=(kind,), n_faults=(1, 1),
                             magnitude={kind: (sign * m, sign * m)}, onset=ONSET)
        sc = fam.draw(rng)
        path = list(PATHS)[i % len(PATHS)]
        out.append(SuiteEpisode(id=f"curve-{kind}-{i:04d}", split="curve", family="single",
                                kind=kind, level=None, magnitude=m, onset=sc.faults[0].onset,
                                path=path, track="scored-to-loss", seed=seed, scenario=sc,
                                feasibility={}))
    return out


def fit_logistic(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(a, b) of P(y) = 1 / (1 + exp(-(a + b x))) by maximum likelihood."""
    def nll(w: np.ndarray) -> float:
        z = w[0] + w[1] * x
        return float(np.sum(np.logaddexp(0.0, z) - y * z))

    w = optimize.minimize(nll, np.array([0.0, 1.0]), method="Nelder-Mead",
                          options={"xatol": 1e-6, "fatol": 1e-9, "maxiter": 4000}).x
    return float(w[0]), float(w[1])


def quantiles(a: float, b: float, ps: Sequence[float] = (0.5, 0.9)) -> list[float | None]:
    """The magnitudes exp((logit p - a) / b) (None for a flat or falling curve)."""
    if not b > 1e-9:
        return [None for _ in ps]
    return [float(math.exp((math.log(p / (1 - p)) - a) / b)) for p in ps]


def fit_curve(m: np.ndarray, y: np.ndarray, seed: int = 0) -> dict[str, Any]:
    """The logistic fit on log m with M50, M90 and their bootstrap CIs."""
    x = np.log(m)
    a, b = fit_logistic(x, y)
    est = quantiles(a, b)
    rng = np.random.default_rng(seed)
    boot = []
    for _ in range(N_BOOT):
        i = rng.integers(0, len(x), len(x))
        q = quantiles(*fit_logistic(x[i], y[i]))
        boot.append([math.nan if v is None else v for v in q])
    lo, hi = np.nanpercentile(np.array(boot), [2.5, 97.5], axis=0)
    det, miss = x[y > 0.5], x[y < 0.5]
    # perfectly separated runs make the ML slope unbounded: M50 ~ M90 then only says
    # "between the largest missed and the smallest detected magnitude"
    separated = bool(det.size and miss.size and miss.max() < det.min())
    return {"a": a, "b": b, "n": int(len(x)), "detected": int(y.sum()),
            "separated": separated,
            "m50": {"estimate": est[0], "low": float(lo[0]), "high": float(hi[0])},
            "m90": {"estimate": est[1], "low": float(lo[1]), "high": float(hi[1])}}


def measure(levels: Sequence[str], design: str = "eq42", quick: bool = False,
            progress: bool = False) -> dict[str, Any]:
    """curves[level][kind] = fit_curve over fresh draws."""
    suite = load_suite(check=False)
    out: dict[str, dict[str, Any]] = {}
    for lv in levels:
        det = Detector(calibrate_level(lv, design, quick=quick, suite=suite))
        out[lv] = {}
        for kind in KINDS:
            eps = curve_episodes(kind, N_RUNS[quick])
            rows = residual_peaks(eps, progress, det.thresholds, FDIParams(), lv, det)
            a = [int(np.flatnonzero(r["faulty"])[0]) for r in rows]
            y = np.array([float(r["post"][i] > det.thresholds[i]) for r, i in
                          zip(rows, a, strict=True)])
            m = np.array([e.magnitude for e in eps])
            out[lv][kind] = fit_curve(m, y) | {"magnitude": m.tolist(),
                                              "detected_runs": y.astype(int).tolist()}
    return {"design": design, "quick": quick, "ranges": RANGES, "curves": out}


def _m(d: dict[str, Any], c: dict[str, Any]) -> str:
    e = d["estimate"]
    if c["detected"] in (0, c["n"]):
        return "none detected" if c["detected"] == 0 else "all detected"
    if e is None:
        return "—"
    return f"{e:.3g} [{d['low']:.3g}, {d['high']:.3g}]"


def markdown(doc: dict[str, Any]) -> str:
    lines = [f"# FDI detectability against fault size (design `{doc['design']}`)", "",
             "Magnitude at which detection of the faulty actuator reaches 50 % / 90 % "
             "(logistic fit on log magnitude, bootstrap 95 % CI); fresh single-fault runs"
             f"{' (--quick)' if doc['quick'] else ''}; thresholds calibrated on each "
             "level's train fault-free runs.", "",
             "| level | kind | range | runs (detected) | M50 | M90 |",
             "|---|---|---|---:|---:|---:|"]
    for lv, by in doc["curves"].items():
        for kind, c in by.items():
            lo, hi = doc["ranges"][kind]
            lines.append(f"| {lv} | {kind} | {lo:g}-{hi:g} | {c['n']} ({c['detected']}) | "
                         f"{_m(c['m50'], c)} | {_m(c['m90'], c)}"
                         f"{' (separated)' if c['separated'] else ''} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring)."""
    ap = argparse.ArgumentParser(description="Detection probability against fault size, "
                                 "per fault kind and plant fidelity level.")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--design", default="eq42", choices=names())
    ap.add_argument("--out", type=Path, default=Path("results/fdi"))
    ap.add_argument("--quick", action="store_true", help=f"{N_RUNS[True]} runs per kind")
    args = ap.parse_args(argv)
    doc = measure(args.levels, args.design, args.quick, progress=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fdi_curve.json").write_text(json.dumps(doc, indent=1, default=float))
    (args.out / "fdi_curve.md").write_text(markdown(doc))
    print(markdown(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["RANGES", "curve_episodes", "fit_curve", "fit_logistic", "main", "measure"]
