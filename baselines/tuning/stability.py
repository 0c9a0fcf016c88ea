"""Verdict stability: the benchmark's headline verdicts under variants of its own choices.

    python -m baselines.tuning.stability [--quick] [--docs docs/benchmark.md] [--out DIR]

A *variant* is a set of gains files (one per law) that a re-tune under another choice of
the procedure wrote: the free-gain set (adaptation only, as stored before the loop gains
were free, vs the whole vector), the rule margins (0 vs the measured ones), the objective,
the budget.  Each lives in ``baselines/tuning/variants/<name>/`` with a ``variant.json``
(what was changed, the command, its CPU cost); the shipped gains (``controllers/gains``)
are the main variant.  Every law of every variant runs on the test split's recoverable
episodes (the held-out split, never read by the tuning) and each verdict "A against B" is
the median over the episodes of ITAE*(A) / ITAE*(B) with a percentile bootstrap 95 % CI
(:func:`baselines.stats.median_paired_ratio_ci`): "A" (CI upper < 1), "B" (CI lower > 1),
or "open".  A verdict whose call differs from the main variant's is marked as flipped.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.engine import evaluate, resolve_policy
from baselines.engine.executors import add_arguments, make_executor
from baselines.suites.benchmark import load_suite, scored_episodes
from controllers import gains as G
from controllers import registry

VARIANTS_DIR = Path(__file__).resolve().parent / "variants"
MAIN = "whole vector (shipped)"

VERDICTS: tuple[tuple[str, str], ...] = (
    ("anfitsm", "jin"), ("best TDE", "pid"), ("anfitsm", "smc"), ("anfitsm", "ctc"))
"""The headline verdicts, "A against B"; "best TDE" is the TDE law (ANFITSM-TDE, Jin,
Hsia) with the lowest median ITAE* in that variant."""
TDE_LAWS = ("anfitsm", "jin", "hsia")


@dataclass(frozen=True)
class Variant:
    """One set of gains: ``gains[law]`` for the laws it re-tuned (the others: shipped)."""

    name: str
    description: str
    gains: dict[str, dict[str, float]]
    cpu_s: float | None = None
    command: str = ""


def shipped() -> Variant:
    """The main variant: the registry's stored gains of every law."""
    return Variant(MAIN, "every law on its whole gain vector, the measured rule margins, "
                   "the geometric-mean objective, the procedure's budget",
                   {n: registry.spec(n).stored() for n in registry.names()})


def load_variants(directory: Path = VARIANTS_DIR) -> list[Variant]:
    """The shipped variant, then every ``directory/<name>/variant.json`` (sorted)."""
    out = [shipped()]
    for meta in sorted(directory.glob("*/variant.json")):
        m = json.loads(meta.read_text())
        # the gains files a re-tune wrote (--gains-dir), and whole vectors given inline
        # (a variant of gains that are no tuning's output, e.g. as stored at a commit)
        gains = {p.stem: dict(G.read_gains_file(p)["gains"])
                 for p in sorted(meta.parent.glob("*.json")) if p.name != "variant.json"}
        gains.update({k: dict(g) for k, g in m.get("gains", {}).items()})
        unknown = set(gains) - set(registry.names())
        if unknown:
            raise ValueError(f"{meta.parent}: gains of unknown laws {sorted(unknown)}")
        out.append(Variant(m["name"], m["description"], gains, m.get("cpu_s"),
                           m.get("command", "")))
    return out


def _laws() -> list[str]:
    return sorted({x for v in VERDICTS for x in v if x in registry.names()} | set(TDE_LAWS),
                  key=list(registry.names()).index)


def scores(variants: Sequence[Variant], quick: bool = False, executor: Any = None,
           progress: bool = True) -> dict[str, dict[str, np.ndarray]]:
    """ITAE* per variant and law on the test split's recoverable episodes (a law a variant
    does not re-tune is run once, at the shipped gains, and shared)."""
    eps = [e for e in scored_episodes(load_suite(check=False), quick)
           if e.track == "recoverable"]
    base = shipped().gains
    runs: dict[str, tuple[str, dict[str, float]]] = {}  # policy name -> (law, gains)
    for v in variants:
        for law in _laws():
            g = v.gains.get(law, base[law])
            key = f"{law} {json.dumps(g, sort_keys=True)}"
            runs.setdefault(key, (law, g))
    pols = [resolve_policy(registry.make_controller(law, **g), name=key)
            for key, (law, g) in runs.items()]
    recs = evaluate(eps, pols, executor=executor, task=False, progress=progress)
    by: dict[str, dict[str, float]] = {}
    for r in recs:
        by.setdefault(r.policy, {})[r.scenario] = r.itae_star
    ids = [e.id for e in eps]
    out: dict[str, dict[str, np.ndarray]] = {}
    for v in variants:
        out[v.name] = {}
        for law in _laws():
            key = f"{law} {json.dumps(v.gains.get(law, base[law]), sort_keys=True)}"
            out[v.name][law] = np.array([by[key][i] for i in ids])
    return out


