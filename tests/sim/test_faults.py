"""Faults (Eqs. 26-27, 44) and scenarios as data."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import HOME_POSE, PAPER_FAULT_ONSET, PAPER_FAULT_RATE, RobotParams
from schonflies_env.sim.faults import FAULT_KINDS, Fault, delivered_torque, paper_faults
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import (
    Scenario,
    named_scenario,
    random_scenario,
    resolve_scenario,
)

TH = np.array([0.3, -0.2, 0.5, 0.1])
THD = np.array([0.7, -1.1, 0.4, -0.9])
TAU = np.array([1.5, -2.0, 4.0, -3.0])


def eq44(th, thd, tau):
    """Eq. 44 written out from the paper, independently of the kernel."""
    t1, t2, t3, _ = th
    d1, _, d3, d4 = thd
    return np.array([
        2 * t2**2 + 5 * d1 * t3 + 14 * math.sin(d3),
        20 * t1**2 + 15 * d3 + 14 * math.cos(t1),
        0.3 * tau[2] + 6 * math.cos(d3),
        0.3 * tau[3] + 6 * math.cos(d4),
    ])


@pytest.mark.parametrize("t", [0.0, 1.49, 1.5, 1.6, 2.0, 3.5])
def test_paper_fault_is_eq44_with_the_profile_of_eq27(t):
    nu = 0.0 if t < PAPER_FAULT_ONSET else 1.0 - math.exp(-PAPER_FAULT_RATE *
                                                           (t - PAPER_FAULT_ONSET))
    got = delivered_torque(paper_faults(), t, TAU, TH, THD)
    assert np.allclose(got, TAU - nu * eq44(TH, THD, TAU), rtol=0, atol=1e-13)


def test_each_fault_kind_changes_the_torque_as_documented():
    onset, t = 0.5, 0.8
    dt = t - onset
    cases = {
        "bias": (Fault(0, "bias", onset, 2.0, rate=5.0), TAU[0] + (1 - math.exp(-5 * dt)) * 2.0),
        "loss_of_effectiveness": (Fault(0, "loss_of_effectiveness", onset, 0.4),
                                  0.6 * TAU[0]),
        "stuck": (Fault(0, "stuck", onset, -1.0), -1.0),
        "drift": (Fault(0, "drift", onset, 3.0), TAU[0] + 3.0 * dt),
        "intermittent_on": (Fault(0, "intermittent", onset, 2.5, period=0.2, duty=0.6),
                            TAU[0] + 2.5),  # phase 0.3 mod 0.2 = 0.1 < 0.12
        "intermittent_off": (Fault(0, "intermittent", onset, 2.5, period=0.2, duty=0.4),
                             TAU[0]),  # 0.1 >= 0.08
    }
    for name, (f, expected) in cases.items():
        got = delivered_torque([f], t, TAU, TH, THD)
        assert got[0] == pytest.approx(expected, abs=1e-12), name
        assert np.array_equal(got[1:], TAU[1:]), name
        before = delivered_torque([f], onset - 1e-9, TAU, TH, THD)
        assert np.array_equal(before, TAU), name


@pytest.mark.slow
def test_the_plant_delivers_the_faulty_torque():
    f = Fault(2, "bias", onset=0.0, magnitude=1.25)
    plant = Plant(RobotParams(), [Scenario(faults=(f,))])
    plant.reset(HOME_POSE)
    plant.step(TAU[None])
    assert np.array_equal(plant.torque[0, :4], TAU)
    assert plant.torque[0, 6] == pytest.approx(TAU[2] + 1.25)
    assert np.array_equal(plant.torque[0, [4, 5, 7]], TAU[[0, 1, 3]])


def test_scenarios_round_trip_through_json(tmp_path):
    rng = np.random.default_rng(0)
    scs = [named_scenario(n) for n in ("paper", "paper_nofault", "nominal")]
    scs += [random_scenario(rng) for _ in range(20)]
    for sc in scs:
        back = Scenario.from_json(sc.to_json())
        assert back == sc
        path = tmp_path / "s.json"
        sc.save(path)
        assert resolve_scenario(str(path)) == sc
    kinds = {f.kind for sc in scs for f in sc.faults}
    assert len(kinds) >= 4  # the random draw covers the taxonomy


def test_random_scenarios_are_reproducible():
    a = random_scenario(np.random.default_rng(42))
    b = random_scenario(np.random.default_rng(42))
    assert a == b


def test_unknown_fault_type_is_rejected():
    with pytest.raises(ScenarioError, match="unknown fault type"):
        Fault(0, "gremlin")
    with pytest.raises(ScenarioError, match="unknown fault type"):
        Scenario.from_dict({"faults": [{"actuator": 1, "kind": "gremlin"}]})
    assert "gremlin" not in FAULT_KINDS


@pytest.mark.parametrize("text", ["{not json", "[1, 2]", '{"mass_scale": -1}',
                                  '{"faults": [{"actuator": 7, "kind": "bias"}]}',
                                  '{"faults": [{"actuator": 1, "kind": "bias", "size": 1}]}',
                                  '{"faults": [{"actuator": 0, "kind": "bias"}]}',
                                  '{"faults": [{"actuator": 1, "kind": "bias", "period": 1}]}',
                                  '{"faults": [{"actuator": 1, "actuator_index": 0, '
                                  '"kind": "bias"}]}',
                                  '{"colour": "red"}', '{"noise_theta": "loud"}',
                                  '{"wrench": [1, 2]}'])
def test_malformed_scenarios_are_rejected(text, tmp_path):
    with pytest.raises(ScenarioError):
        Scenario.from_json(text)
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(ScenarioError):
        Scenario.load(p)


def test_missing_file_and_unknown_name():
    with pytest.raises(ScenarioError, match="does not exist"):
        resolve_scenario("/nonexistent/scenario.json")
    with pytest.raises(ScenarioError, match="unknown scenario"):
        resolve_scenario("papr")


def test_two_faults_on_one_actuator_are_rejected():
    with pytest.raises(ScenarioError, match="one fault per actuator"):
        Scenario(faults=(Fault(1, "bias"), Fault(1, "drift")))


def test_a_bad_scenario_leaves_the_plant_unchanged():
    plant = Plant(RobotParams(), [Scenario()])
    plant.reset(HOME_POSE)
    before = plant.faults.copy(), plant.params.copy()
    with pytest.raises(TypeError):
        plant.set_scenario(0, json.dumps({"faults": []}))  # type: ignore[arg-type]
    assert np.array_equal(plant.faults, before[0]) and np.array_equal(plant.params, before[1])


def test_actuators_are_1_based_in_dicts_and_0_based_in_python():
    """a1..a4 = "actuator": 1..4 in dicts/JSON; Fault.actuator is the array index 0..3; the
    0-based index is accepted only under its own key."""
    f = Fault.from_dict({"actuator": 1, "kind": "bias", "magnitude": 2.0})
    assert f.actuator == 0 and f.label == "a1"
    assert f.to_dict()["actuator"] == 1
    assert Fault.from_dict({"actuator_index": 3, "kind": "drift"}) == Fault(3, "drift")
    assert Fault.from_dict({"actuator": 4, "kind": "drift"}) == Fault(3, "drift")
    with pytest.raises(ScenarioError, match="actuator_index"):
        Fault.from_dict({"actuator": 0, "kind": "bias"})
    with pytest.raises(ScenarioError, match="not both"):
        Fault.from_dict({"actuator": 1, "actuator_index": 0, "kind": "bias"})
    with pytest.raises(ScenarioError, match="actuator"):
        Fault.from_dict({"actuator_index": 4, "kind": "bias"})
    sc = Scenario(faults=(Fault(2, "stuck", magnitude=1.0),))
    assert Scenario.from_json(sc.to_json()) == sc
    assert json.loads(sc.to_json())["faults"][0]["actuator"] == 3


@pytest.mark.parametrize("kind", sorted(FAULT_KINDS))
def test_fault_dicts_hold_only_their_own_fields(kind):
    from schonflies_env.sim.faults import FAULT_FIELDS

    f = Fault(1, kind, onset=0.5, magnitude=0.5, rate=3.0, period=0.2, duty=0.3)
    d = f.to_dict()
    assert set(d) == {"actuator", "kind", *FAULT_FIELDS[kind]}
    assert Fault.from_dict(d) == f
    # unused parameters are the defaults, so equal faults are equal objects
    assert f == Fault(1, kind, onset=0.5, magnitude=0.5, **{
        k: v for k, v in {"rate": 3.0, "period": 0.2, "duty": 0.3}.items()
        if k in FAULT_FIELDS[kind]})
    assert "period" not in Fault(0, "bias").to_dict()
    assert "rate" not in Fault(0, "drift").to_dict()
