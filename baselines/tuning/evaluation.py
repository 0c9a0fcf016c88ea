"""The fair tuning's evaluation seam: the training and validation episodes, and every gain
set of a controller on them as per-episode metrics (:func:`evaluate_gains`: the evaluation
engine's records), summarised into the objective and the rules
(:func:`summary`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.stats import gmean

from baselines.engine import admissibility as A
from baselines.engine import evaluate as engine_evaluate
from baselines.engine import resolve_policy
from baselines.engine.admissibility import EpisodeMetrics
from baselines.suites.benchmark import FAULT_FREE_FAMILIES, PATHS, SuiteEpisode, load_suite
from controllers.params import TuningParams
from controllers.registry import make_controller

PENALTY = 10.0
"""chosen: objective offset of an inadmissible point; above any admissible objective (an
episode never lost has |e|∞ <= 0.2 rad, so ITAE <= 4 · 0.2 · 3.5²/2 = 4.9, and a lost one is
charged at that bound to the end: its ITAE* <= 4.9 too, so every geometric mean <= 4.9)."""
OBJECTIVE = ("geometric mean of ITAE* over the train episodes if admissible, else 10 + "
             "violation + geometric mean (baselines.tuning.evaluation.summary)")
"""Why the geometric mean (docs/controllers.md §Fair tuning, measured): the median, the former
objective, does not see a loss until half the episodes are lost, so a point may trade losses
for a lower median (SMC's median-tuned point lost 107 of 362 test episodes, the gains it
replaced 1); the arithmetic mean is decided by the 2-3 hardest episodes (train ITAE* spans two
decades).  The geometric mean weighs a relative change on every episode alike and charges a
loss (ITAE* ~1 against ~0.005 tracked) as a ~200x error on that episode; it is an average of
smooth per-episode terms, so nearby gains have nearby objectives and optimiser seeds agree."""
KINDS = ("bias", "loss_of_effectiveness", "drift", "intermittent")
"""The recoverable fault kinds of the suite (stuck is always unrecoverable)."""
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
            return [e for e in among if pred(e)][:1]

        chosen = first(lambda e: e.family == "fault-free")
        if quick:
            out += chosen + first(lambda e: e.kind == "bias" and e.level == 2)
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


FAULT_FREE = FAULT_FREE_FAMILIES
"""The suite families without a fault: the episodes the chatter rule judges."""


def chatter_episodes(quick: bool = False, split: str = "train") -> list[SuiteEpisode]:
    """The split's further fault-free episodes, judged by the chatter rule only: every
    recoverable episode of :data:`FAULT_FREE` families that :func:`train_episodes` lacks
    (18 of the train split's 27; none in a ``quick`` run).  Why (docs/controllers.md §Fair
    tuning, measured by :mod:`baselines.tuning.margin`): the training subset holds 9
    fault-free episodes, not one per cell of the split, and a 90 % quantile of 9 values is
    one of the 2 noisiest; the stored integral SMC and PID-CTC, on the rule's boundary on
    those 9, exceeded it on the test split's 54."""
    if quick:
        return []
    have = {e.id for e in train_episodes(False, split)}
    return [e for e in load_suite(check=False).select(split=split, track="recoverable")
            if e.family in FAULT_FREE and e.id not in have]


def split_episodes(split: str, quick: bool = False) -> list[SuiteEpisode]:
    """All recoverable episodes of a split (``quick``: the training subset's rule on it)."""
    if quick:
        return train_episodes(True, split=split)
    return load_suite(check=False).select(split=split, track="recoverable")


def evaluate_gains(name: str, gain_sets: Sequence[dict[str, float]],
                   episodes: Sequence[SuiteEpisode], tp: TuningParams | None = None,
                   progress: bool = False, chatter_only: Sequence[SuiteEpisode] = ()
                   ) -> list[EpisodeMetrics]:
    """Every gain set of controller ``name`` on every episode: one :class:`EpisodeMetrics`
    per gain set, episodes in the given order, from the evaluation engine's records (a
    compiled law in the compiled fast path, any other :class:`Controller` on the engine's
    vector loop: one ``predict`` per period for the whole batch of a gain set).
    ``chatter_only``: further episodes, after ``episodes``, that only the chatter rule reads
    (``EpisodeMetrics.scored`` marks ``episodes``)."""
    tp = tp or TuningParams()
    pols = [resolve_policy(make_controller(name, **g), name=f"{name}#{i}")
            for i, g in enumerate(gain_sets)]
    alls = list(episodes) + list(chatter_only)
    recs = engine_evaluate(alls, pols, task=False, progress=progress)
    ids = tuple(e.id for e in alls)
    budget = np.array([A.chatter_budget(e.scenario, tp) for e in alls])
    scored = None if not chatter_only else np.arange(len(alls)) < len(episodes)
    out = []
    for p in pols:
        by = {r.scenario: r for r in recs if r.policy == p.name}
        rs = [by[i] for i in ids]
        out.append(EpisodeMetrics(ids, np.array([r.itae_star for r in rs]),
                                  np.array([r.lost for r in rs]),
                                  np.array([r.saturation_share for r in rs]),
                                  np.array([r.chatter for r in rs]), budget, scored))
    return out


