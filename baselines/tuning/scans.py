"""Sensitivity of the fair tuning's verdicts, measured: 1-D scans of each law's main gain
on the train, validation and test splits; the rate at which a train-admissible point stays
admissible on validation, for the quantile the rules use and for others (the evidence
behind :mod:`baselines.engine.admissibility`); and the held-out verdicts of the stored gains
against the gains they replace (paired ratios of median ITAE* with bootstrap CIs, losses).

Every evaluation goes through :func:`baselines.tuning.evaluation.evaluate_gains`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from tqdm import tqdm

from baselines.engine import admissibility as A
from baselines.engine.admissibility import EpisodeMetrics
from baselines.engine.runner import run_suite
from baselines.stats import paired_median_ratio_ci, win_counts
from baselines.tuning.evaluation import (
    chatter_episodes,
    evaluate_gains,
    split_episodes,
    summary,
    train_episodes,
)
from controllers import registry
from controllers.params import TuningParams
from controllers.registry import make_controller
from schonflies_env.robot.params import SimConfig
from schonflies_env.sim.scenario import named_scenario

SCAN_STEPS = (-1, 0, 1)
SCAN_FACTOR = 3.0
"""chosen: 3 scan points per law, the stored main gain × 3^k, k = -1..1 (clipped to the box):
a factor 3 each side shows where the ranking and the rules change; 3 × 583 episodes a law
is what the shared 2-core machine affords (each point costs ~30 s of a core)."""
QUANTILES = (0.5, 0.75, 0.9, 0.95, 1.0)
"""The rule quantiles whose train -> validation carry-over is reported (1.0: the maximum,
the former rule)."""
PREVIOUS = {
    "anfitsm": {"vartheta": 56.4, "gamma": 234.0}, "jin": {"rho": 3.11},
    "smc": {"lam": 28.2, "k": 28.4, "boundary": 4.57}, "ctc": {"omega_n": 35.7},
    "ismc": {"lam": 6.37, "k": 26.9, "boundary": 1.85},
    "pidctc": {"omega_n": 14.0, "omega_i": 5.34}, "pid": {"kp": 643.0, "kd": 17.0, "ki": 6.35},
}
"""The gains the first fair tuning stored (commit 56f70fb, max-over-episodes rules): the gains
the geometric-mean re-tuning (0.3.0) measured out of sample."""
MEDIAN_TUNED = {
    "anfitsm": {"vartheta": 734.0, "gamma": 2.03e5}, "jin": {"rho": 6.07},
    "smc": {"lam": 14.8, "k": 7.46, "boundary": 0.552}, "ctc": {"omega_n": 19.7},
    "ismc": {"lam": 6.05, "k": 22.2, "boundary": 1.14},
    "pidctc": {"omega_n": 14.0, "omega_i": 5.34}, "pid": {"kp": 983.0, "kd": 6.01, "ki": 4550.0},
}
"""The gains the quantile rules and the median objective stored (commit 0791340): what the
geometric-mean objective's gains replace."""
ORIGINAL = {
    "anfitsm": {"vartheta": 8e5, "gamma": 1e6, "rho_max": 5.0}, "jin": {"rho": 5.0},
    "smc": {"lam": 20.0, "k": 30.0, "boundary": 2.0}, "ctc": {"omega_n": 20.0},
}
"""The gains before the first fair tuning (commit 56f70fb^, ANFITSM-TDE's cap rho_max = 5 1/s of
9b2fb41^; the other laws had placeholders)."""
GMEAN_TUNED = {
    "anfitsm": {"vartheta": 1180.0, "gamma": 2.53e5}, "jin": {"rho": 9.99},
    "smc": {"lam": 20.8, "k": 30.0, "boundary": 2.12}, "ctc": {"omega_n": 19.7},
    "ismc": {"lam": 13.1, "k": 30.0, "boundary": 2.72},
    "pidctc": {"omega_n": 13.4, "omega_i": 13.4},
    "pid": {"kp": 1650.0, "kd": 16.9, "ki": 15400.0},
}
"""The gains the geometric-mean objective stored with the former chatter rule (9 fault-free
train episodes, no margin; commit afa1ad0): what the margin's gains replace."""
REFERENCES = {"afa1ad0": GMEAN_TUNED, "0791340": MEDIAN_TUNED, "56f70fb": PREVIOUS,
              "original": ORIGINAL}
