"""Fair tuning of every controller by one procedure: the same optimiser, the same budget of
evaluations, the same training episodes and the same admissibility rule.

    python -m baselines.tuning [--quick] [--out results/tuning] [--docs docs/controllers.md]

Procedure (:class:`controllers.params.TuningParams`; docs/controllers.md §Fair tuning):

1. **Free gains.**  Each controller's free gains and their search box are its registry
   ``tuning`` (:mod:`controllers.registry`): ANFITSM-TDE's normaliser ϑ of Eq. 33 (Table II's
   8e5 pins ρ to its cap: the equilibrium of Eq. 33 is ρ = √(ϑ|S|)) and adaptation gain γ,
   with ``rho_max`` a safety bound far above the operating range (reported: the fraction
   of time it binds); Jin's constant ρ; SMC's and integral SMC's λ, k, Φ_b; CTC's ω_n;
   PID-CTC's ω_n and integral pole ω_i; the PID's K_p, K_d, K_i.  Hsia's TDC has none
   (Table II fixes every gain of Eq. 35 with ρ = 0): it is evaluated, not tuned.
2. **Training episodes** (:func:`train_episodes`): a fixed subset of the benchmark suite's
   *train* split, recoverable track, on all three paths — per path the fault-free
   episode, the top uncertainty and noise levels, and for each recoverable fault kind
   (bias, loss of effectiveness, drift, intermittent) its level-2 episode and its highest
   recoverable level.  The validation split checks the result; the test split is never
   read here.
3. **Admissible** (:func:`admissible`): on every training episode the robot is never lost
   and no actuator sits at the torque limit for more than ``limit_fraction`` of the
   episode; on every fault-free one the mean step-to-step torque change of every actuator
   stays within ``chatter_budget`` scaled by the episode's rate noise
   (:func:`chatter_budget`: under a fault the torque *must* move).
4. **Objective**: the median ITAE (Eq. 45) over the training episodes if admissible, else
   ``PENALTY`` + the violation (so the optimiser still descends towards admissibility).
   The median, not the mean: the training ITAEs span two decades (fault-free to top
   fault levels) and a mean would tune every controller to its two or three hardest
   episodes.
5. **Optimiser**: ``scipy.optimize.differential_evolution`` in log-gain space over the box,
   population ``population`` from a seeded Latin hypercube, ``generations`` generations,
   no early stop (tol = atol = 0) and no polishing: exactly population × (generations + 1)
   evaluations for every tuned controller.  The best point is rounded to 3 significant
   digits (the stored gains), re-evaluated on train and validation, and flagged
   ``on_bound`` where it lies within 1 % of the log-width of its box's edge.

The chosen gains are stored by hand in :mod:`controllers.params` ("tuned: python -m
baselines.tuning ..."); this command reports whether params.py holds them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from baselines.benchmark.suite import PATHS, SuiteEpisode, load_suite
from baselines.engine import evaluate as engine_evaluate
from baselines.engine import resolve_policy
from baselines.runner import run_suite
from controllers import registry
from controllers.params import (
    CTCParams,
    FDIParams,
    ISMCParams,
    JinParams,
    PIDCTCParams,
    PIDParams,
    SMCParams,
    TDEControlParams,
    TuningParams,
)
from controllers.registry import make_controller
from schonflies_env.robot.params import SimConfig, provenance_table
from schonflies_env.sim.scenario import Scenario, named_scenario

PENALTY = 10.0
"""chosen: objective offset of an inadmissible point; above any admissible median ITAE (an
episode never lost has |e|∞ <= 0.2 rad, so ITAE <= 4 · 0.2 · 3.5²/2 = 4.9)."""
BOUND_TOL = 0.01
"""chosen: a tuned gain within 1 % of its box's log-width of an edge is reported on_bound."""
KINDS = ("bias", "loss_of_effectiveness", "drift", "intermittent")
"""The recoverable fault kinds of the suite (stuck is always unrecoverable)."""


