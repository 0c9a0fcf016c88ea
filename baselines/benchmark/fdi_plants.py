"""The FDI benchmark per plant fidelity level: its own calibration and the ideal one.

    python -m baselines.benchmark.fdi_plants [--quick] [--design eq42] [--out DIR] [--docs DIR]
    python -m baselines.benchmark.fdi_plants --from DIR --docs docs   # from an earlier run

For each level (docs/fidelity.md): (a) thresholds calibrated on that level's *train*
fault-free episodes — the main row — and (b) the ideal plant's calibration transferred —
the robustness row; both scored on the *test* split's faulty episodes and on held-out
fault-free runs: the test split's fault-free, uncertainty and noise episodes plus
:data:`EXTRA_DRAWS` fresh draws of the same cells (:func:`baselines.suites.benchmark.
fresh_draw`, seeds :data:`SEED0`+; >= 100 runs per level).  False alarms, detection,
delay, exact isolation (Wilson / bootstrap CIs), AUC and detection at a 5 % false-alarm
rate (bootstrap CIs).  Writes ``fdi_plants.json`` and ``fdi_plants.md`` (the report's FDI
page shows them; a benchmark run over more than one level, FDI on, writes them too and
appends the table to its ``robustness.md``: ``python -m baselines.benchmark --docs docs``
then publishes the same blocks).

``--docs DIR``: the table (:func:`markdown_table`, the one rendering of the rows) is written
between ``<!-- BEGIN fdi-plants (baselines.benchmark.fdi_plants) -->`` and
``<!-- END fdi-plants -->`` in ``DIR/fdi-calibration.md`` and ``DIR/fidelity.md``, its first
line saying which run it is (date, commit, CPU, command); ``--from DIR`` takes that run's
``fdi_plants.json`` instead of measuring.  A ``--quick`` run is refused for the docs.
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
from baselines.engine.docblocks import write_blocks
from baselines.engine.provenance import provenance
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
TAG = "fdi-plants"
"""The generated block's tag in the docs."""
SOURCE = "baselines.benchmark.fdi_plants"
"""The command named in the block's marker."""
DOCS_FILES = ("fdi-calibration.md", "fidelity.md")
"""The docs (in --docs DIR) that carry the block."""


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
    """rows[level] = {"own": summary, "ideal": summary}; ``table``: :func:`table_rows` (the
    report's rows); ``meta``: provenance and the calibration margin."""
    prov = provenance()  # the code as the measurement starts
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
    meta = {**prov, "calibration_margin": ideal["design_params"]["calibration_margin"]}
    doc = {"design": design, "quick": quick, "levels": list(levels), "n_clean": len(clean),
           "n_faulty": len(faulty), "rows": rows, "meta": meta}
    return {**doc, "table": table_rows(doc)}


def table_rows(doc: dict[str, Any]) -> list[dict[str, Any]]:
    """The table's rows in order: per level its own calibration, then the ideal one
    transferred; each ``{"level", "calibration", **summary}`` (stored as the document's
    ``table``: the report's FDI page shows these)."""
    return [{"level": lv, "calibration": cal, **r} for lv, by in doc["rows"].items()
            for cal in ("own", "ideal") if isinstance(r := by.get(cal), dict)]


def intro(doc: dict[str, Any]) -> str:
    """What the table's rows are."""
    margin = (doc.get("meta") or {}).get("calibration_margin")
    return (f"Design `{doc['design']}` under ANFITSM-TDE"
            f"{f', calibration margin {margin:g}' if margin is not None else ''}; held-out: "
            f"{doc['n_clean']} fault-free runs, {doc['n_faulty']} faulty test episodes"
            f"{' (--quick)' if doc['quick'] else ''}. *own*: thresholds calibrated on the "
            "level's train fault-free runs (the main row); *ideal*: the ideal plant's, "
            "transferred (the robustness row). Wilson / bootstrap 95 % CIs.")