"""The gain sets the stored ones are judged against on the test split, by label."""


def main_gain(name: str) -> str:
    """A law's main gain: the first tunable gain its registration declares."""
    return next(iter(registry.spec(name).tuning))


def scan_values(name: str, center: float) -> list[float]:
    """:data:`SCAN_STEPS` around ``center`` inside the box of the main gain."""
    lo, hi = registry.spec(name).box()[main_gain(name)]
    return sorted({float(min(hi, max(lo, center * SCAN_FACTOR**k))) for k in SCAN_STEPS})


SPLITS = ("train", "validation", "test")


def episodes_of(split: str, quick: bool = False) -> list[Any]:
    """The train subset of the tuning, or all recoverable episodes of the other splits."""
    return train_episodes(quick) if split == "train" else split_episodes(split, quick)


_MEMO: dict[tuple, EpisodeMetrics] = {}


def metrics_of(name: str, sets: Sequence[dict[str, float]], split: str, tp: TuningParams,
               quick: bool = False) -> list[EpisodeMetrics]:
    """:func:`evaluate_gains` of ``sets`` on ``split``, each (controller, gains, split)
    evaluated once per process (the scans' stored point is the verdicts' stored point)."""
    key = [(name, tuple(sorted(g.items())), split, quick, tp) for g in sets]
    todo = [i for i, k in enumerate(key) if k not in _MEMO]
    if todo:
        ms = evaluate_gains(name, [sets[i] for i in todo], episodes_of(split, quick), tp,
                            chatter_only=chatter_episodes(quick) if split == "train" else ())
        _MEMO.update({key[i]: m for i, m in zip(todo, ms, strict=True)})
    return [_MEMO[k] for k in key]


def metrics_dict(m: EpisodeMetrics, tp: TuningParams, train: bool = False) -> dict[str, Any]:
    """The scan's record of one point on one split (``train``: with the train margins):
    the summary and the per-episode rule measures (for the carry-over rates at other
    quantiles), ITAE* and the time at the limit on the scored episodes."""
    s = summary(m, tp, train)
    return {"gmean_ITAE": s["gmean_ITAE"], "median_ITAE": s["median_ITAE"],
            "n_lost": s["n_lost"], "n": s["n"],
            "admissible": s["admissible"], "rules": s["rules"],
            "saturation_share": m.scored_only(m.saturation_share).tolist(),
            "chatter_ratio": m.chatter_ratio.tolist(),
            "itae_star": m.scored_only(m.itae_star).tolist()}


def scan_law(name: str, tp: TuningParams, quick: bool = False) -> dict[str, Any]:
    """The main gain of ``name`` scanned with its other gains at their stored values."""
    stored = registry.spec(name).stored()
    key = main_gain(name)
    values = scan_values(name, stored[key])
    sets = [dict(stored, **{key: v}) for v in values]
    out: dict[str, Any] = {"gain": key, "values": values, "stored": stored, "splits": {}}
    for split in SPLITS:
        out["splits"][split] = [metrics_dict(m, tp, split == "train")
                                for m in metrics_of(name, sets, split, tp, quick)]
    return out


def scan_all(names: Sequence[str], tp: TuningParams | None = None,
             quick: bool = False) -> dict[str, Any]:
    """:func:`scan_law` of every tuned law in ``names``."""
    tp = tp or TuningParams()
    names = [n for n in names if registry.spec(n).tuning]
    return {n: scan_law(n, tp, quick) for n in tqdm(names, desc="scans", leave=False)}


def _rebuilt(d: dict[str, Any]) -> EpisodeMetrics:
    """EpisodeMetrics of the rule measures only: the scored episodes' time at the limit,
    then one chatter-only episode per judged chatter ratio (budget 1: ratios already)."""
    ns, nc = len(d["saturation_share"]), len(d["chatter_ratio"])
    nan = np.full(ns, np.nan)
    return EpisodeMetrics(("",) * (ns + nc), np.concatenate([d["itae_star"], np.ones(nc)]),
                          np.zeros(ns + nc, bool),
                          np.concatenate([d["saturation_share"], np.zeros(nc)]),
                          np.concatenate([nan, d["chatter_ratio"]]),
                          np.concatenate([nan, np.ones(nc)]), np.arange(ns + nc) < ns)