def tuning_scenario(tp: TuningParams | None = None) -> Scenario:
    """The fault-free paper plant with the tuning sensor noise (a quick reference check)."""
    tp = tp or TuningParams()
    return dataclasses.replace(named_scenario("paper_nofault"), name="tuning",
                               noise_theta=tp.noise_theta, noise_theta_dot=tp.noise_theta_dot,
                               seed=tp.seed)


def train_episodes(quick: bool = False, split: str = "train") -> list[SuiteEpisode]:
    """The training subset (step 2): per path the fault-free episode, the top uncertainty and
    noise levels, and per recoverable kind its level-2 and highest recoverable level
    (earliest onset of each).  ``quick``: per path only the fault-free episode and the
    level-2 bias (CI)."""
    suite = load_suite(check=False)
    out: list[SuiteEpisode] = []
    for path in PATHS:
        eps = suite.select(split=split, track="recoverable", path=path)

        def first(pred: Any, among: list[SuiteEpisode] = eps) -> list[SuiteEpisode]:
            hit = [e for e in among if pred(e)]
            return hit[:1]

        chosen = first(lambda e: e.family == "fault-free")
        if quick:
            chosen += first(lambda e: e.kind == "bias" and e.level == 2)
            out += chosen
            continue
        for fam in ("uncertainty", "noise"):
            top = max((e.level or 0 for e in eps if e.family == fam), default=0)
            chosen += first(lambda e, f=fam, t=top: e.family == f and e.level == t)
        for kind in KINDS:
            of = sorted((e for e in eps if e.family == "single" and e.kind == kind),
                        key=lambda e: (e.level or 0, e.onset or 0.0))
            chosen += first(lambda e: e.level == 2, of)
            if of:
                top = max(e.level or 0 for e in of)
                if top != 2:
                    chosen += first(lambda e, t=top: e.level == t, of)
        out += chosen
    return out


def evaluate(name: str, gain_sets: Sequence[dict[str, float]], episodes: Sequence[SuiteEpisode],
             tp: TuningParams, progress: bool = False) -> list[dict[str, Any]]:
    """Every gain set of controller ``name`` on every episode, through the evaluation
    engine (a compiled law in the compiled loop, a Python controller on the vector env).

    :returns: per gain set: median and mean ITAE* (the engine's: the environment's return),
        lost count, the worst episode's fraction of time at the torque limit and mean |Δτ|,
        ``admissible`` and the objective ``J``.
    """
    pols = [resolve_policy(make_controller(name, **g), name=f"{name}#{i}")
            for i, g in enumerate(gain_sets)]
    recs = engine_evaluate(episodes, pols, task=False, progress=progress)
    out = []
    for p, g in zip(pols, gain_sets, strict=True):
        rs = [r for r in recs if r.policy == p.name]
        itae = np.array([r.itae_star for r in rs])
        chat = np.array([r.chatter / r.chatter_budget for r in rs])
        rec = {"gains": dict(g), "median_ITAE": float(np.median(itae)),
               "mean_ITAE": float(np.mean(itae)), "n": len(rs),
               "n_lost": int(sum(r.lost for r in rs)),
               "max_limit_fraction": float(max(r.saturation_share for r in rs)),
               "max_mean_dtau": float(max(r.chatter for r in rs)),
               "max_chatter_ratio": float(np.nan_to_num(chat, nan=0.0).max())}
        rec["admissible"] = admissible(rec, tp)
        viol = (rec["n_lost"] / rec["n"] + max(0.0, rec["max_limit_fraction"]
                                               / tp.limit_fraction - 1.0)
                + max(0.0, rec["max_chatter_ratio"] - 1.0))
        rec["J"] = rec["median_ITAE"] if rec["admissible"] else \
            PENALTY + min(viol, 100.0) + min(rec["median_ITAE"], 100.0)
        out.append(rec)
    return out


def admissible(rec: dict[str, Any], tp: TuningParams) -> bool:
    """Step 3: never lost, at the limit at most ``limit_fraction`` of any episode, mean
    |Δτ| within the (noise-scaled) chattering budget on every fault-free episode."""
    return (rec["n_lost"] == 0 and rec["max_limit_fraction"] <= tp.limit_fraction
            and rec["max_chatter_ratio"] <= 1.0)


