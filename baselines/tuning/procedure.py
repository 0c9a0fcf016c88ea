"""Fair tuning of every controller by one procedure: the same optimiser, the same budget of
evaluations, the same training episodes and the same admissibility rules; a chosen point is
stored only if it holds on the validation split.

    python -m baselines.tuning [--controller NAME ...] [--quick] [--out results/tuning]
                               [--docs docs/controllers.md] [--scans] [--import MODULE]

Procedure (:class:`controllers.params.TuningParams`; docs/controllers.md §Fair tuning):

1. **Free gains.**  Each controller's tunable gains and their search box are its registry
   ``tuning`` (:class:`controllers.registry.ControllerSpec`, log or linear scale): every
   gain a control engineer would tune (the TDE family's M̃, μ, c1, c2 of Eqs. 29, 34 and its
   adaptation ϑ, γ or ρ; CTC's ω_n and ζ; ...).  A law with none is evaluated, not tuned.
2. **Training episodes** (:func:`train_episodes`): a fixed subset of the benchmark suite's
   *train* split, recoverable track, on all three paths.  The validation split (all its
   recoverable episodes) checks the result; the test split is never read here.
3. **Admissible** (:mod:`baselines.engine.admissibility`): a high quantile over the training
   episodes of the time at the torque limit, and of the chatter over its budget on every
   fault-free episode of the train split (the subset's 9 and the 18 others,
   :func:`baselines.tuning.evaluation.chatter_episodes`, read by this rule only), at most
   1 - ``chatter_train_margin`` on train (:mod:`baselines.tuning.margin`) and 1 on
   validation.
4. **Objective** (:data:`baselines.tuning.evaluation.OBJECTIVE`): the geometric mean of ITAE* over
   the training episodes if admissible, else ``PENALTY`` + the violation + the geometric mean
   (so the optimiser still descends).
5. **Optimiser** (:func:`run_de`, then :func:`polish`): differential evolution in (log-)gain
   space, population max(``population``, ``population_per_gain`` × gains) from a seeded
   Latin hypercube, ``generations`` generations, no early stop (the global stage:
   population × (generations + 1) evaluations), then a bounded Nelder-Mead search from its
   best point for at most max(``polish_evaluations``, ``polish_per_gain`` × gains)
   evaluations (the local stage: DE's end game is slow, a simplex on a smooth objective of
   a few gains is not), for ``len(seeds)`` seeds; the seeds must reach
   the same objective within ``converge_rtol`` (reported).  The best point over the seeds
   is rounded to 3 significant digits, re-evaluated on train and validation, and **stored
   only if it is admissible on validation** (else :class:`TuningRefused`, with the numbers),
   as a versioned gains file (:mod:`controllers.gains`) that :mod:`controllers.params` and
   the registry load.

Every episode evaluation goes through :func:`baselines.tuning.evaluation.evaluate_gains` (the
evaluation engine's seam).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import hashlib
import importlib
import itertools
import json
import math
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution, minimize
from scipy.stats import qmc

from baselines.engine.executors import add_arguments, make_executor
from baselines.suites.benchmark import SUITE_FILE, SUITE_VERSION, SuiteEpisode, load_suite
from baselines.tuning.evaluation import (  # noqa: F401  (the seam, re-exported)
    BOUND_TOL,
    KINDS,
    OBJECTIVE,
    PENALTY,
    chatter_episodes,
    edge_gains,
    evaluate,
    evaluate_gains,
    split_episodes,
    summary,
    train_episodes,
)
from controllers import gains as G
from controllers import registry
from controllers.params import TuningParams
from schonflies_env.sim.scenario import Scenario, named_scenario


class TuningRefused(RuntimeError):
    """The chosen point fails a rule on the validation split: nothing is stored."""


def tuning_scenario(tp: TuningParams | None = None) -> Scenario:
    """The fault-free paper plant with the tuning sensor noise (a quick reference check)."""
    tp = tp or TuningParams()
    return dataclasses.replace(named_scenario("paper_nofault"), name="tuning",
                               noise_theta=tp.noise_theta, noise_theta_dot=tp.noise_theta_dot,
                               seed=tp.seed)


def suite_sha256() -> str:
    """sha256 of the suite file the tuning reads."""
    return hashlib.sha256(SUITE_FILE.read_bytes()).hexdigest()


# ---- the search --------------------------------------------------------------------------

def scales(name: str) -> dict[str, str]:
    """"log" or "linear" per tunable gain of ``name``."""
    return registry.spec(name).scales()


def to_search(name: str, gains: dict[str, float]) -> np.ndarray:
    """Gains -> the optimiser's coordinates (log for log-scale gains)."""
    sc = scales(name)
    return np.array([math.log(v) if sc[k] == "log" else v for k, v in gains.items()])


