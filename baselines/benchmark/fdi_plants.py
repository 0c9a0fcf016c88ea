"""The FDI benchmark per plant fidelity level: its own calibration and the ideal one.

    python -m baselines.benchmark.fdi_plants [--quick] [--design eq42] [--out DIR]

For each level (docs/fidelity.md): (a) thresholds calibrated on that level's *train*
fault-free episodes — the main row — and (b) the ideal plant's calibration transferred —
the robustness row; both scored on the *test* split's faulty episodes and on held-out
fault-free runs: the test split's fault-free, uncertainty and noise episodes plus
:data:`EXTRA_DRAWS` fresh draws of the same cells (:func:`baselines.suites.benchmark.
fresh_draw`, seeds :data:`SEED0`+; >= 100 runs per level).  False alarms, detection,
delay, exact isolation (Wilson / bootstrap CIs), AUC and detection at a 5 % false-alarm
rate (bootstrap CIs).  Writes ``fdi_plants.json`` and ``fdi_plants.md`` (the report's FDI
page shows them).
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.benchmark.calibrate import calibrate_level
from baselines.benchmark.fdi import fdi_episodes
from baselines.benchmark.fdi_scores import evaluate, num, pct, summary
from baselines.suites.benchmark import FAULT_FREE_FAMILIES, Suite, fresh_draw, load_suite
from controllers.fdi_designs import names
from controllers.fdi_thresholds import Detector
from schonflies_env.sim.fidelity import LEVEL_NAMES

SEED0 = 6_000_000
"""chosen: the fresh fault-free draws' seeds (SEED0 + 10,000 d + cell), outside every
split's range and the tuning margin's 9,000,000+."""
EXTRA_DRAWS = 1
"""chosen: one fresh draw of the test split's 54 fault-free cells: 108 held-out fault-free
runs per level with the split's own (the acceptance asks for >= 100)."""


def clean_runs(suite: Suite, quick: bool = False, draws: int = EXTRA_DRAWS) -> list[Any]:
    """The held-out fault-free episodes (--quick: the FDI benchmark's quick subset only)."""
    _, clean, _ = fdi_episodes(suite, quick)
    if quick:
        return clean
    for d in range(draws):
        clean += fresh_draw("test", SEED0 + 10_000 * d, FAULT_FREE_FAMILIES)
    return clean


def measure(levels: Sequence[str], design: str = "eq42", quick: bool = False,
            progress: bool = False, suite: Suite | None = None) -> dict[str, Any]:
    """rows[level] = {"own": summary, "ideal": summary}."""
    suite = suite or load_suite(check=False)
    _, _, faulty = fdi_episodes(suite, quick)
    clean = clean_runs(suite, quick)
    ideal = calibrate_level("ideal", design, quick=quick, suite=suite)
    rows: dict[str, dict[str, Any]] = {}
    for lv in levels:
        own = ideal if lv == "ideal" else calibrate_level(lv, design, quick=quick, suite=suite)
        rows[lv] = {"own": summary(evaluate(Detector(own), clean, faulty, lv, progress))}
        if lv != "ideal":
            rows[lv]["ideal"] = summary(evaluate(Detector(ideal), clean, faulty, lv, progress))
        rows[lv]["thresholds_own"] = own["values"]["thresholds"]
    return {"design": design, "quick": quick, "levels": list(levels), "n_clean": len(clean),
            "n_faulty": len(faulty), "rows": rows}


def markdown(doc: dict[str, Any]) -> str:
    lines = [f"# FDI per plant (design `{doc['design']}`, ANFITSM-TDE)", "",
             f"Held-out: {doc['n_clean']} fault-free runs, {doc['n_faulty']} faulty test "
             f"episodes{' (--quick)' if doc['quick'] else ''}. *own*: thresholds calibrated "
             "on the level's train fault-free runs (the main row); *ideal*: the ideal "
             "plant's, transferred (the robustness row). Wilson / bootstrap 95 % CIs.", "",
             "| level | calibration | false alarms (runs) | detection (actuator-runs) | "
             "median delay (ms) | exact isolation | AUC | detection at 5 % FA |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for lv, by in doc["rows"].items():
        for cal in ("own", "ideal"):
            if cal not in by:
                continue
            r = by[cal]
            d = r["detection_delay_median_ms"]
            lines.append(f"| {lv} | {cal} | {pct(r['false_alarm_runs'])} | "
                         f"{pct(r['detection_pairs'])} | {num(d, '.1f') if d else '—'} | "
                         f"{pct(r['isolation_exact'])} | {num(r['auc'])} | "
                         f"{pct(r['detection_at_matched_fa'])} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring)."""
    ap = argparse.ArgumentParser(description="The FDI benchmark at every plant fidelity "
                                 "level: own calibration and the ideal one transferred.")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--design", default="eq42", choices=names())
    ap.add_argument("--out", type=Path, default=Path("results/fdi"))
    ap.add_argument("--quick", action="store_true", help="the FDI benchmark's quick subsets, "
                    "the smallest calibration, no fresh draws")
    args = ap.parse_args(argv)
    doc = measure(args.levels, args.design, args.quick, progress=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fdi_plants.json").write_text(json.dumps(doc, indent=1, default=float))
    (args.out / "fdi_plants.md").write_text(markdown(doc))
    print(markdown(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["clean_runs", "main", "measure"]
