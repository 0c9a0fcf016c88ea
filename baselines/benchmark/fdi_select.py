"""Choose the FDI's decision statistic by measurement, on the validation split only.

    python -m baselines.benchmark.fdi_select [--quick] [--levels ideal worn] [--out DIR]
    python -m baselines.benchmark.fdi_select --designs eq42 --out DIR   # the margin only

Each design of :mod:`controllers.fdi_designs` is calibrated on a level's *train*
fault-free episodes (:func:`baselines.benchmark.calibrate.calibrate_level`) and scored on
that level's *validation* episodes (fault-free, uncertainty and noise for the false alarms;
single-fault and combo episodes for detection): the same episodes for every design, so
each design is paired with the Eq. 42 baseline.  The rule (:data:`RULE`): the design with
the best worst-level detection at a 5 % false-alarm rate; ties (within 0.01) by the mean
AUC.  Then the chosen design's calibration margin (``FDIDesignParams.calibration_margin``)
by :mod:`baselines.benchmark.fdi_margin`'s rule, from the same validation fault-free runs
(``--designs eq42`` measures the baseline only: the margin without the comparison).  The
test split is never read.  Writes ``fdi_select.json`` and ``fdi_select.md`` (with a
``margin`` section).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.benchmark import fdi_margin
from baselines.benchmark.calibrate import calibrate_level
from baselines.benchmark.fdi_scores import evaluate, num, paired, pct, summary
from baselines.suites.benchmark import FAULT_FREE_FAMILIES, Suite, SuiteEpisode, load_suite
from controllers.fdi_designs import names
from controllers.fdi_thresholds import Detector
from schonflies_env.sim.fidelity import LEVEL_NAMES

SPLIT = "validation"
FAULTY = ("single", "combo")
QUICK_STRIDE = 4
"""chosen: --quick keeps the paper path's validation episodes, every 4th faulty one."""
RULE = ("the design with the highest worst-level detection of faulty actuator-runs at a 5 % "
        "false-alarm rate (validation split); ties within 0.01 by the mean AUC")
TIE = 0.01
"""chosen: detection rates within one point are a tie (the validation split's faulty
actuator-runs: ~200 per level, a binomial SE of ~3 points)."""


def selection_episodes(suite: Suite, quick: bool = False
                       ) -> tuple[list[SuiteEpisode], list[SuiteEpisode]]:
    """(fault-free, faulty) episodes of the validation split (--quick: the paper path)."""
    eps = [e for e in suite.select(split=SPLIT) if not quick or e.path == "paper"]
    clean = [e for e in eps if e.family in FAULT_FREE_FAMILIES]
    faulty = [e for e in eps if e.family in FAULTY]
    return clean, faulty[::QUICK_STRIDE] if quick else faulty


def choose(rows: dict[str, dict[str, dict[str, Any]]]) -> str:
    """The design by :data:`RULE` from rows[design][level] = summary."""
    def worst(d: str) -> float:
        v = [r["detection_at_matched_fa"]["estimate"] for r in rows[d].values()]
        return float(np.nanmin(v)) if np.isfinite(v).any() else -1.0

    best = max(worst(d) for d in rows)
    tied = [d for d in rows if worst(d) >= best - TIE]
    return max(tied, key=lambda d: np.nanmean([r["auc"]["estimate"] for r in rows[d].values()]))


def measure(levels: Sequence[str], designs: Sequence[str], quick: bool = False,
            progress: bool = False, suite: Suite | None = None) -> dict[str, Any]:
    """Every design at every level on the validation split, paired with ``eq42``."""
    suite = suite or load_suite(check=False)
    clean, faulty = selection_episodes(suite, quick)
    rows: dict[str, dict[str, Any]] = {d: {} for d in designs}
    pairs: dict[str, dict[str, Any]] = {d: {} for d in designs if d != "eq42"}
    scored: dict[str, dict[str, Any]] = {d: {} for d in designs}
    for lv in levels:
        for d in designs:
            doc = calibrate_level(lv, d, quick=quick, suite=suite)
            scored[d][lv] = evaluate(Detector(doc), clean, faulty, lv, progress)
            rows[d][lv] = summary(scored[d][lv])
        if "eq42" in designs:
            for d in pairs:
                pairs[d][lv] = paired(scored["eq42"][lv], scored[d][lv])
    chosen = choose(rows)
    margin = fdi_margin.section(scored[chosen], chosen, [e.id for e in clean])
    return {"split": SPLIT, "quick": quick, "levels": list(levels), "designs": list(designs),
            "n_clean": len(clean), "n_faulty": len(faulty), "rows": rows,
            "paired_vs_eq42": pairs, "rule": RULE, "chosen": chosen, "margin": margin}


def markdown(doc: dict[str, Any]) -> str:
    lines = ["# FDI design selection (validation split)", "",
             f"Calibration: each level's train fault-free episodes; scored on "
             f"{doc['n_clean']} fault-free and {doc['n_faulty']} faulty validation episodes"
             f"{' (--quick)' if doc['quick'] else ''}. Rule: {doc['rule']}. "
             f"**Chosen: `{doc['chosen']}`.**", "",
             "| design | level | false alarms (runs) | detection (actuator-runs) | "
             "AUC [95 % CI] | detection at 5 % FA | Δ AUC vs eq42 | Δ detection vs eq42 |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for d, by in doc["rows"].items():
        for lv, r in by.items():
            p = doc["paired_vs_eq42"].get(d, {}).get(lv, {})
            lines.append(f"| {d} | {lv} | {pct(r['false_alarm_runs'])} | "
                         f"{pct(r['detection_pairs'])} | {num(r['auc'])} | "
                         f"{pct(r['detection_at_matched_fa'])} | {num(p.get('delta_auc'))} | "
                         f"{num(p.get('delta_detection_at_matched_fa'))} |")
    return "\n".join(lines) + "\n\n" + fdi_margin.markdown(doc["margin"])


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring)."""
    ap = argparse.ArgumentParser(description="Choose the FDI design on the validation split.")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--designs", nargs="+", default=names(), choices=names())
    ap.add_argument("--out", type=Path, default=Path("results/fdi"))
    ap.add_argument("--quick", action="store_true", help="the paper path, fewer episodes")
    args = ap.parse_args(argv)
    doc = measure(args.levels, args.designs, args.quick, progress=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fdi_select.json").write_text(json.dumps(doc, indent=1, default=float))
    (args.out / "fdi_select.md").write_text(markdown(doc))
    print(markdown(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["RULE", "choose", "main", "measure", "selection_episodes"]