def verdict_rows(itae: dict[str, dict[str, np.ndarray]], n_resamples: int = 9999
                 ) -> list[dict[str, Any]]:
    """Per verdict and variant: the paired ratio, its CI, the call, flipped or not."""
    rows = []
    for a, b in VERDICTS:
        main_call = None
        for vname, laws in itae.items():
            la = min(TDE_LAWS, key=lambda n: float(np.median(laws[n]))) if a == "best TDE" \
                else a
            iv = stats.median_paired_ratio_ci(laws[la], laws[b], n_resamples=n_resamples)
            call = la if iv.high is not None and iv.high < 1 else \
                b if iv.low is not None and iv.low > 1 else "open"
            main_call = call if main_call is None else main_call
            name_a = "best TDE law" if a == "best TDE" else registry.label(a)
            rows.append({"verdict": f"{name_a} vs {registry.label(b)}", "variant": vname,
                         "a": la, "b": b,
                         "ratio": iv.estimate, "low": iv.low, "high": iv.high,
                         "call": call, "flipped": call != main_call})
    return rows


def markdown(rows: Sequence[dict[str, Any]], variants: Sequence[Variant], n: int) -> str:
    """The verdict-stability table and the variants' costs."""
    lab = registry.label
    lines = [f"Median over the {n} recoverable test episodes of ITAE*(A) / ITAE*(B), "
             "episode by episode, [percentile bootstrap 95 % CI]; the call is A (CI below "
             "1), B (above 1) or open; **flipped**: another call than under the shipped "
             "gains.", "",
             "| verdict (A vs B) | variant | A | ratio [95 % CI] | call |",
             "|---|---|---|---:|---|"]
    for r in rows:
        call = "open" if r["call"] == "open" else lab(r["call"])
        f = stats.format_number
        lines.append(f"| {r['verdict']} | {r['variant']} | {lab(r['a'])} | {f(r['ratio'])} "
                     f"[{f(r['low'])}, {f(r['high'])}] "
                     f"| {call}{' **flipped**' if r['flipped'] else ''} |")
    lines += ["", "| variant | what changed | laws with its own gains | CPU cost | command |",
              "|---|---|---|---:|---|"]
    for v in variants:
        cost = "—" if v.cpu_s is None else f"{v.cpu_s / 3600:.2f} CPU-h"
        laws = "every law" if v.name == MAIN else ", ".join(lab(n) for n in v.gains)
        lines.append(f"| {v.name} | {v.description} | {laws} | {cost} | "
                     f"{('`' + v.command + '`') if v.command else '—'} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.tuning.stability``."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the test split's quick subset")
    ap.add_argument("--out", type=Path, default=Path("results/stability"))
    ap.add_argument("--docs", type=Path, default=None,
                    help="write the table into this Markdown file's generated block")
    ap.add_argument("--variants", type=Path, default=VARIANTS_DIR)
    ap.add_argument("--no-progress", action="store_true")
    add_arguments(ap)
    args = ap.parse_args(argv)
    if args.docs is not None and args.quick:
        ap.error("--docs publishes the full test split: drop --quick")
    try:
        variants = load_variants(args.variants)
    except (ValueError, OSError) as err:
        ap.error(str(err))
    with make_executor(args.executor, args.ray_address, args.workers) as ex:
        itae = scores(variants, args.quick, ex, not args.no_progress)
    n = len(next(iter(next(iter(itae.values())).values())))
    rows = verdict_rows(itae, 999 if args.quick else 9999)
    md = markdown(rows, variants, n)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "stability.json").write_text(json.dumps(rows, indent=1))
    (args.out / "stability.md").write_text(md + "\n")
    print(md)
    if args.docs is not None:
        from baselines.engine.docblocks import replace_block

        args.docs.write_text(replace_block(args.docs.read_text(), "verdict-stability", md,
                                           "baselines.tuning.stability"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