def from_search(name: str, x: Iterable[float]) -> dict[str, float]:
    """The optimiser's coordinates -> gains."""
    sc = scales(name)
    return {k: float(math.exp(v) if sc[k] == "log" else v)
            for k, v in zip(sc, x, strict=True)}


@dataclasses.dataclass(frozen=True)
class Objective:
    """The tuning objective of one controller as a picklable callable of one point (so an
    executor's ``map`` can run the population: ``run_de(..., workers=executor.map)``)."""

    name: str
    episodes: tuple[SuiteEpisode, ...]
    tp: TuningParams
    chatter_only: tuple[SuiteEpisode, ...] = ()

    def __call__(self, x: np.ndarray) -> float:
        return self.batch([x])[0]

    def batch(self, xs: Sequence[np.ndarray]) -> list[float]:
        """The objective of several points in one evaluation (one runner call per path)."""
        sets = [from_search(self.name, x) for x in xs]
        return [float(summary(m, self.tp, train=True)["J"])
                for m in evaluate_gains(self.name, sets, self.episodes, self.tp,
                                        chatter_only=self.chatter_only)]


def batched_map(fun: Callable[[np.ndarray], float], xs: Iterable[np.ndarray]) -> list[float]:
    """The default ``workers`` of :func:`run_de`: a generation's points evaluated in one
    batch when ``fun`` is an :class:`Objective` (the compiled runner's batches are cheaper
    per episode), else one after the other.  An executor's ``map`` can replace it."""
    xs = list(xs)
    return fun.batch(xs) if isinstance(fun, Objective) else [fun(x) for x in xs]


def run_de(fun: Callable[[np.ndarray], float], bounds: list[tuple[float, float]],
           init: np.ndarray, seed: int, generations: int,
           workers: Callable | int = batched_map) -> tuple[Any, list[float]]:
    """The one differential-evolution call: no early stop (tol = atol = 0), no polish,
    deferred updating (a whole generation is evaluated, in any order, by ``workers``).

    :returns: (scipy's result, best objective after the start and each generation)."""
    history: list[float] = []

    def record(intermediate_result: Any) -> None:
        history.append(float(intermediate_result.fun))

    res = differential_evolution(
        fun, bounds, init=init, maxiter=generations, tol=0.0, atol=0.0, polish=False,
        seed=seed, updating="deferred", workers=workers, mutation=(0.5, 1.0),
        recombination=0.7, callback=record)
    return res, history


def round_sig(x: float, digits: int = 3) -> float:
    """``x`` to ``digits`` significant digits (the stored gains)."""
    if x == 0 or not math.isfinite(x):
        return x
    return float(f"{x:.{digits - 1}e}")


def round_sig_dir(x: float, up: bool, digits: int = 3) -> float:
    """``x`` to ``digits`` significant digits, rounded up or down (toward +-inf)."""
    if x == 0 or not math.isfinite(x):
        return x
    e = math.floor(math.log10(abs(x))) - digits + 1
    q = x / 10.0**e
    n = math.ceil(q - 1e-9) if up else math.floor(q + 1e-9)  # an exact 3-digit x stays
    return float(f"{n * 10.0**e:.{digits - 1}e}")


def roundings(gains: dict[str, float], digits: int = 3) -> list[dict[str, float]]:
    """The 3-digit points around ``gains``: the nearest rounding first, then every
    combination of rounding each gain down or up (an optimum on a rule's boundary may
    cross it when rounded to the nearest; one of its neighbours stays inside)."""
    near = {k: round_sig(v, digits) for k, v in gains.items()}
    out = [near]
    for ups in itertools.product((False, True), repeat=len(gains)):
        g = {k: round_sig_dir(v, u, digits) for (k, v), u in zip(gains.items(), ups,
                                                                  strict=True)}
        if g not in out:
            out.append(g)
    return out


class _Budget(Exception):
    """The local stage's evaluation budget is spent."""