def markdown_table(doc: dict[str, Any]) -> str:
    """The per-plant rows of :func:`measure`'s document as a Markdown table (the one
    rendering: fdi_plants.md, the benchmark's robustness.md and the docs' blocks)."""
    lines = ["| level | calibration | false alarms (runs) | detection (actuator-runs) | "
             "median delay (ms) | exact isolation | AUC | detection at 5 % FA |",
             "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in table_rows(doc):
        d = r["detection_delay_median_ms"]
        lines.append(f"| {r['level']} | {r['calibration']} | {pct(r['false_alarm_runs'])} | "
                     f"{pct(r['detection_pairs'])} | {num(d, '.1f') if d else '—'} | "
                     f"{pct(r['isolation_exact'])} | {num(r['auc'])} | "
                     f"{pct(r['detection_at_matched_fa'])} |")
    return "\n".join(lines) + "\n"


def markdown(doc: dict[str, Any], title: str = "#") -> str:
    """``fdi_plants.md``: a title (at heading level ``title``), :func:`intro` and the table."""
    return (f"{title} FDI per plant (design `{doc['design']}`, ANFITSM-TDE)\n\n"
            f"{intro(doc)}\n\n{markdown_table(doc)}")


def stamp(doc: dict[str, Any]) -> str:
    """The block's first line: which run it comes from (as the benchmark's blocks say)."""
    meta = doc.get("meta") or {}
    git = meta.get("git_revision") or {}
    rev = (git.get("commit") or "?")[:7] + (" with uncommitted changes" if git.get("dirty")
                                            else "")
    cpu = ((meta.get("machine") or {}).get("cpu") or {}).get("model", "")
    cmd = meta.get("command")
    if cmd:  # a machine's own directories stay out of the docs
        cmd = " ".join("DIR" if tok.startswith("/") else tok for tok in str(cmd).split())
    return (f"*Generated by `python -m baselines.benchmark.fdi_plants --docs docs` from the run "
            f"of {str(meta.get('date', '?'))[:10]} (commit {rev}{', ' + cpu if cpu else ''}"
            f"{f'; `{cmd}`' if cmd else ''}).*")


def publish(doc: dict[str, Any], docs: Path) -> list[Path]:
    """Write the block (:func:`stamp`, :func:`intro`, :func:`markdown_table`) into every file
    of :data:`DOCS_FILES` in ``docs``; returns the files changed.

    :raises ValueError: a --quick run (the docs publish the full held-out runs)."""
    if doc.get("quick"):
        raise ValueError("a --quick run: the docs publish the full held-out runs")
    body = f"{stamp(doc)}\n\n{intro(doc)}\n\n{markdown_table(doc).rstrip()}"
    return [docs / name for name in DOCS_FILES
            if write_blocks(docs / name, {TAG: body}, SOURCE)]


def write(doc: dict[str, Any], out: Path) -> None:
    """``fdi_plants.json`` and ``fdi_plants.md`` into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "fdi_plants.json").write_text(json.dumps(doc, indent=1, default=float))
    (out / "fdi_plants.md").write_text(markdown(doc))


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring)."""
    ap = argparse.ArgumentParser(description="The FDI benchmark at every plant fidelity "
                                 "level: own calibration and the ideal one transferred.")
    ap.add_argument("--levels", nargs="+", default=list(LEVEL_NAMES), choices=LEVEL_NAMES)
    ap.add_argument("--design", default="eq42", choices=names())
    ap.add_argument("--out", type=Path, default=Path("results/fdi"))
    ap.add_argument("--quick", action="store_true", help="the FDI benchmark's quick subsets, "
                    "the smallest calibration, no fresh draws")
    ap.add_argument("--docs", type=Path, default=None, metavar="DIR",
                    help="write the table into DIR/fdi-calibration.md and DIR/fidelity.md "
                    "(their generated fdi-plants blocks; refused for --quick)")
    ap.add_argument("--from", dest="source", type=Path, default=None, metavar="RUN",
                    help="measure nothing: take RUN/fdi_plants.json (this command's --out, or "
                    "a benchmark run's folder) for --docs")
    args = ap.parse_args(argv)
    if args.docs is not None and args.quick:
        ap.error("--docs publishes the full held-out runs: drop --quick")
    if args.source is not None:
        path = args.source / "fdi_plants.json"
        if not path.is_file():
            ap.error(f"{args.source}: no fdi_plants.json")
        doc = json.loads(path.read_text())
    else:
        doc = measure(args.levels, args.design, args.quick, progress=True)
        write(doc, args.out)
    print(markdown(doc))
    if args.docs is not None:
        try:
            changed = publish(doc, args.docs)
        except ValueError as err:
            ap.error(f"{args.source or args.out}: {err}")
        print("rewrote " + (", ".join(map(str, changed)) or "nothing (already current)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["DOCS_FILES", "SOURCE", "TAG", "clean_runs", "intro", "main", "markdown",
           "markdown_table", "measure", "publish", "stamp", "table_rows", "write"]