def round_sig(x: float, digits: int = 3) -> float:
    """``x`` to ``digits`` significant digits (the stored gains)."""
    if x == 0 or not math.isfinite(x):
        return x
    return float(f"{x:.{digits - 1}e}")


def tune_one(name: str, episodes: Sequence[SuiteEpisode], tp: TuningParams,
             population: int, generations: int, executor: Any = None) -> dict[str, Any]:
    """Step 5 for one controller: differential evolution in log-gain space, a fixed budget.

    :param executor: evaluate the population through it (scipy's ``workers=``: one
        member per task, :mod:`baselines.engine.de_map`) instead of in one vectorised
        batch here; the same result either way (tests/baselines/test_executors.py).
    """
    box = registry.spec(name).box()
    keys = list(box)
    if not keys:  # nothing free (Hsia's TDC): one evaluation of the fixed gains
        rec = evaluate(name, [{}], episodes, tp)[0]
        return {"controller": name, "gains": {}, "evaluations": 1, "train": rec,
                "message": "no free gain (Table II fixes every gain)", "history": [],
                "on_bound": [], "box": {}}
    lo = np.log([box[k][0] for k in keys])
    hi = np.log([box[k][1] for k in keys])
    init = qmc.LatinHypercube(d=len(keys), seed=tp.seed).random(population)
    init = lo + init * (hi - lo)
    history: list[float] = []
    evals: list[dict[str, Any]] = []

    def objective(x: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(x.T) if x.ndim == 2 else x[None, :]
        sets = [{k: float(np.exp(v)) for k, v in zip(keys, p, strict=True)} for p in pts]
        recs = evaluate(name, sets, episodes, tp)
        evals.extend(recs)
        best = min(r["J"] for r in evals)
        history.append(best)
        return np.array([r["J"] for r in recs])

    func: Any = objective
    run: dict[str, Any] = {"vectorized": True}
    if executor is not None:
        from baselines.engine.de_map import PointObjective, RecordingMap

        func = PointObjective(evaluate, name, keys, episodes, tp)
        run = {"workers": RecordingMap(executor, desc=f"tuning {name}")}
    res = differential_evolution(
        func, list(zip(lo, hi, strict=True)), init=init, maxiter=generations,
        popsize=population, tol=0.0, atol=0.0, polish=False, seed=tp.seed,
        updating="deferred", mutation=(0.5, 1.0), recombination=0.7, **run)
    if executor is not None:  # the map kept every member's point and J, in scipy's order
        rm = run["workers"]
        evals = [{"gains": func.gains(x), "J": j} for x, j in zip(rm.points, rm.values,
                                                                   strict=True)]
        history = rm.best_after_call
    best = min(evals, key=lambda r: r["J"])
    gains = {k: round_sig(v) for k, v in best["gains"].items()}
    rec = evaluate(name, [gains], episodes, tp)[0]
    on_bound = edge_gains(gains, box)
    return {"controller": name, "gains": gains, "evaluations": len(evals),
            "train": rec, "message": str(res.message), "nit": int(res.nit),
            "history": history, "on_bound": on_bound, "box": box,
            "best_unrounded": best["gains"]}


def edge_gains(gains: dict[str, float], box: dict[str, tuple[float, float]]) -> list[str]:
    """The gains within ``BOUND_TOL`` of the log-width of their box's edge (or outside)."""
    out = []
    for k, (lo, hi) in box.items():
        x, a, b = math.log(gains[k]), math.log(lo), math.log(hi)
        if x <= a + BOUND_TOL * (b - a) or x >= b - BOUND_TOL * (b - a):
            out.append(k)
    return out


def rho_report(gains: dict[str, float]) -> dict[str, Any]:
    """ANFITSM-TDE's ρ (Eq. 33) on the paper scenario (Eq. 44): fraction of time at
    ``rho_max`` (samples × actuators) and min/median/max before and after the fault onset."""
    ctrl = make_controller("anfitsm", **gains)
    sc = named_scenario("paper")
    res = run_suite({"anfitsm": ctrl}, [sc], logs=("ctrl_state",), progress=False)
    rho = res.logs["ctrl_state"]["anfitsm"][:, 0, 8:12]
    L = SimConfig().sample_time
    t = np.arange(rho.shape[0]) * L
    ok = np.isfinite(rho).all(axis=1)
    rho, t = rho[ok], t[ok]
    cap = ctrl.params.rho_max
    onset = min(f.onset for f in sc.faults)

    def rng(x: np.ndarray) -> dict[str, float]:
        return {"min": float(x.min()), "median": float(np.median(x)), "max": float(x.max())}

    return {"rho_max": cap, "at_cap_fraction": float(np.mean(rho >= cap * (1 - 1e-12))),
            "before_fault": rng(rho[t < onset]), "after_fault": rng(rho[t >= onset]),
            "ITAE": float(res.itae[0, 0]),
            "lost_at": None if np.isnan(res.loss_time[0, 0]) else float(res.loss_time[0, 0])}


def tune_all(names: Sequence[str], quick: bool = False, tp: TuningParams | None = None,
             log: Any = print) -> dict[str, Any]:
    """The whole procedure for ``names``: tune on train, validate the chosen gains."""
    tp = tp or TuningParams()
    pop = tp.quick_population if quick else tp.population
    gens = tp.quick_generations if quick else tp.generations
    train = train_episodes(quick)
    val = train_episodes(quick, split="validation") if quick else \
        load_suite(check=False).select(split="validation", track="recoverable")
    out: dict[str, Any] = {"procedure": dataclasses.asdict(tp), "quick": quick,
                           "population": pop, "generations": gens,
                           "train_episodes": [e.id for e in train],
                           "validation_episodes": len(val), "controllers": {}}
    for name in names:
        t0 = time.perf_counter()
        r = tune_one(name, train, tp, pop, gens)
        r["validation"] = evaluate(name, [r["gains"]], val, tp)[0]
        r["seconds"] = time.perf_counter() - t0
        out["controllers"][name] = r
        ok = "admissible" if r["train"]["admissible"] else "NOT admissible"
        log(f"  {name:8s} {r['gains']}  evals {r['evaluations']}  train median ITAE "
            f"{r['train']['median_ITAE']:.4g} ({ok})"
            f"  validation {r['validation']['median_ITAE']:.4g} "
            f"(lost {r['validation']['n_lost']}/{r['validation']['n']})"
            f"{'  ON BOUND ' + str(r['on_bound']) if r['on_bound'] else ''}  "
            f"{r['seconds']:.0f} s")
    if "anfitsm" in out["controllers"]:
        out["rho"] = rho_report(out["controllers"]["anfitsm"]["gains"])
    return out


def _fmt(x: float | None) -> str:
    if x is None:
        return "–"
    return f"{x:.4g}"


def report_markdown(rep: dict[str, Any]) -> str:
    """The tuning table, the convergence and ANFITSM-TDE's ρ figures."""
    tp = rep["procedure"]
    lines = [
        f"Differential evolution in log-gain space, population {rep['population']}, "
        f"{rep['generations']} generations, no early stop, no polish: the same number of "
        f"evaluations for every tuned controller; {len(rep['train_episodes'])} train "
        f"episodes, {rep['validation_episodes']} validation episodes (recoverable track). "
        f"Admissible: never lost, at the torque limit ≤ {tp['limit_fraction']:.0%} of any "
        f"episode, mean |Δτ| ≤ {tp['chatter_budget']:g} N m × max(1, σ_θ̇ / "
        f"{tp['noise_theta_dot']:g} rad/s) on every fault-free episode. ITAE is "
        "ITAE* (a lost run charged at the error bound to the end).",
        "",
        "| controller | tuned gains | evaluations | train median ITAE | admissible (train) "
        "| validation median ITAE | validation mean ITAE | validation lost | on box edge "
        "| convergence (best J after each generation) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, r in rep["controllers"].items():
        g = ", ".join(f"{k}={v:.3g}" for k, v in r["gains"].items()) or "none (Table II)"
        tr, va = r["train"], r["validation"]
        hist = " → ".join(f"{h:.3g}" for h in r["history"][::max(1, len(r["history"]) // 4)])
        if r["history"]:
            hist += f" → {r['history'][-1]:.3g}"
        lines.append(
            f"| {registry.label(name)} | {g} | {r['evaluations']} | {_fmt(tr['median_ITAE'])} "
            f"| {'yes' if tr['admissible'] else 'NO'} | {_fmt(va['median_ITAE'])} "
            f"| {_fmt(va['mean_ITAE'])} | {va['n_lost']}/{va['n']} "
            f"| {', '.join(r['on_bound']) or 'interior'} | {hist or r['message']} |")
    if "rho" in rep:
        rho = rep["rho"]
        b, a = rho["before_fault"], rho["after_fault"]
        lines += ["", f"ANFITSM-TDE's ρ (Eq. 33) on the paper scenario (Eq. 44, onset 1.5 s), "
                  f"rho_max = {rho['rho_max']:g} 1/s (safety bound): at the cap "
                  f"{rho['at_cap_fraction']:.2%} of the time (samples × actuators); before "
                  f"the fault min/median/max {b['min']:.3g}/{b['median']:.3g}/{b['max']:.3g} "
                  f"1/s, after {a['min']:.3g}/{a['median']:.3g}/{a['max']:.3g} 1/s; "
                  f"paper-scenario ITAE {rho['ITAE']:.4g}."]
    return "\n".join(lines)


def parameter_table() -> str:
    """Every controller/FDI/tuning parameter with its provenance (from params.py)."""
    return provenance_table(TDEControlParams(), JinParams(), SMCParams(), CTCParams(),
                            ISMCParams(), PIDCTCParams(), PIDParams(), FDIParams(),
                            TuningParams())


def _replace_block(text: str, tag: str, body: str) -> str:
    begin, end = f"<!-- BEGIN {tag} (baselines.tuning) -->", f"<!-- END {tag} -->"
    block = f"{begin}\n{body}\n{end}"
    if begin in text and end in text:
        pre, rest = text.split(begin, 1)
        return pre + block + rest.split(end, 1)[1]
    return text + ("\n" if text else "") + block + "\n"


def write_docs(path: Path, table: str) -> None:
    """Replace the generated blocks (parameters, tuning report) of docs/controllers.md."""
    text = path.read_text() if path.exists() else ""
    text = _replace_block(text, "parameters", parameter_table())
    path.write_text(_replace_block(text, "sensitivity", table))


def stored_matches(name: str, gains: dict[str, float]) -> bool:
    """Whether params.py holds ``gains`` for ``name`` (to 3 significant digits)."""
    stored = registry.spec(name).stored()
    return set(stored) == set(gains) and all(
        math.isclose(stored[k], v, rel_tol=5e-3) for k, v in gains.items())


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.tuning``: run the procedure, write the report, compare with
    params.py."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/tuning"))
    ap.add_argument("--docs", type=Path, default=None,
                    help="write the tuning report into this Markdown file's generated block")
    ap.add_argument("--controllers", nargs="*", default=list(registry.names()))
    ap.add_argument("--quick", action="store_true",
                    help="CI: 6 episodes, a population of 5 over 1 generation")
    args = ap.parse_args(argv)
    unknown = set(args.controllers) - set(registry.names())
    if unknown:
        ap.error(f"unknown controllers {sorted(unknown)}")
    t0 = time.perf_counter()
    rep = tune_all(args.controllers, quick=args.quick)
    rep["seconds"] = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tuning.json").write_text(json.dumps(rep, indent=1))
    table = report_markdown(rep)
    (args.out / "tuning.md").write_text(table + "\n")
    if args.docs is not None:
        write_docs(args.docs, table)
    print(f"tuning: {len(rep['controllers'])} controllers in {rep['seconds']:.0f} s")
    for name, r in rep["controllers"].items():
        state = "up to date" if stored_matches(name, r["gains"]) else \
            f"DIFFERS (holds {registry.spec(name).stored()})"
        print(f"  {name:8s} params.py: {state}")
    if "rho" in rep:
        print(f"  anfitsm rho at cap {rep['rho']['at_cap_fraction']:.2%} of the time")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