def polish(fun: Callable[[np.ndarray], float], bounds: list[tuple[float, float]],
           x0: np.ndarray, f0: float, evaluations: int) -> tuple[np.ndarray, float, list[float]]:
    """The local stage: bounded Nelder-Mead from ``x0`` (objective ``f0``), at most
    ``evaluations`` evaluations (stopped exactly there; the first, at ``x0``, is ``f0``
    looked up), its first simplex 5 % of each box width away from ``x0`` towards the box's
    interior.

    :returns: (best point, its objective, best objective after each evaluation)."""
    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    points, values = [np.asarray(x0, float)], [float(f0)]  # every point, x0 first

    def counted(x: np.ndarray) -> float:
        if len(values) > evaluations:
            raise _Budget
        points.append(np.clip(x, lo, hi))  # scipy clips to the bounds already; kept exact
        # scipy's first point is x0, whose objective the global stage already has (the
        # same number, measured): looked up, and counted, so the search path is unchanged
        known = len(values) == 1 and np.array_equal(points[-1], points[0])
        values.append(values[0] if known else float(fun(points[-1])))
        return values[-1]

    step = 0.05 * (hi - lo)
    simplex = [np.asarray(x0, float)]
    for i in range(len(x0)):
        v = np.array(x0, float)
        v[i] += step[i] if v[i] + step[i] <= hi[i] else -step[i]
        simplex.append(v)
    if evaluations > 0:
        try:  # xatol: 1e-4 of a log-gain (0.01 %), far below any gain's resolution
            minimize(counted, x0, method="Nelder-Mead", bounds=bounds,
                     options={"initial_simplex": np.array(simplex), "xatol": 1e-4,
                              "fatol": 0.0, "maxfev": 10 * evaluations})
        except _Budget:
            pass
    i = int(np.argmin(values))  # the first of equal values: x0 unless a point improved on it
    return points[i], values[i], list(np.minimum.accumulate(values)[1:])