def carry_over(scans: dict[str, Any], tp: TuningParams | None = None) -> dict[str, Any]:
    """Per quantile of :data:`QUANTILES`: of the scanned points admissible on train, how many
    are admissible on validation (per rule and all rules), over every scanned law."""
    tp = tp or TuningParams()
    out = {}
    for q in QUANTILES:
        tq = dataclasses.replace(tp, limit_quantile=q, chatter_quantile=q)
        train = [_rebuilt(d) for s in scans.values() for d in s["splits"]["train"]]
        val = [_rebuilt(d) for s in scans.values() for d in s["splits"]["validation"]]
        out[str(q)] = A.carry_over_rate(train, val, tq)
    return out


def verdicts(names: Sequence[str], tp: TuningParams | None = None,
             quick: bool = False) -> dict[str, Any]:
    """Per tuned law, on the test split: stored vs each of :data:`REFERENCES`' gains, paired
    ratio of median ITAE* with its 95 % bootstrap CI, wins/ties/losses, the losses of each;
    every rule of the stored gains on validation and test; ANFITSM-TDE vs Jin."""
    tp = tp or TuningParams()
    out: dict[str, Any] = {}
    for name in tqdm(names, desc="verdicts", leave=False):
        stored = registry.spec(name).stored()
        others = {k: g[name] for k, g in REFERENCES.items() if name in g}
        ms = metrics_of(name, [stored, *others.values()], "test", tp, quick)
        v = summary(metrics_of(name, [stored], "validation", tp, quick)[0], tp)
        r: dict[str, Any] = {"gains": stored, "test": summary(ms[0], tp),
                             "test_itae_star": ms[0].itae_star.tolist(),
                             "validation_rules": v["rules"],
                             "validation_admissible": v["admissible"], "vs": {}}
        for (k, g), m in zip(others.items(), ms[1:], strict=True):
            iv = paired_median_ratio_ci(ms[0].itae_star, m.itae_star)
            r["vs"][k] = {"gains": g, "test": summary(m, tp), "ratio": dataclasses.asdict(iv),
                          "wins_ties_losses": win_counts(ms[0].itae_star, m.itae_star)}
        out[name] = r
    if "anfitsm" in names:
        out["rho"] = rho_report()
    if "anfitsm" in out and "jin" in out:
        out["anfitsm_vs_jin"] = pair(out["anfitsm"], out["jin"])
    return out


def pair(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """Law a against law b on the test split (their verdicts): paired ratio of median ITAE*
    with its 95 % bootstrap CI, wins/ties/losses of a."""
    x, y = np.asarray(a["test_itae_star"]), np.asarray(b["test_itae_star"])
    return {"ratio": dataclasses.asdict(paired_median_ratio_ci(x, y)),
            "wins_ties_losses": win_counts(x, y)}


def rho_report(gains: dict[str, float] | None = None) -> dict[str, Any]:
    """ANFITSM-TDE's ρ (Eq. 33) on the paper scenario (Eq. 44): fraction of time at
    ``rho_max`` (samples × actuators) and min/median/max before and after the fault onset."""
    ctrl = make_controller("anfitsm", **(gains or {}))
    sc = named_scenario("paper")
    res = run_suite({"anfitsm": ctrl}, [sc], logs=("ctrl_state",), progress=False)
    rho = res.logs["ctrl_state"]["anfitsm"][:, 0, 8:12]
    t = np.arange(rho.shape[0]) * SimConfig().sample_time
    ok = np.isfinite(rho).all(axis=1)
    rho, t = rho[ok], t[ok]
    cap = ctrl.params.rho_max
    onset = min(f.onset for f in sc.faults)

    def rng(x: np.ndarray) -> dict[str, float]:
        return {"min": float(x.min()), "median": float(np.median(x)), "max": float(x.max())}

    return {"rho_max": cap, "at_cap_fraction": float(np.mean(rho >= cap * (1 - 1e-12))),
            "before_fault": rng(rho[t < onset]), "after_fault": rng(rho[t >= onset]),
            "ITAE": float(res.itae[0, 0])}


__all__ = ["GMEAN_TUNED", "MEDIAN_TUNED", "ORIGINAL", "PREVIOUS", "QUANTILES", "REFERENCES",
           "SCAN_FACTOR", "SCAN_STEPS", "carry_over", "main_gain", "pair", "rho_report", "scan_all",
           "scan_law", "scan_values", "verdicts"]
