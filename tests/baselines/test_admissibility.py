"""The admissibility rules are statistics over episodes: one bad episode of many does not
decide them, a share of bad episodes above the quantile's tail does, and the violation is
zero exactly when every rule holds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from baselines.engine import admissibility as A
from controllers.params import TuningParams
from schonflies_env.robot.errors import ParameterError
from schonflies_env.sim.scenario import Scenario, named_scenario


def metrics(sat: list[float], chatter: list[float] | None = None) -> A.EpisodeMetrics:
    n = len(sat)
    chat = np.full(n, np.nan) if chatter is None else np.asarray(chatter, float)
    budget = np.where(np.isfinite(chat), 0.03, np.nan)
    return A.EpisodeMetrics(tuple(f"e{i}" for i in range(n)), np.linspace(1e-3, 2e-3, n),
                            np.zeros(n, bool), np.asarray(sat, float), np.nan_to_num(chat),
                            budget)


def test_one_episode_at_the_limit_does_not_decide_the_limit_rule() -> None:
    tp = TuningParams()
    one_bad = metrics([0.0] * 32 + [0.5])  # a top-level fault that needs the limit
    assert A.judge(one_bad, tp)["limit"]["ok"] and A.admissible(one_bad, tp)
    assert A.judge(one_bad, tp)["limit"]["over"] == 1
    many_bad = metrics([0.0] * 27 + [0.02] * 6)  # 18 % of the episodes beyond 1 %
    j = A.judge(many_bad, tp)["limit"]
    assert not j["ok"] and j["statistic"] > tp.limit_fraction
    assert A.violation(many_bad, tp) > 0.0
    # the maximum (the former rule) is the quantile 1
    strict = dataclasses.replace(tp, limit_quantile=1.0)
    assert not A.judge(one_bad, strict)["limit"]["ok"]


def test_chatter_rule_judges_fault_free_episodes_only() -> None:
    tp = TuningParams()
    m = metrics([0.0] * 10, [0.01] * 9 + [math.nan])  # last: a faulty episode (no budget)
    j = A.judge(m, tp)["chatter"]
    assert j["n"] == 9 and j["ok"] and j["statistic"] == pytest.approx(1 / 3)
    loud = metrics([0.0] * 10, [0.05] * 9 + [math.nan])
    assert not A.admissible(loud, tp)
    assert A.violation(loud, tp) == pytest.approx(0.05 / 0.03 - 1.0)


def test_the_margins_bind_on_train_only() -> None:
    """A set at 99 % of its chatter budget holds on a held-out split and fails the training
    split's threshold, 1 - chatter_train_margin; the limit rule's threshold on train is
    limit_fraction × (1 - limit_train_margin), on a held-out split limit_fraction."""
    tp = TuningParams()
    assert tp.chatter_train_margin > 0.01
    m = metrics([0.0] * 10, [0.99 * 0.03] * 10)
    assert A.admissible(m, tp) and not A.admissible(m, tp, train=True)
    j = A.judge(m, tp, train=True)["chatter"]
    assert j["threshold"] == pytest.approx(1.0 - tp.chatter_train_margin)
    assert A.violation(m, tp, train=True) == pytest.approx(
        0.99 / (1.0 - tp.chatter_train_margin) - 1.0)
    assert tp.limit_train_margin > 0.01
    assert A.judge(m, tp, train=True)["limit"]["threshold"] == pytest.approx(
        tp.limit_fraction * (1.0 - tp.limit_train_margin))
    assert A.judge(m, tp)["limit"]["threshold"] == tp.limit_fraction
    lax = dataclasses.replace(tp, chatter_train_margin=0.0)
    assert A.admissible(m, lax, train=True)
    edge = metrics([0.99 * tp.limit_fraction] * 10, [0.0] * 10)
    assert A.admissible(edge, tp) and not A.admissible(edge, tp, train=True)


def test_chatter_only_episodes_enter_the_chatter_rule_alone() -> None:
    """Unscored episodes (the train split's further fault-free ones) change the chatter
    statistic but neither the limit rule's episodes nor the scored ITAE*."""
    tp = TuningParams()
    base = metrics([0.02] * 2 + [0.0] * 8, [0.01] * 10)
    sat = np.concatenate([base.saturation_share, np.zeros(30)])
    chat = np.concatenate([base.chatter, np.full(30, 0.05)])
    m = dataclasses.replace(
        base, scenario=base.scenario + ("x",) * 30,
        itae_star=np.concatenate([base.itae_star, np.ones(30)]), lost=np.zeros(40, bool),
        saturation_share=sat, chatter=chat, chatter_budget=np.full(40, 0.03),
        scored=np.arange(40) < 10)
    assert A.judge(m, tp)["limit"] == A.judge(base, tp)["limit"]  # 30 zeros not counted
    assert A.judge(m, tp)["chatter"]["n"] == 40 and not A.judge(m, tp)["chatter"]["ok"]
    assert m.scored_only(m.itae_star).tolist() == base.itae_star.tolist()


def test_violation_is_zero_exactly_when_admissible() -> None:
    tp = TuningParams()
    rng = np.random.default_rng(0)
    for _ in range(50):
        m = metrics(list(rng.uniform(0, 0.02, 12)), list(rng.uniform(0, 0.04, 12)))
        assert (A.violation(m, tp) == 0.0) == A.admissible(m, tp)


def test_from_records_reads_engine_records() -> None:
    recs = [{"scenario": "v1-train-0001", "itae_star": 0.01, "lost": False,
             "saturation_share": 0.0, "chatter": 0.02, "chatter_budget": 0.03},
            {"scenario": "v1-train-0002", "itae_star": 0.5, "lost": True,
             "saturation_share": 0.1, "chatter": 0.2, "chatter_budget": None}]
    m = A.EpisodeMetrics.from_records(recs)
    assert m.scenario == ("v1-train-0001", "v1-train-0002") and m.lost.tolist() == [0, 1]
    assert m.chatter_ratio.tolist() == pytest.approx([2 / 3])


def test_carry_over_rate_counts_train_admissible_points() -> None:
    tp = TuningParams()
    good, bad = metrics([0.0] * 10), metrics([0.05] * 10)
    r = A.carry_over_rate([good, good, bad], [good, bad, good], tp)
    assert r["limit"] == {"train_admissible": 2, "also_validation": 1, "rate": 0.5}


def test_chatter_budget_scales_with_noise_and_skips_faults() -> None:
    tp = TuningParams()
    assert A.chatter_budget(named_scenario("nominal"), tp) == tp.chatter_budget
    noisy = Scenario(name="n", noise_theta_dot=4 * tp.noise_theta_dot)
    assert A.chatter_budget(noisy, tp) == pytest.approx(4 * tp.chatter_budget)
    assert math.isnan(A.chatter_budget(named_scenario("paper"), tp))


def test_rule_quantiles_are_checked() -> None:
    with pytest.raises(ParameterError, match="limit_quantile"):
        TuningParams(limit_quantile=1.5)
    with pytest.raises(ParameterError, match="seeds"):
        TuningParams(seeds=(1, 1))
