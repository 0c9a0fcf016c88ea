"""The fair tuning's admissibility rules, written once: each rule is a statistic over a set of
episodes (a high quantile of a per-episode measure), not a maximum over them.

Why a quantile (docs/controllers.md §Fair tuning, measured): a maximum over the 33 training
episodes is decided by one of them (``v1-train-0010``, a 24 N m bias, where the time at the
torque limit rises with Jin's ρ: Hsia 0.42 %, ρ = 3.11 0.98 %, ρ = 5 1.10 %), and it cannot be
met out of sample: on the validation split every TDE gain set exceeds 1 % at the limit on 3-7
of 188 episodes, the tuned ones included.  A rule the training split cannot carry to the
validation split judges the episode draw, not the gains.  A high quantile judges what a drive
sees over its working life (the share of its cycles in which it lives at the limit or
ripples) and carries over: :func:`carry_over_rate` measures it (reported by
``python -m baselines.tuning``).

The rules (:data:`RULES`; thresholds and quantiles in :class:`controllers.params.TuningParams`):

* **limit** — per episode, the largest share of the episode any actuator spends at the
  torque limit (``saturation_share``).  What a drive loses when it is broken: at the limit
  the loop has no authority left (the error is uncorrected until the torque comes off the
  limit) and the motor runs at peak current, which its thermal (I²t) rating allows for a
  short time only.  A fault onset may saturate briefly; a gain set whose typical cycle
  lives at the limit is out.
* **chatter** — per fault-free episode, the largest mean step-to-step torque change of any
  actuator over its noise-scaled budget (:func:`chatter_budget`).  What a user loses: a
  torque ripple beyond what a current loop resolves excites the gearbox and the structure,
  wears the transmission and is heard.  Judged on fault-free episodes only: under a fault
  the torque *must* move.

Losses are not a rule (a loss-share rule would leave CTC, which the chatter rule caps near
ω_n = 20 rad/s, with no admissible point): ITAE* charges a lost episode at the error bound to
the end, and the tuning's objective, the geometric mean of ITAE* over the episodes
(:data:`baselines.tuning.evaluation.OBJECTIVE`), charges every loss (the former median objective
did not see losses below half the episodes: docs/controllers.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.engine.rules import chatter_budget
from controllers.params import TuningParams


@dataclass(frozen=True)
class EpisodeMetrics:
    """What the tuning needs of one gain set on E episodes, one entry per episode (the field
    names of the evaluation engine's ``EpisodeRecord``).

    :param scenario: the suite episode ids.
    :param itae_star: ITAE of Eq. 45 with the environment's termination charge.
    :param lost: the episode was lost.
    :param saturation_share: largest share of the episode an actuator sat at the limit.
    :param chatter: largest mean |Δτ| per control period of an actuator [N m].
    :param chatter_budget: the episode's chatter budget [N m]; NaN: not judged (a fault).
    :param scored: the episodes the objective and the limit rule read (None: all); the
        others are judged by the chatter rule only (the train split's further fault-free
        episodes, :func:`baselines.tuning.evaluation.chatter_episodes`).
    """

    scenario: tuple[str, ...]
    itae_star: np.ndarray
    lost: np.ndarray
    saturation_share: np.ndarray
    chatter: np.ndarray
    chatter_budget: np.ndarray
    scored: np.ndarray | None = None

    def scored_only(self, values: np.ndarray) -> np.ndarray:
        """``values`` (one per episode) on the scored episodes."""
        return values if self.scored is None else values[self.scored]

    @classmethod
    def from_records(cls, records: Sequence[Mapping[str, Any]]) -> EpisodeMetrics:
        """From engine records (dicts or objects with the engine's field names)."""
        def col(key: str) -> list[Any]:
            return [r[key] if isinstance(r, Mapping) else getattr(r, key) for r in records]

        budget = [math.nan if b is None else b for b in col("chatter_budget")]
        return cls(tuple(col("scenario")), np.asarray(col("itae_star"), float),
                   np.asarray(col("lost"), bool), np.asarray(col("saturation_share"), float),
                   np.asarray(col("chatter"), float), np.asarray(budget, float))

    @property
    def chatter_ratio(self) -> np.ndarray:
        """Chatter over budget on the judged (fault-free) episodes only."""
        judged = np.isfinite(self.chatter_budget)
        return self.chatter[judged] / self.chatter_budget[judged]


@dataclass(frozen=True)
class Rule:
    """One admissibility rule: the ``quantile`` (a TuningParams field) of a per-episode
    measure over the episodes it judges <= ``threshold`` (a TuningParams field, or 1.0 for
    a measure already relative to its budget), on the training split × (1 - the
    ``margin_field``, if any: the statistic's spread between two draws of a split (chatter)
    or between two CPUs of the kind (limit), measured by :mod:`baselines.tuning.margin`)."""

    name: str
    values: Callable[[EpisodeMetrics], np.ndarray]
    quantile_field: str
    threshold_field: str | None
    measure: str
    margin_field: str | None = None

    def judge(self, m: EpisodeMetrics, tp: TuningParams, train: bool = False
              ) -> dict[str, Any]:
        """{statistic, threshold, ok, n, worst, over}: the rule on these episodes
        (``train``: the training split's threshold, with the margin)."""
        v = self.values(m)
        q = getattr(tp, self.quantile_field)
        thr = 1.0 if self.threshold_field is None else getattr(tp, self.threshold_field)
        if train and self.margin_field is not None:
            thr *= 1.0 - getattr(tp, self.margin_field)
        if v.size == 0:
            return {"statistic": 0.0, "threshold": thr, "quantile": q, "ok": True, "n": 0,
                    "worst": 0.0, "over": 0}
        stat = float(np.quantile(v, q))  # linear interpolation between order statistics
        return {"statistic": stat, "threshold": thr, "quantile": q, "ok": stat <= thr,
                "n": int(v.size), "worst": float(v.max()), "over": int((v > thr).sum())}


RULES = (
    Rule("limit", lambda m: m.scored_only(m.saturation_share), "limit_quantile",
         "limit_fraction", "share of the episode an actuator sits at the torque limit",
         "limit_train_margin"),
    Rule("chatter", lambda m: m.chatter_ratio, "chatter_quantile", None,
         "mean |Δτ| per period over its noise-scaled budget, fault-free episodes",
         "chatter_train_margin"),
)
"""The rules, in the order of the reports."""


def judge(m: EpisodeMetrics, tp: TuningParams, train: bool = False
          ) -> dict[str, dict[str, Any]]:
    """Every rule of :data:`RULES` on these episodes (``train``: with the margins)."""
    return {r.name: r.judge(m, tp, train) for r in RULES}


def admissible(m: EpisodeMetrics, tp: TuningParams, train: bool = False) -> bool:
    """Every rule holds on these episodes."""
    return all(j["ok"] for j in judge(m, tp, train).values())


def policy_verdicts(records: Sequence[Any], tp: TuningParams | None = None
                    ) -> dict[str, dict[str, Any]]:
    """The rules applied to every policy of a run, learned or analytic, on its recoverable
    episodes (the engine's records; failed ones left out): policy -> {"admissible",
    "rules"}.  The same statistics the tuning judges a gain set by."""
    tp = tp or TuningParams()
    by: dict[str, list[Any]] = {}
    for r in records:
        if not r.failed and r.track == "recoverable":
            by.setdefault(r.policy, []).append(r)
    out = {}
    for pol, rs in by.items():
        m = EpisodeMetrics.from_records(rs)
        rules = judge(m, tp)
        out[pol] = {"admissible": all(j["ok"] for j in rules.values()), "rules": rules}
    return out


def violation(m: EpisodeMetrics, tp: TuningParams, train: bool = False) -> float:
    """Σ over the rules of max(0, statistic / threshold - 1): 0 exactly when admissible."""
    return sum(max(0.0, j["statistic"] / j["threshold"] - 1.0)
               for j in judge(m, tp, train).values())


def carry_over_rate(train: Sequence[EpisodeMetrics], val: Sequence[EpisodeMetrics],
                    tp: TuningParams) -> dict[str, Any]:
    """Of the gain sets admissible on train (with the train margins), the share admissible
    on validation too (per rule and for all rules): the measure by which the rules'
    statistics were chosen."""
    out: dict[str, Any] = {}
    for name in [r.name for r in RULES] + ["all"]:
        def ok(m: EpisodeMetrics, train: bool, n: str = name) -> bool:
            return admissible(m, tp, train) if n == "all" else judge(m, tp, train)[n]["ok"]

        both = [ok(v, False) for t, v in zip(train, val, strict=True) if ok(t, True)]
        out[name] = {"train_admissible": len(both), "also_validation": int(sum(both)),
                     "rate": float(np.mean(both)) if both else math.nan}
    return out


__all__ = ["RULES", "EpisodeMetrics", "Rule", "admissible", "carry_over_rate",
           "chatter_budget", "judge", "policy_verdicts", "violation"]