def summary(m: EpisodeMetrics, tp: TuningParams, train: bool = False) -> dict[str, Any]:
    """Geometric-mean/median/mean ITAE*, losses (on the scored episodes), every rule
    (``train``: with the train margins), ``admissible`` and the objective ``J``
    (:data:`OBJECTIVE`): the geometric mean of ITAE* over the episodes if admissible, else
    ``PENALTY`` + the violation + the geometric mean (so the optimiser still descends)."""
    rules = A.judge(m, tp, train)
    ok = all(r["ok"] for r in rules.values())
    itae = m.scored_only(m.itae_star)
    gm = float(gmean(itae))  # ITAE* > 0 on every episode: |e| never stays 0
    viol = A.violation(m, tp, train)
    return {"gmean_ITAE": gm, "median_ITAE": float(np.median(itae)),
            "mean_ITAE": float(np.mean(itae)),
            "n": int(itae.size), "n_lost": int(m.scored_only(m.lost).sum()), "rules": rules,
            "admissible": ok, "violation": viol,
            "J": gm if ok else PENALTY + min(viol, 100.0) + min(gm, 100.0)}


BOUND_TOL = 0.01
"""chosen: a tuned gain within 1 % of its box's (log-)width of an edge is reported on_bound."""

def edge_gains(gains: dict[str, float], box: dict[str, tuple[float, float]],
               scale: dict[str, str] | None = None) -> list[str]:
    """The gains within ``BOUND_TOL`` of the (log-)width of their box's edge (or outside)."""
    out = []
    for k, (lo, hi) in box.items():
        f = (lambda v: v) if (scale or {}).get(k) == "linear" else math.log
        x, a, b = f(gains[k]), f(lo), f(hi)
        if x <= a + BOUND_TOL * (b - a) or x >= b - BOUND_TOL * (b - a):
            out.append(k)
    return out


def procedure_params(doc: dict[str, Any]) -> TuningParams:
    """The :class:`TuningParams` a gains file was tuned under (its ``procedure``); a margin
    the procedure did not have yet is 0, as it was."""
    proc = {"limit_train_margin": 0.0, **doc["procedure"]}
    return TuningParams(**{k: tuple(v) if isinstance(v, list) else v for k, v in proc.items()})


def file_episodes(doc: dict[str, Any]) -> tuple[list[SuiteEpisode], list[SuiteEpisode]]:
    """(the train episodes, the chatter-only ones) a gains file was tuned on, by their ids."""
    suite = {e.id: e for e in load_suite(check=False).episodes}
    return ([suite[i] for i in doc["train_episodes"]],
            [suite[i] for i in doc.get("chatter_episodes", [])])


def evaluate(name: str, gain_sets: Sequence[dict[str, float]],
             episodes: Sequence[SuiteEpisode], tp: TuningParams,
             chatter_only: Sequence[SuiteEpisode] = (), train: bool = False
             ) -> list[dict[str, Any]]:
    """:func:`summary` of every gain set on ``episodes`` (+ ``chatter_only`` for the chatter
    rule; ``train``: the training split's margins), each with its ``gains``."""
    return [{"gains": dict(g), **summary(m, tp, train)}
            for g, m in zip(gain_sets, evaluate_gains(name, gain_sets, episodes, tp,
                                                      chatter_only=chatter_only),
                            strict=True)]


__all__ = ["BOUND_TOL", "FAULT_FREE", "KINDS", "OBJECTIVE", "PENALTY", "chatter_episodes",
           "edge_gains", "evaluate", "evaluate_gains", "file_episodes", "procedure_params",
           "split_episodes", "summary", "train_episodes"]
