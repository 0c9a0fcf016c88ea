"""The chatter rule's train-side margin, measured: how far the rule's statistic moves between
two independent draws of a split's fault-free cells, for gains that sit on the rule.

    python -m baselines.tuning_margin [--draws N] [--controller NAME ...] [--out DIR] [--quick]

Why a margin (docs/controllers.md §Fair tuning, measured): every tuned law the chatter rule
binds ends on its boundary on train (statistic 0.999-1.000 of its budget), and a point on a
boundary fails another draw of the same episodes about as often as it passes it: two laws'
stored gains exceeded the budget on the test split's 54 fault-free episodes (1.01, 1.00)
though they held on train and validation.  The statistic is the 90 % quantile of a
bimodal set (the noise-free episodes ripple ~0.3 % of the budget, the noisy ones 60-100 %)
and lands among the few noisiest episodes, so it carries a sampling spread of its own.

The measurement reads neither split: it draws the train split's 27 fault-free cells and the
test split's 54 afresh (:func:`baselines.benchmark.suite.fresh_draw`, seeds from
:data:`SEED0`), ``draws`` times each, evaluates each law's stored gains on them, and forms
the ratio R = statistic on a test-like draw ÷ statistic on an independent train-like draw.
A gain set whose train statistic is at most 1 − m then holds on a test-like draw with
probability P(R ≤ 1 / (1 − m)): the margin m = 1 − 1 / q, q the ``level`` quantile of R
pooled over the laws.  The same ratio for the former rule (the 9 fault-free episodes of the
33-episode training subset) is reported beside it.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from baselines import admissibility as A
from baselines.benchmark.suite import fresh_draw
from baselines.tuning_eval import FAULT_FREE, evaluate_gains
from controllers import registry
from controllers.params import TuningParams

SEED0 = 9_000_000
"""chosen: fresh draws use seeds 9,000,000 + 10,000 d (+ 5,000 for the test-like draw) + the
cell index, disjoint from every split's seeds (2-5 million) and baselines/suite.py's."""
CHATTER_BOUND = ("smc", "ismc", "ctc", "pidctc", "pid")
"""The laws whose tuned optimum the chatter rule binds on train (docs/controllers.md)."""
LEVEL = 0.95
"""chosen: a point on the margin holds on a fresh test-like draw with 95 % probability."""


def _statistic(m: A.EpisodeMetrics, tp: TuningParams) -> float:
    return float(A.judge(m, tp)["chatter"]["statistic"])


def measure(names: Sequence[str] = CHATTER_BOUND, draws: int = 10,
            tp: TuningParams | None = None, progress: bool = True) -> dict[str, Any]:
    """Per law (its stored gains): the chatter statistic on ``draws`` fresh train-like (27),
    former-subset (9 of those) and test-like (54) draws, and the ratios R of every
    test-like draw to every other train-like draw; pooled, the margin."""
    tp = tp or TuningParams()
    if draws < 2:
        raise ValueError(f"draws must be >= 2 (ratios of independent draws), got {draws}")
    laws: dict[str, Any] = {}
    bar = tqdm(total=len(names) * draws, desc="chatter margin", disable=not progress)
    sets = [(fresh_draw("train", SEED0 + 10_000 * d, FAULT_FREE),
             fresh_draw("test", SEED0 + 10_000 * d + 5_000, FAULT_FREE)) for d in range(draws)]
    for name in names:
        gains = registry.spec(name).stored()
        s27, s9, s54 = [], [], []
        for train, test in sets:
            both = evaluate_gains(name, [gains], list(train) + list(test), tp)[0]
            mt, ms = _take(both, slice(0, len(train))), _take(both, slice(len(train), None))
            sub = [i for i, e in enumerate(train) if e.family == "fault-free" or e.level == 4]
            s27.append(_statistic(mt, tp))
            s9.append(_statistic(_take(mt, sub), tp))
            s54.append(_statistic(ms, tp))
            bar.update()
        laws[name] = {"gains": gains, "train27": s27, "subset9": s9, "test54": s54,
                      "ratio27": _ratios(s54, s27), "ratio9": _ratios(s54, s9)}
    bar.close()
    pooled = {k: np.concatenate([laws[n][k] for n in names]) for k in ("ratio27", "ratio9")}
    q = {k: float(np.quantile(v, LEVEL)) for k, v in pooled.items()}
    return {"draws": draws, "level": LEVEL, "seed0": SEED0, "laws": laws,
            "quantile": q, "margin": margin_of(pooled["ratio27"]),
            "margin_former_subset": margin_of(pooled["ratio9"]),
            "exceed_at_zero_margin": {k: float(np.mean(v > 1.0)) for k, v in pooled.items()}}


def margin_of(ratios: Sequence[float], level: float = LEVEL) -> float:
    """The margin m with P(R <= 1 / (1 - m)) = ``level`` for the ratios R of a statistic on
    a test-like draw to an independent train-like one: a point whose train statistic is
    1 - m of the bound is within it on a test-like draw with probability ``level``."""
    return 1.0 - 1.0 / float(np.quantile(np.asarray(ratios, float), level))


def _take(m: A.EpisodeMetrics, idx: slice | list[int]) -> A.EpisodeMetrics:
    """The metrics of a subset of the episodes."""
    sel = np.arange(len(m.scenario))[idx]
    return A.EpisodeMetrics(tuple(m.scenario[i] for i in sel), m.itae_star[sel], m.lost[sel],
                            m.saturation_share[sel], m.chatter[sel], m.chatter_budget[sel])


def _ratios(num: Sequence[float], den: Sequence[float]) -> list[float]:
    """num[b] / den[a] for every a != b (independent draws)."""
    return [num[b] / den[a] for a in range(len(den)) for b in range(len(num)) if a != b]


def table(res: dict[str, Any]) -> str:
    """The measurement as Markdown."""
    lines = ["| law | train-like statistic (27) | former subset (9) | test-like (54) | "
             f"R {res['level']:.0%} quantile (27 / 9) |", "|---|---|---|---|---|"]
    for name, r in res["laws"].items():
        def span(v: Sequence[float]) -> str:
            return f"{min(v):.3f}-{max(v):.3f}"
        lines.append(f"| {name} | {span(r['train27'])} | {span(r['subset9'])} | "
                     f"{span(r['test54'])} | {np.quantile(r['ratio27'], res['level']):.4f} / "
                     f"{np.quantile(r['ratio9'], res['level']):.4f} |")
    ex = res["exceed_at_zero_margin"]
    lines += ["", f"Pooled over the laws, {res['draws']} draws: R's {res['level']:.0%} "
              f"quantile {res['quantile']['ratio27']:.4f} on the 27 fault-free train cells "
              f"(margin {res['margin']:.2%}), {res['quantile']['ratio9']:.4f} on the former "
              f"9 (margin {res['margin_former_subset']:.2%}); a point on the boundary "
              f"(margin 0) fails the test-like draw in {ex['ratio27']:.0%} (27) / "
              f"{ex['ratio9']:.0%} (9) of the pairs."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.tuning_margin``: measure and print the margin."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--controller", dest="controllers", nargs="*", default=list(CHATTER_BOUND))
    ap.add_argument("--out", type=Path, default=Path("results/tuning_margin"))
    ap.add_argument("--quick", action="store_true",
                    help="CI: 2 draws of CTC only (the path runs; the number is not the margin)")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.draws, args.controllers = 2, ["ctc"]
    if args.draws < 2:
        ap.error(f"--draws must be >= 2, got {args.draws}")
    unknown = set(args.controllers) - set(registry.names())
    if unknown:
        ap.error(f"unknown controllers {sorted(unknown)}; known: {', '.join(registry.names())}")
    res = measure(args.controllers, args.draws, progress=not args.no_progress)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "margin.json").write_text(json.dumps(res, indent=1, default=float))
    print(table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
