"""The fair-tuning procedure: the quick (CI) mode runs every step, the budget is the same
for every tuned controller, and an optimum on its box's edge is always reported."""

from __future__ import annotations

import math

import pytest

from baselines import tuning
from baselines.engine.rules import chatter_budget
from controllers import registry
from controllers.registry import ControllerSpec, register
from controllers.tdc import build_jin


@pytest.fixture
def narrow():
    """Jin's TDC in a box too narrow to hold its optimum (ρ ≈ 5-10): it must sit on an edge."""
    spec = register(ControllerSpec(name="jin_narrow", label="Jin (narrow box)",
                                   build=build_jin, tuning={"rho": (0.5, 0.6)},
                                   stored=lambda: {"rho": 5.0}))
    yield spec
    registry.unregister("jin_narrow")


def _on_bound(r: dict) -> set[str]:
    out = set()
    for k, (lo, hi) in r["box"].items():
        x, a, b = math.log(r["gains"][k]), math.log(lo), math.log(hi)
        if min(abs(x - a), abs(x - b)) <= tuning.BOUND_TOL * (b - a):
            out.add(k)
    return out


def test_quick_mode_runs_and_reports_every_edge_optimum(narrow) -> None:
    rep = tuning.tune_all(["hsia", "jin", "jin_narrow"], quick=True, log=lambda *_: None)
    c = rep["controllers"]
    tp = tuning.TuningParams()
    assert c["hsia"]["evaluations"] == 1 and c["hsia"]["gains"] == {}
    budget = tp.quick_population * (tp.quick_generations + 1)
    assert c["jin"]["evaluations"] == c["jin_narrow"]["evaluations"] == budget
    for r in c.values():
        assert set(r["on_bound"]) == _on_bound(r)  # never on an edge without saying so
        assert r["validation"]["n"] > 0
    md = tuning.report_markdown(rep)
    for name, r in c.items():  # the table's edge column names every edge gain
        row = md.split(f"| {registry.label(name)} |")[1].split("\n")[0]
        assert (f"| {', '.join(r['on_bound'])} |" if r["on_bound"] else "| interior |") in row


def test_edge_gains() -> None:
    box = {"a": (1.0, 100.0), "b": (1.0, 100.0)}
    assert tuning.edge_gains({"a": 100.0, "b": 10.0}, box) == ["a"]
    assert tuning.edge_gains({"a": 1.04, "b": 99.0}, box) == ["a", "b"]
    assert tuning.edge_gains({"a": 1.1, "b": 50.0}, box) == []


def test_chatter_budget_scales_with_noise_and_skips_faults() -> None:
    tp = tuning.TuningParams()
    from schonflies_env.sim.scenario import named_scenario

    quiet = named_scenario("nominal")
    assert chatter_budget(quiet, tp) == tp.chatter_budget
    noisy = tuning.tuning_scenario(tp).__class__(
        name="n", noise_theta_dot=4 * tp.noise_theta_dot)
    assert chatter_budget(noisy, tp) == pytest.approx(4 * tp.chatter_budget)
    assert math.isnan(chatter_budget(named_scenario("paper"), tp))


def test_every_tuned_controller_has_a_box_inside_its_physics() -> None:
    for name in registry.names():
        for lo, hi in registry.spec(name).box().values():
            assert 0 < lo < hi < math.inf
    assert registry.spec("hsia").box() == {}  # Table II fixes every gain