def run_cma(fun: Callable[[np.ndarray], float], bounds: list[tuple[float, float]],
            seed: int, population: int, evaluations: int,
            workers: Callable | int = batched_map) -> tuple[np.ndarray, float, list[float]]:
    """The alternative optimiser (``TuningParams.optimizer = "cma"``): CMA-ES (the ``cma``
    package) in the box scaled to [0, 1]^n, from its centre with σ0 = 0.3, population
    ``population``, whole generations while they fit in ``evaluations``, each generation
    evaluated by ``workers`` like differential evolution's.

    :returns: (best point, its objective, best objective after each generation)."""
    import cma

    lo, hi = np.array([b[0] for b in bounds]), np.array([b[1] for b in bounds])
    es = cma.CMAEvolutionStrategy(np.full(len(bounds), 0.5), 0.3,
                                  {"bounds": [0.0, 1.0], "popsize": population,
                                   "seed": seed, "verbose": -9, "tolfun": 0.0,
                                   "tolx": 0.0, "tolfunhist": 0.0, "tolstagnation": 10**9})
    best_x, best_f, history = lo.copy(), math.inf, []
    for _ in range(evaluations // population):
        us = es.ask()
        xs = [lo + np.asarray(u) * (hi - lo) for u in us]
        fs = [float(f) for f in (workers(fun, xs) if callable(workers) else map(fun, xs))]
        es.tell(us, fs)
        i = int(np.argmin(fs))
        if fs[i] < best_f:
            best_x, best_f = xs[i], fs[i]
        history.append(best_f)
    return best_x, best_f, history


def tune_one(name: str, episodes: Sequence[SuiteEpisode], tp: TuningParams,
             population: int, generations: int, seed: int,
             workers: Callable | int = batched_map, polish_evaluations: int = 0,
             chatter_only: Sequence[SuiteEpisode] = ()) -> dict[str, Any]:
    """Step 5 for one controller and one optimiser seed: a fixed budget of evaluations,
    ``population`` × (``generations`` + 1) of differential evolution, then at most
    ``polish_evaluations`` of Nelder-Mead (``chatter_only``: the train split's further
    fault-free episodes, which only the chatter rule reads)."""
    box = registry.spec(name).box()
    lo = to_search(name, {k: b[0] for k, b in box.items()})
    hi = to_search(name, {k: b[1] for k, b in box.items()})
    init = lo + qmc.LatinHypercube(d=len(box), seed=seed).random(population) * (hi - lo)
    fun = Objective(name, tuple(episodes), tp, tuple(chatter_only))
    bounds = list(zip(lo, hi, strict=True))
    if tp.optimizer == "cma":  # the same budget of evaluations, one global optimiser
        budget = population * (generations + 1) + polish_evaluations
        x, f, history = run_cma(fun, bounds, seed, population, budget, workers)
        return {"seed": seed, "gains": from_search(name, x), "J": f, "optimizer": "cma",
                "evaluations": population * len(history), "de_evaluations": 0,
                "de_J": f, "history": history,
                "history_evaluations": [population * (g + 1) for g in range(len(history))]}
    res, history = run_de(fun, bounds, init, seed, generations, workers)
    evals = [population * (g + 2) for g in range(len(history))]
    x, f, local = polish(fun, bounds, res.x, float(res.fun), polish_evaluations)
    history += local
    evals += [int(res.nfev) + i + 1 for i in range(len(local))]
    return {"seed": seed, "gains": from_search(name, x), "J": f,
            "evaluations": int(res.nfev) + len(local), "de_evaluations": int(res.nfev),
            "de_J": float(res.fun), "history": history, "history_evaluations": evals}


def converged(runs: Sequence[dict[str, Any]], tp: TuningParams) -> dict[str, Any]:
    """Whether at least ``converge_seeds`` optimiser seeds reached the best objective within
    ``converge_rtol`` (the same optimum found from that many independent starts)."""
    js = [r["J"] for r in runs]
    best = min(js)
    agree = sum((j - best) <= tp.converge_rtol * abs(best) for j in js)
    return {"J": js, "rtol": tp.converge_rtol, "agreeing": int(agree),
            "converged": bool(agree >= tp.converge_seeds)}


def refuse_unless_valid(name: str, gains: dict[str, float], val: dict[str, Any],
                        train: dict[str, Any] | None = None) -> None:
    """:raises TuningRefused: the chosen point fails a rule on the validation split (or, if
    given, on the training split: no rounding of any seed's optimum kept the rules)."""
    if train is not None and not train["admissible"]:
        raise TuningRefused(f"{name}: the chosen gains {gains} fail a rule on the training "
                            f"split ({json.dumps(train['rules'], default=float)}): no "
                            "3-digit rounding of an optimum is admissible; nothing stored")
    if val["admissible"]:
        return
    bad = "; ".join(
        f"{k}: {r['quantile']:.0%} quantile {r['statistic']:.4g} > {r['threshold']:.4g} "
        f"({r['over']}/{r['n']} episodes over, worst {r['worst']:.4g})"
        for k, r in val["rules"].items() if not r["ok"])
    raise TuningRefused(f"{name}: the chosen gains {gains} fail on the validation split "
                        f"({val['n']} episodes): {bad}; nothing stored")


def tune_controller(name: str, train: Sequence[SuiteEpisode], val: Sequence[SuiteEpisode],
                    tp: TuningParams, population: int, generations: int,
                    seeds: Sequence[int], workers: Callable | int = batched_map,
                    polish_evaluations: int = 0, max_seeds: int | None = None,
                    done: Sequence[dict[str, Any]] = (),
                    chatter_only: Sequence[SuiteEpisode] = ()) -> dict[str, Any]:
    """The whole procedure for one controller: the optimiser runs of ``seeds``, then further
    seeds (the next integers) until :func:`converged` or ``max_seeds`` runs (None: no
    more), then :func:`choose` among their optima and the previous stored gains.  ``done``:
    runs already made with this budget (a resumed tuning), reused by seed."""
    t0 = time.perf_counter()
    have = {r["seed"]: r for r in done}

    def run(s: int) -> dict[str, Any]:
        return have[s] if s in have else tune_one(name, train, tp, population, generations,
                                                  s, workers, polish_evaluations,
                                                  chatter_only)

    runs: list[dict[str, Any]] = []
    if registry.spec(name).box():  # nothing free (Hsia's TDC): evaluated once
        runs = [run(s) for s in seeds]
        while not converged(runs, tp)["converged"] and len(runs) < (max_seeds or 0):
            runs.append(run(max(r["seed"] for r in runs) + 1))
    r = choose(name, runs, registry.spec(name).stored(), train, val, tp, chatter_only)
    r["seconds"] = time.perf_counter() - t0
    return r


def choose(name: str, runs: Sequence[dict[str, Any]], prev: dict[str, float],
           train: Sequence[SuiteEpisode], val: Sequence[SuiteEpisode],
           tp: TuningParams, chatter_only: Sequence[SuiteEpisode] = ()) -> dict[str, Any]:
    """The stored point: each seed's optimum rounded to 3 digits (the nearest rounding, or
    if that breaks a rule on train, the best of its down/up roundings that keeps them:
    :func:`roundings`), and the previous gains; among those admissible on train that tie
    with the best train objective (within ``tie_rtol``), the one with the lowest
    validation objective of those admissible on validation too (the suite's validation
    split is its model-selection split: a 33-episode train median separates nearby optima
    by a few per cent, which does not carry over).  With none admissible on validation:
    the best on train, which the gate then refuses."""
    spec = registry.spec(name)
    seeds = sorted(runs, key=lambda r: r["J"])

    def key(g: dict[str, float]) -> str:
        return json.dumps(g, sort_keys=True)

    by: dict[str, dict[str, Any]] = {}

    def judge(points: list[dict[str, float]]) -> None:
        new = [g for i, g in enumerate(points) if key(g) not in by
               and key(g) not in {key(h) for h in points[:i]}]
        for g, t in zip(new, evaluate(name, new, train, tp, chatter_only, train=True)
                        if new else [], strict=True):
            by[key(g)] = t

    # the nearest roundings and the previous gains first; a seed's 2^n down/up roundings
    # only where its nearest one breaks a rule (64 points for 6 gains: not run needlessly)
    judge([roundings(run["gains"])[0] for run in seeds] + [dict(prev)])
    judge([g for run in seeds if not by[key(roundings(run["gains"])[0])]["admissible"]
           for g in roundings(run["gains"])])
    pool = list(by)

    cands: list[tuple[str, dict[str, float]]] = []
    for run in seeds:
        rs = roundings(run["gains"])
        if by[key(rs[0])]["admissible"]:
            g = rs[0]
        else:
            ok = [g for g in rs if by[key(g)]["admissible"]]
            g = min(ok, key=lambda g: by[key(g)]["J"]) if ok else rs[0]
        if g not in [c[1] for c in cands]:
            cands.append((f"seed {run['seed']}", g))
    if dict(prev) not in [c[1] for c in cands]:
        cands.append(("previous", dict(prev)))
    trs = [by[key(g)] for _, g in cands]
    jbest = min(t["J"] for t in trs)
    ok = [i for i, t in enumerate(trs) if t["admissible"]
          and t["J"] <= (1.0 + tp.tie_rtol) * jbest] or [0]
    vas = dict(zip(ok, evaluate(name, [cands[i][1] for i in ok], val, tp), strict=True))
    good = [i for i in ok if vas[i]["admissible"]]
    best = min(good, key=lambda i: vas[i]["J"]) if good else \
        min(ok, key=lambda i: trs[i]["J"])
    iprev = next(i for i, c in enumerate(cands) if c[0] == "previous" or c[1] == dict(prev))
    gains = cands[best][1]
    return {"controller": name, "gains": gains, "box": spec.box(), "scales": spec.scales(),
            "runs": list(runs), "convergence": converged(runs, tp) if runs else None,
            "evaluations": sum(r["evaluations"] for r in runs) or 1,
            "chosen": cands[best][0] if runs else "fixed", "train": trs[best],
            "validation": vas[best], "previous": {"gains": dict(prev), "train": trs[iprev]},
            "candidates": [{"source": c[0], "gains": c[1], "train_J": trs[i]["J"],
                            "validation_J": vas[i]["J"] if i in vas else None,
                            "validation_median": vas[i]["median_ITAE"] if i in vas else None,
                            "validation_admissible": vas[i]["admissible"] if i in vas else None}
                           for i, c in enumerate(cands)],
            "roundings_evaluated": len(pool),
            "on_bound": edge_gains(gains, spec.box(), spec.scales())}


def reselect(out: Path, names: Sequence[str], gains_dir: Path | None,
             log: Callable[[str], Any] = print,
             settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """:func:`choose` again on the optimiser runs saved in ``OUT`` (no new search): for a
    run made before the choice rule, or under other rules (``settings``: TuningParams
    fields, e.g. the margins at 0: a variant of the rules that reuses the search made
    under the others); rewrites ``OUT/tuning.json`` and the gains files."""
    rep = merged_report(out)
    tp = TuningParams(**{k: tuple(v) if isinstance(v, list) else v
                         for k, v in rep["procedure"].items()})
    tp = dataclasses.replace(tp, **(settings or {}))
    train = [e for e in load_suite(check=False).episodes if e.id in set(rep["train_episodes"])]
    train.sort(key=lambda e: rep["train_episodes"].index(e.id))
    val = split_episodes("validation", rep["quick"])
    chat = [e for e in load_suite(check=False).episodes
            if e.id in set(rep.get("chatter_episodes", []))]
    rep["procedure"], rep["refused"], rep["written"] = dataclasses.asdict(tp), {}, {}
    for name in names:
        old = rep["controllers"][name]
        r = choose(name, old["runs"], old["previous"]["gains"], train, val, tp, chat)
        r["seconds"] = old.get("seconds", 0.0)
        rep["controllers"][name] = r
        log(line(r))
        _store(name, r, rep, gains_dir, log)
    (out / "tuning.json").write_text(json.dumps(rep, indent=1, default=float))
    return rep


def _store(name: str, r: dict[str, Any], rep: dict[str, Any], gains_dir: Path | None,
           log: Callable[[str], Any]) -> None:
    """The validation gate, then the gains file (if ``gains_dir`` and anything is free)."""
    try:
        refuse_unless_valid(name, r["gains"], r["validation"], r["train"])
    except TuningRefused as exc:
        rep["refused"][name] = str(exc)
        log(f"  REFUSED {exc}")
        return
    if gains_dir is not None and r["gains"]:
        path = G.write_gains_file(G.gains_path(name, gains_dir), gains_document(r, rep))
        rep["written"][name] = str(path)


def git_revision() -> str:
    """The checkout's commit (``unknown`` outside a git checkout)."""
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def law_budget(r: dict[str, Any], rep: dict[str, Any]) -> dict[str, int]:
    """One law's (population, generations, polish_evaluations): its own (they grow with its
    number of free gains, :meth:`TuningParams.budget`), or a report's common one (older
    reports, made before the budget grew with the dimension)."""
    return dict(r.get("budget") or {"population": rep["population"],
                                     "generations": rep["generations"],
                                     "polish_evaluations": rep.get("polish_evaluations", 0)})


def gains_document(r: dict[str, Any], rep: dict[str, Any]) -> dict[str, Any]:
    """The versioned gains file of one tuned controller (:mod:`controllers.gains`)."""
    def rules(s: dict[str, Any]) -> dict[str, Any]:
        return {k: {"statistic": v["statistic"], "threshold": v["threshold"],
                    "quantile": v["quantile"], "ok": v["ok"]} for k, v in s["rules"].items()}

    return {"schema": G.SCHEMA, "controller": r["controller"], "gains": r["gains"],
            "suite_version": SUITE_VERSION, "suite_sha256": rep["suite_sha256"],
            "train_episodes": rep["train_episodes"],
            "chatter_episodes": rep.get("chatter_episodes", []), "seed": rep["seeds"][0],
            "budget": {**law_budget(r, rep), "evaluations": r["evaluations"],
                       "seeds": rep["seeds"]},
            "objective": {"definition": OBJECTIVE, "train": r["train"]["J"],
                          "median_ITAE_train": r["train"]["median_ITAE"],
                          "n_lost_train": r["train"]["n_lost"]},
            "validation": {"J": r["validation"]["J"],
                           "median_ITAE": r["validation"]["median_ITAE"],
                           "n": r["validation"]["n"], "n_lost": r["validation"]["n_lost"]},
            "rules": {"train": rules(r["train"]), "validation": rules(r["validation"])},
            "convergence": r["convergence"], "chosen": r["chosen"],
            "procedure": rep["procedure"],
            "git_revision": rep["git_revision"], "date": rep["date"],
            "command": rep["command"]}


def tune_all(names: Sequence[str], quick: bool = False, tp: TuningParams | None = None,
             seeds: Sequence[int] | None = None, gains_dir: Path | None = None,
             log: Callable[[str], Any] = print,
             workers: Callable | int = batched_map,
             done: dict[str, Sequence[dict[str, Any]]] | None = None) -> dict[str, Any]:
    """The procedure for ``names``: tune on train, validate, write each valid point's gains
    file into ``gains_dir`` (None: write none).  A point that fails validation is reported
    under ``refused`` and not written.  Further seeds until convergence (``max_seeds``) only
    in a full run with the procedure's own seeds.  ``done``: per controller, optimiser runs
    of an earlier run with the same budget (resumed)."""
    tp = tp or TuningParams()
    pop, gens, polish = tp.budget(quick)
    more = None if quick or seeds else tp.max_seeds
    seeds = list(seeds or (tp.quick_seeds if quick else tp.seeds))
    train, val = train_episodes(quick), split_episodes("validation", quick)
    chat = chatter_episodes(quick)
    rep: dict[str, Any] = {
        "procedure": dataclasses.asdict(tp), "quick": quick, "population": pop,
        "generations": gens, "polish_evaluations": polish, "seeds": seeds,
        "train_episodes": [e.id for e in train], "chatter_episodes": [e.id for e in chat],
        "validation_episodes": len(val), "suite_sha256": suite_sha256(),
        "git_revision": git_revision(),
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "command": "python -m baselines.tuning " + " ".join(sys.argv[1:]),
        "controllers": {}, "refused": {}, "written": {}}
    for name in names:
        pop_n, gens_n, polish_n = tp.budget(quick, len(registry.spec(name).box()))
        r = tune_controller(name, train, val, tp, pop_n, gens_n, seeds, workers, polish_n,
                            more, (done or {}).get(name, ()), chat)
        r["budget"] = {"population": pop_n, "generations": gens_n,
                       "polish_evaluations": polish_n}
        rep["controllers"][name] = r
        log(line(r))
        _store(name, r, rep, gains_dir, log)
    return rep


def line(r: dict[str, Any]) -> str:
    """One log line of a tuned controller."""
    tr, va, pv = r["train"], r["validation"], r["previous"]["train"]
    conv = r["convergence"]
    c = "" if conv is None else (f"  seeds J {', '.join(f'{j:.4g}' for j in conv['J'])} "
                                 f"({conv['agreeing']}/{len(conv['J'])} agree: "
                                 f"{'converged' if conv['converged'] else 'NOT converged'})")
    return (f"  {r['controller']:8s} {r['gains']}  evals {r['evaluations']}  train J "
            f"{tr['J']:.4g} ({'admissible' if tr['admissible'] else 'NOT admissible'}; "
            f"previous gains {pv['J']:.4g})  validation J {va['J']:.4g} median "
            f"{va['median_ITAE']:.4g} lost {va['n_lost']}/{va['n']} "
            f"({'admissible' if va['admissible'] else 'NOT admissible'}){c}"
            f"{'  ON BOUND ' + str(r['on_bound']) if r['on_bound'] else ''}  "
            f"  chosen: {r.get('chosen', '?')}  {r['seconds']:.0f} s")


def merged_report(out: Path) -> dict[str, Any]:
    """``OUT/tuning.json``, or the union of ``OUT/*/tuning.json`` (one run per controller:
    ``--controller NAME --out OUT/NAME``), their procedure, budget and seeds the same."""
    if (out / "tuning.json").is_file():
        return json.loads((out / "tuning.json").read_text())
    parts = [json.loads(p.read_text()) for p in sorted(out.glob("*/tuning.json"))]
    if not parts:
        raise FileNotFoundError(f"no tuning.json in {out} or its subfolders")
    rep = dict(parts[0], controllers={}, refused={}, written={})
    for p in parts:
        for k in ("procedure", "population", "generations", "polish_evaluations", "seeds",
                  "train_episodes", "chatter_episodes"):
            if p.get(k) != rep.get(k):
                raise ValueError(f"tuning runs in {out} differ in {k!r}: cannot merge")
        for k in ("controllers", "refused", "written"):
            rep[k].update(p[k])
    order = [n for n in registry.names() if n in rep["controllers"]]
    rep["controllers"] = {n: rep["controllers"][n] for n in order}
    return rep


def earlier_runs(out: Path, tp: TuningParams, quick: bool) -> dict[str, list[dict[str, Any]]]:
    """Per controller, the optimiser runs of ``OUT``'s earlier tuning if it used this budget
    and these train episodes (else :class:`ValueError`: a resumed run must be the same
    procedure)."""
    if not (out / "tuning.json").is_file():
        return {}
    rep = merged_report(out)
    want = dict(zip(("population", "generations", "polish_evaluations"), tp.budget(quick),
                    strict=True), train_episodes=[e.id for e in train_episodes(quick)])
    bad = [k for k, v in want.items() if rep.get(k) != v]
    if bad:
        raise ValueError(f"cannot resume from {out}: its run differs in {bad}")
    rules = {k: v for k, v in dataclasses.asdict(tp).items() if "chatter" in k or "limit" in k}
    old = {k: rep["procedure"].get(k) for k in rules}
    chat = [e.id for e in chatter_episodes(quick)]
    if old != rules or rep.get("chatter_episodes", []) != chat:
        # an optimiser run is reused as it was made; choose() re-judges every candidate
        # under the current rules, so this is exact only where the changed rule never binds
        print(f"WARNING: {out}'s optimiser runs were made under other rules "
              f"({ {k: (old[k], v) for k, v in rules.items() if old[k] != v} }, "
              f"{len(rep.get('chatter_episodes', []))} -> {len(chat)} chatter-only episodes); "
              "reused as made, their candidates re-judged under the current rules",
              file=sys.stderr)
    out = {}
    for n, c in rep["controllers"].items():
        want_n = dict(zip(("population", "generations", "polish_evaluations"),
                          tp.budget(quick, len(registry.spec(n).box())), strict=True))
        if law_budget(c, rep) != want_n:
            raise ValueError(f"cannot resume {n} from {out}: its budget "
                             f"{law_budget(c, rep)} is not {want_n}")
        out[n] = c["runs"]
    return out


def parse_settings(ap: argparse.ArgumentParser, items: Sequence[str]) -> dict[str, Any]:
    """``FIELD=VALUE`` pairs -> TuningParams fields (a number where the default is one);
    an unknown field or a bad value is an argparse error."""
    known = {f.name: f for f in dataclasses.fields(TuningParams)}
    out: dict[str, Any] = {}
    for it in items:
        key, sep, val = it.partition("=")
        if not sep or key not in known:
            ap.error(f"--set {it!r}: expected FIELD=VALUE with FIELD one of {sorted(known)}")
        default = getattr(TuningParams(), key)
        try:
            out[key] = type(default)(val) if isinstance(default, (int, float)) else val
        except ValueError:
            ap.error(f"--set {it!r}: {key} needs a {type(default).__name__}")
    try:
        dataclasses.replace(TuningParams(), **out)
    except Exception as err:  # the params' own validation, named
        ap.error(f"--set: {err}")
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.tuning``: run the procedure, write the report and gains files."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("results/tuning"))
    ap.add_argument("--controller", "--controllers", dest="controllers", nargs="*",
                    default=None, help="registered names (default: every registered one)")
    ap.add_argument("--import", dest="imports", nargs="*", default=[],
                    help="modules to import first (they register their controllers)")
    ap.add_argument("--quick", action="store_true",
                    help="CI: 6 episodes, a population of 5 over 1 generation, one seed")
    ap.add_argument("--seeds", type=int, nargs="*", default=None)
    ap.add_argument("--generations", type=int, default=None, metavar="G",
                    help="a larger (or smaller) budget: differential-evolution generations "
                         "(None: TuningParams.generations); the gains files record it")
    ap.add_argument("--polish", type=int, default=None, metavar="N",
                    help="the local stage's budget: Nelder-Mead evaluations per seed (None: "
                         "TuningParams.polish_evaluations; 0: differential evolution only)")
    add_arguments(ap)
    ap.add_argument("--gains-dir", type=Path, default=None,
                    help="where to write the gains files (default: controllers/gains for a "
                    "full run of a shipped controller, OUT/gains otherwise)")
    ap.add_argument("--docs", type=Path, default=None,
                    help="write the tuning report (and with --scans the scans) into this "
                    "Markdown file's generated blocks")
    ap.add_argument("--scans", action="store_true",
                    help="the 1-D sensitivity scans and their figures (docs/figures)")
    ap.add_argument("--no-tune", action="store_true",
                    help="only the scans/docs from OUT/tuning.json")
    ap.add_argument("--resume", action="store_true",
                    help="reuse the optimiser runs in OUT/tuning.json made with the same "
                    "budget and train episodes (only the missing seeds are run)")
    ap.add_argument("--set", nargs="+", default=[], metavar="FIELD=VALUE",
                    help="TuningParams fields for this run (e.g. chatter_train_margin=0 "
                    "limit_train_margin=0: a variant of the rules), recorded in the report")
    ap.add_argument("--reselect", action="store_true",
                    help="choose the stored points again from the optimiser runs in OUT "
                    "(no new search) and rewrite the gains files")
    args = ap.parse_args(argv)
    if args.generations is not None and args.generations < 1:
        ap.error(f"--generations must be >= 1, got {args.generations}")
    if args.polish is not None and args.polish < 0:
        ap.error(f"--polish must be >= 0, got {args.polish}")
    settings = parse_settings(ap, args.set)
    for mod in args.imports:
        importlib.import_module(mod)
    names = args.controllers or list(registry.names())
    unknown = set(names) - set(registry.names())
    if unknown:
        ap.error(f"unknown controllers {sorted(unknown)}; known: {', '.join(registry.names())}")
    from baselines.tuning import report as R  # the report draws figures: imported on use

    args.out.mkdir(parents=True, exist_ok=True)
    if args.reselect:
        rep = reselect(args.out, names, args.gains_dir or G.GAINS_DIR, settings=settings)
    elif args.no_tune:
        rep = merged_report(args.out)
    else:
        gains_dir = args.gains_dir or (args.out / "gains" if args.quick else G.GAINS_DIR)
        t0 = time.perf_counter()
        with make_executor(args.executor, args.ray_address, args.workers) as ex:
            # a process pool or Ray: one population member per task (scipy's workers=)
            tp = TuningParams() if args.generations is None else \
                dataclasses.replace(TuningParams(), generations=args.generations)
            if args.polish is not None:
                tp = dataclasses.replace(tp, polish_evaluations=args.polish)
            tp = dataclasses.replace(tp, **settings)
            rep = tune_all(names, quick=args.quick, tp=tp, seeds=args.seeds,
                           gains_dir=gains_dir,
                           workers=batched_map if args.executor == "local" else ex.map,
                           done=earlier_runs(args.out, tp, args.quick) if args.resume else None)
        rep["seconds"] = time.perf_counter() - t0
        (args.out / "tuning.json").write_text(json.dumps(rep, indent=1, default=float))
        print(f"tuning: {len(rep['controllers'])} controllers in {rep['seconds']:.0f} s; "
              f"gains files written: {sorted(rep['written']) or 'none'}")
    R.write_outputs(rep, args.out, args.docs, args.scans, args.quick)
    return 1 if rep["refused"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
