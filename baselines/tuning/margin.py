"""The rules' train-side margins, measured: how far a rule's statistic moves between two
independent draws of a split's fault-free cells (the chatter rule), and between two CPUs of
the kind (``--cpu``: every rule and figure of the shipped gains, the limit rule's margin and
:data:`baselines.engine.portability.TOLERANCE`).

    python -m baselines.tuning.margin [--draws N] [--controller NAME ...] [--out DIR] [--quick]
    python -m baselines.tuning.margin --cpu [--controller NAME ...] [--out DIR] [--quick]

Why a margin (docs/controllers.md §Fair tuning, measured): every tuned law the chatter rule
binds ends on its boundary on train (statistic 0.999-1.000 of its budget), and a point on a
boundary fails another draw of the same episodes about as often as it passes it: two laws'
stored gains exceeded the budget on the test split's 54 fault-free episodes (1.01, 1.00)
though they held on train and validation.  The statistic is the 90 % quantile of a
bimodal set (the noise-free episodes ripple ~0.3 % of the budget, the noisy ones 60-100 %)
and lands among the few noisiest episodes, so it carries a sampling spread of its own.

The measurement reads neither split: it draws the train split's 27 fault-free cells and the
test split's 54 afresh (:func:`baselines.suites.benchmark.fresh_draw`, seeds from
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
import os
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from baselines.engine import admissibility as A
from baselines.engine import portability as P
from baselines.suites.benchmark import fresh_draw
from baselines.tuning.evaluation import (
    FAULT_FREE,
    evaluate_gains,
    file_episodes,
    procedure_params,
    split_episodes,
    summary,
)
from controllers import gains as G
from controllers import registry
from controllers.params import TuningParams

SEED0 = 9_000_000
"""chosen: fresh draws use seeds 9,000,000 + 10,000 d (+ 5,000 for the test-like draw) + the
cell index, disjoint from every split's seeds (2-5 million) and baselines/suites/heldout.py's."""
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


def shipped_figures(names: Sequence[str] | None = None, quick: bool = False
                    ) -> dict[str, Any]:
    """The shipped gains files' figures as this process computes them: per law, on its train
    episodes (with the chatter-only ones, the train margins) and on the validation split,
    every episode's ITAE* and the summary (objective, medians, rules).  ``quick``: the
    first 6 train episodes and no validation (CI: the path runs)."""
    out: dict[str, Any] = {}
    for path in sorted(G.GAINS_DIR.glob("*.json")):
        doc = G.read_gains_file(path)
        name, tp = doc["controller"], procedure_params(doc)
        if names and name not in names:
            continue
        train, chat = file_episodes(doc)
        splits = {"train": (train[:6], []) if quick else (train, chat)}
        if not quick:
            splits["validation"] = (split_episodes("validation"), [])
        out[name] = {}
        for split, (eps, only) in splits.items():
            m = evaluate_gains(name, [doc["gains"]], eps, tp, chatter_only=only)[0]
            out[name][split] = {"itae_star": m.scored_only(m.itae_star).tolist(),
                                "summary": summary(m, tp, train=split == "train")}
    return out


FIGURES = {
    "aggregate_itae_star": lambda s: {k: s.get(f"{k}_ITAE") for k in ("gmean", "median", "mean")},
    "limit_statistic": lambda s: {"q": s["rules"]["limit"]["statistic"]},
    "chatter_statistic": lambda s: {"q": s["rules"]["chatter"]["statistic"]},
}
"""The figures whose cross-CPU spread is measured, by :data:`P.TOLERANCE` key (besides
``episode_itae_star``, every episode's ITAE*), each as named scalars of a summary."""


def recorded_figures(names: Sequence[str] = ()) -> dict[str, Any]:
    """The figures the shipped gains files recorded on the machine that tuned them (train
    objective and median, validation median, the rules on both): a CPU of the kind other
    than this one, in :func:`shipped_figures`' shape (no per-episode values)."""
    out: dict[str, Any] = {}
    for path in sorted(G.GAINS_DIR.glob("*.json")):
        doc = G.read_gains_file(path)
        if names and doc["controller"] not in names:
            continue
        ok = all(r["ok"] for r in doc["rules"]["train"].values())
        train = {"median_ITAE": doc["objective"]["median_ITAE_train"],
                 "gmean_ITAE": doc["objective"]["train"] if ok else None,
                 "rules": doc["rules"]["train"]}
        val = {"median_ITAE": doc["validation"]["median_ITAE"], "rules": doc["rules"]["validation"]}
        out[doc["controller"]] = {"train": {"summary": train}, "validation": {"summary": val}}
    return out


def _figures_under(env: dict[str, str], names: Sequence[str], quick: bool) -> dict[str, Any]:
    """:func:`shipped_figures` in a subprocess under ``env``."""
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "figures.json"
        code = ("import json, sys; from baselines.tuning.margin import shipped_figures; "
                "json.dump(shipped_figures(sys.argv[2:] or None, sys.argv[1] == 'q'), "
                f"open({str(out)!r}, 'w'))")
        subprocess.run([sys.executable, "-c", code, "q" if quick else "f", *names],
                       env=env, check=True)
        return json.loads(out.read_text())


def spread(values: Sequence[Sequence[float]]) -> float:
    """The largest max / min - 1 over the positions of same-length value lists (one list per
    run): 0 where every run gives 0, inf where some give 0 and others do not."""
    v = np.abs(np.asarray(values, float))
    hi, lo = v.max(axis=0), v.min(axis=0)
    if np.any((lo == 0.0) & (hi > 0.0)):
        return float("inf")
    nz = hi > 0.0
    return float(np.max(hi[nz] / lo[nz] - 1.0, initial=0.0))


def spreads(native: dict[str, Any], runs: dict[str, Any], recorded: dict[str, Any]
            ) -> dict[str, dict[str, float]]:
    """Per law and figure, the spread over the native run, the variants and (for the figures
    a gains file holds) the recorded values."""
    out: dict[str, dict[str, float]] = {}
    for law, splits in native.items():
        d = out.setdefault(law, {})
        for split, r0 in splits.items():
            obs = [r[law][split] for r in runs.values()]
            d["episode_itae_star"] = max(d.get("episode_itae_star", 0.0), spread(
                [r0["itae_star"]] + [o["itae_star"] for o in obs]))
            rec = recorded.get(law, {}).get(split)
            for key, f in FIGURES.items():
                named = [f(o["summary"]) for o in [r0, *obs, *([rec] if rec else [])]]
                for name in named[0]:
                    vals = [[n[name]] for n in named if n.get(name) is not None]
                    d[key] = max(d.get(key, 0.0), spread(vals))
    return out


def measure_cpu(names: Sequence[str] = (), quick: bool = False, progress: bool = True
                ) -> dict[str, Any]:
    """The shipped gains' figures natively and under every :func:`P.variants` (each in a
    subprocess; numba-generic with a numba cache of its own), beside those the gains files
    recorded on the machine that tuned them; per figure the spread (:func:`spreads`), per
    law and overall.  The tolerance is :data:`P.SAFETY` × the overall spread; the limit
    rule's train margin m keeps a train statistic <= (1 - m) × bound within the bound on a
    CPU that moves it by that tolerance."""
    base = P.without_perturbation(os.environ)
    runs: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as cache:
        envs = {"native": base}
        for v, over in P.variants().items():
            if quick and "NUMBA_CPU_NAME" in over:
                continue  # CI: the path runs; a second compile of every kernel would not add
            envs[v] = {**base, **over}
            if "NUMBA_CPU_NAME" in over:
                envs[v]["NUMBA_CACHE_DIR"] = cache
        for v, env in tqdm(envs.items(), desc="cpu variants", disable=not progress):
            runs[v] = _figures_under(env, names, quick)
    native = runs.pop("native")
    # --quick evaluates 6 train episodes: the gains files' figures are of other episodes
    return summarise_cpu(native, runs, {} if quick else recorded_figures(names), quick)


def summarise_cpu(native: dict[str, Any], runs: dict[str, Any], recorded: dict[str, Any],
                  quick: bool = False) -> dict[str, Any]:
    """:func:`measure_cpu`'s result from its runs: spreads, tolerances, the limit margin and
    every (run, law, split) whose admissibility differs from the native run's."""
    dev = spreads(native, runs, recorded)

    def ok(summary: dict[str, Any]) -> bool:
        return all(r["ok"] for r in summary["rules"].values())

    flips = [{"variant": v, "law": law, "split": split}
             for v, res in [*runs.items(), ("recorded", recorded)]
             for law, splits in res.items() for split, r in splits.items()
             if split in native.get(law, {})
             and ok(r["summary"]) != ok(native[law][split]["summary"])]
    keys = ["episode_itae_star", *FIGURES]
    overall = {k: max(d[k] for d in dev.values()) for k in keys}
    tol = {k: P.SAFETY * overall[k] for k in keys}
    return {"variants": {v: P.variants().get(v, {}) for v in runs}, "safety": P.SAFETY,
            "quick": quick,
            "spread": dev, "overall": overall, "tolerance": tol,
            # train statistic <= (1 - m) bound holds on a CPU that moves it by (1 + tol)
            "limit_train_margin": 1.0 - 1.0 / (1.0 + tol["limit_statistic"]),
            "admissibility_flips": flips, "native": native, "runs": runs,
            "recorded": recorded}


def cpu_table(res: dict[str, Any]) -> str:
    """The cross-CPU measurement as Markdown."""
    keys = list(res["overall"])
    lines = ["| law | " + " | ".join(k.replace("_", " ") for k in keys) + " |",
             "|---|" + "---:|" * len(keys)]
    for law, d in res["spread"].items():
        lines.append(f"| {law} | " + " | ".join(f"{d[k]:.2e}" for k in keys) + " |")
    lines.append("| **largest** | " + " | ".join(f"**{res['overall'][k]:.2e}**" for k in keys)
                 + " |")
    tol = ", ".join(f"{k} {v:.3g}" for k, v in res["tolerance"].items())
    flips = res["admissibility_flips"]
    lines += ["", f"Spread (max / min - 1) over the native run, the variants "
              f"({', '.join(res['variants'])}) and the figures the gains files recorded on the "
              f"machine that tuned them, over the shipped gains' train and validation "
              f"episodes (per-episode ITAE*: native and variants). "
              f"Tolerance = {res['safety']:g} × the largest: {tol}; limit rule's train margin "
              f"{res['limit_train_margin']:.3g}. Admissibility flipped in "
              f"{len(flips)} (run, law, split) case(s) against the native run"
              + (": " + "; ".join(f"{f['law']} {f['split']} ({f['variant']})"
                                  for f in flips) if flips else "") + "."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.tuning.margin``: measure and print the margin."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--draws", type=int, default=10)
    ap.add_argument("--controller", dest="controllers", nargs="*", default=list(CHATTER_BOUND))
    ap.add_argument("--out", type=Path, default=Path("results/tuning_margin"))
    ap.add_argument("--quick", action="store_true",
                    help="CI: 2 draws of CTC only (the path runs; the number is not the margin)")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--cpu", action="store_true",
                    help="the cross-CPU spread of the shipped gains' figures under perturbed "
                         "math libraries (baselines.engine.portability) instead of the "
                         "chatter margin")
    ap.add_argument("--docs", type=Path, default=None,
                    help="with --cpu: rewrite this Markdown file's generated cpu-spread block")
    args = ap.parse_args(argv)
    if args.docs is not None and (not args.cpu or not args.docs.is_file()):
        ap.error("--docs goes with --cpu and names an existing Markdown file")
    if args.cpu:
        return _main_cpu(ap, args)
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


def _main_cpu(ap: argparse.ArgumentParser, args: argparse.Namespace) -> int:
    """``--cpu``: measure, write cpu_spread.json and print the table."""
    shipped = sorted(p.stem for p in G.GAINS_DIR.glob("*.json"))
    names = [] if args.controllers == list(CHATTER_BOUND) else args.controllers
    if args.quick:
        names = ["ctc"]
    unknown = set(names) - set(shipped)
    if unknown:
        ap.error(f"no shipped gains file for {sorted(unknown)}; shipped: {', '.join(shipped)}")
    res = measure_cpu(names, quick=args.quick, progress=not args.no_progress)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "cpu_spread.json").write_text(json.dumps(res, indent=1, default=float))
    print(cpu_table(res))
    if args.docs is not None:
        from baselines.engine.docblocks import replace_block

        args.docs.write_text(replace_block(args.docs.read_text(), "cpu-spread", cpu_table(res),
                                           "baselines.tuning.margin --cpu"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
