"""The validation layer: every malformed input a named error, batch shapes broadcast or
refused before any kernel runs, numpy scalars welcome (property-based where it pays)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controllers.params import (
    CTCParams,
    FDIDesignParams,
    FDIParams,
    JinParams,
    SMCParams,
    TDEControlParams,
)
from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ParameterError, ScenarioError
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import Scenario, resolve_scenario
from schonflies_env.task.trajectory import TrajectoryConfig

P = RobotParams()


def fast(n: int) -> settings:
    """n generated cases, no per-case deadline (the first call compiles kernels)."""
    return settings(max_examples=n, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# Values that are never a real finite number.
NOT_REAL = st.one_of(st.booleans(), st.none(), st.text(max_size=5),
                     st.complex_numbers(allow_nan=False, allow_infinity=False),
                     st.just(float("nan")), st.just(float("inf")), st.just(10**400),
                     st.lists(st.floats(), max_size=2), st.just(np.bool_(True)))
ANY_VALUE = st.one_of(NOT_REAL, st.floats(), st.integers(-10**30, 10**30),
                      st.floats(0.01, 2.0).map(np.float32))


# --------------------------------------------------------------------------------------
# parameter classes
# --------------------------------------------------------------------------------------
PARAM_CLASSES = (RobotParams, SimConfig, TrajectoryConfig, TDEControlParams, JinParams,
                 SMCParams, CTCParams, FDIParams, FDIDesignParams)


@pytest.mark.parametrize("cls", PARAM_CLASSES, ids=lambda c: c.__name__)
@fast(150)
@given(data=st.data())
def test_parameter_classes_refuse_anything_but_real_numbers(cls, data) -> None:
    fields = [f.name for f in dataclasses.fields(cls)
              if isinstance(getattr(cls(), f.name), float)]
    name = data.draw(st.sampled_from(fields))
    value = data.draw(ANY_VALUE)
    try:
        obj = cls(**{name: value})
    except ParameterError as exc:
        assert name in str(exc) or "Eq." in str(exc) or "rho" in str(exc)
        return
    assert V.is_real_scalar(value)
    assert np.isfinite(float(value)) or name == "rho_max"  # inf: no cap
    assert isinstance(getattr(obj, name), float)


@pytest.mark.parametrize("kw", [{"substeps": True}, {"substeps": 10**400}, {"substeps": 2.0},
                                {"tau_max": "30"}, {"sample_time": None},
                                {"sample_time": complex(1e-4, 1)}])
def test_sim_config_repros(kw) -> None:
    with pytest.raises(ParameterError, match="SimConfig"):
        SimConfig(**kw)


def test_numpy_scalars_are_welcome() -> None:
    assert SimConfig(tau_max=np.float32(20.0), substeps=np.int64(2)).substeps == 2
    assert RobotParams(l1=np.float64(0.2)) == RobotParams()
    assert CTCParams(omega_n=np.float32(20.0)).omega_n == 20.0
    assert TrajectoryConfig(motion_time=np.float32(0.5)).motion_time == 0.5


# --------------------------------------------------------------------------------------
# scenarios and faults
# --------------------------------------------------------------------------------------
SCENARIO_REPROS = [
    ({"faults": None}, "faults"), ({"wrench": 5}, "wrench"), ({"seed": "abc"}, "seed"),
    ({"seed": -1, "noise_theta": 1e-5}, "seed"),
    ({"faults": [{"actuator": float("inf"), "kind": "bias"}]}, "actuator"),
    ({"faults": [{"actuator": "one", "kind": "bias"}]}, "actuator"),
    ({"faults": [{"actuator": 2.0, "kind": "bias"}]}, "actuator"),
    ({"faults": [{"actuator": 1, "kind": ["bias"]}]}, "kind"),
    ({"faults": {"actuator": 1, "kind": "bias"}}, "faults must be a list"),
    ({"mass_scale": 1e300}, "mass_scale"), ({"noise_theta_dot": 1e300}, "noise_theta_dot"),
    ({"wrench": [1e7, 0, 0, 0]}, r"wrench\[0\]"), ({"wrench": ["1", 0, 0, 0]}, r"wrench\[0\]"),
    ({"name": 123}, "name"), ({"payload": 10**400}, "payload"), ({"seed": 10**400}, "seed"),
    ({"mass_scale": True}, "mass_scale"), ({"bogus": 1}, "unknown"),
    ({"faults": [{"actuator": 1}]}, "missing"),
    ({"faults": [{"actuator": 1, "kind": "bias", "magnitude": 1e9}]}, "magnitude"),
]


@pytest.mark.parametrize("spec,field", SCENARIO_REPROS, ids=[str(i) for i in range(20)])
def test_scenario_repros_are_scenario_errors(spec, field) -> None:
    with pytest.raises(ScenarioError, match=field):
        resolve_scenario(spec)


def test_broken_scenario_files(tmp_path: Path) -> None:
    bad_utf8 = tmp_path / "bad.json"
    bad_utf8.write_bytes(b'{"name": "\xff\xfe"}')
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 100_000)
    huge = tmp_path / "huge.json"
    huge.write_text('{"seed": ' + "9" * 5000 + "}")
    for path, msg in ((bad_utf8, "UTF-8"), (deep, "nested|JSON"), (huge, "value|seed"),
                      ("x" * 5000 + ".json", "cannot read|does not exist"),
                      (tmp_path, "cannot read")):
        with pytest.raises(ScenarioError, match=msg):
            Scenario.load(path)
    utf8 = tmp_path / "ok.json"
    utf8.write_bytes('{"name": "Schönflies ✓"}'.encode())
    assert resolve_scenario(str(utf8)).name == "Schönflies ✓"


JSON = st.recursive(st.none() | st.booleans() | st.floats() | st.integers() | st.text(max_size=4),
                    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c,
                                                                        max_size=3),
                    max_leaves=8)
SC_KEYS = ["name", "faults", "mass_scale", "payload", "wrench", "noise_theta",
           "noise_theta_dot", "seed"]
FAULT_KEYS = ["actuator", "kind", "onset", "magnitude", "rate", "period", "duty"]
FAULT = st.fixed_dictionaries(
    {"actuator": st.integers(-1, 4) | JSON,
     "kind": st.sampled_from(["bias", "stuck", "drift", "intermittent", "paper",
                              "loss_of_effectiveness", "gremlin"]) | JSON},
    optional={k: st.floats(-1e3, 1e3) | JSON for k in FAULT_KEYS[2:]})
SCENARIO = st.fixed_dictionaries(
    {}, optional={"name": st.text(max_size=8) | JSON, "faults": st.lists(FAULT, max_size=5) | JSON,
                  "mass_scale": st.floats(0, 20) | JSON, "payload": st.floats(-1, 10) | JSON,
                  "wrench": st.lists(st.floats(-200, 200), min_size=3, max_size=5) | JSON,
                  "noise_theta": st.floats(0, 0.1) | JSON, "seed": st.integers(-5, 2**64) | JSON})


@fast(1500)
@given(spec=SCENARIO)
def test_scenario_dicts_resolve_or_raise_scenario_error(spec) -> None:
    try:
        sc = resolve_scenario(spec)
    except ScenarioError as exc:
        assert str(exc)
        return
    assert Scenario.from_json(sc.to_json()) == sc  # a valid one round-trips


@fast(500)
@given(text=st.one_of(SCENARIO.map(json.dumps), st.binary(max_size=40), st.text(max_size=40)))
def test_scenario_json_text_resolves_or_raises_scenario_error(text) -> None:
    try:
        Scenario.from_json(text)
    except ScenarioError:
        pass


# --------------------------------------------------------------------------------------
# batch kinematics / dynamics API
# --------------------------------------------------------------------------------------
LEAD = st.sampled_from([(), (1,), (3,), (2, 3), (1, 3), (2, 1), (2,)])


def _poses(lead: tuple, rng: np.random.Generator) -> np.ndarray:
    return HOME_POSE + rng.uniform(-0.02, 0.02, (*lead, 4))


def _rows(a: np.ndarray, lead: tuple) -> np.ndarray:
    return np.broadcast_to(a, (*lead, 4)).reshape(-1, 4)


@fast(200)
@given(leads=st.tuples(LEAD, LEAD, LEAD), seed=st.integers(0, 2**16))
def test_forward_dynamics_broadcasts_or_refuses(leads, seed) -> None:
    rng = np.random.default_rng(seed)
    X, Xd, tau = _poses(leads[0], rng), rng.normal(0, 0.1, (*leads[1], 4)), \
        rng.normal(0, 1, (*leads[2], 4))
    try:
        lead = np.broadcast_shapes(*(lp for lp in leads))
    except ValueError:
        with pytest.raises(ValueError, match="broadcast"):
            dyn.forward_dynamics(P, X, Xd, tau)
        return
    Xdd, thdd = dyn.forward_dynamics(P, X, Xd, tau)
    assert Xdd.shape == thdd.shape == (*lead, 4)
    ref = dyn.forward_dynamics(P, _rows(X, lead), _rows(Xd, lead), _rows(tau, lead))[0]
    np.testing.assert_array_equal(Xdd.reshape(-1, 4), ref)


@fast(200)
@given(leads=st.tuples(LEAD, LEAD, LEAD), seed=st.integers(0, 2**16))
def test_joint_model_and_energy_broadcast_or_refuse(leads, seed) -> None:
    rng = np.random.default_rng(seed)
    X = _poses(leads[0], rng)
    th = kin.inverse_kinematics(P, X)
    thd = rng.normal(0, 0.1, (*leads[1], 4))
    guess = _poses(leads[2], rng)
    try:
        lead = np.broadcast_shapes(leads[0], leads[1], leads[2])
    except ValueError:
        with pytest.raises(ValueError, match="broadcast"):
            dyn.joint_space_model(P, th, thd, guess)
        return
    out = dyn.joint_space_model(P, th, thd, guess)
    assert out["M"].shape == (*lead, 4, 4) and out["status"].shape == lead
    lead2 = np.broadcast_shapes(leads[0], leads[1])
    assert dyn.kinetic_energy(P, X, thd).shape == lead2
    assert dyn.inverse_dynamics(P, X, thd, thd).shape == (*lead2, 4)
    assert kin.joint_velocity(P, X, thd).shape == (*lead2, 4)


@pytest.mark.parametrize("bad", [np.array(["a"] * 4), np.ones(4, complex), np.ones(4, bool),
                                 np.ma.masked_array(np.ones(4)), [[0.0], 0, 0, 0],
                                 [10**400, 0, 0, 0], np.full(4, np.nan), np.ones(3)])
def test_batch_api_refuses_bad_arrays(bad) -> None:
    with pytest.raises(ValueError):
        dyn.forward_dynamics(P, HOME_POSE, bad, np.zeros(4))
    with pytest.raises(ValueError):
        kin.inverse_kinematics(P, bad)


def test_mismatched_batch_shapes_read_no_garbage() -> None:
    X = np.array([[0, 0, .75, .9], [.05, .02, .72, 1.], [-.1, 0, .78, .8]])
    a = dyn.forward_dynamics(P, X, np.array([.1, -.2, .05, .3]), np.array([1., -2, .5, 3]))[1]
    b = dyn.forward_dynamics(P, X, np.tile([.1, -.2, .05, .3], (3, 1)),
                             np.tile([1., -2, .5, 3], (3, 1)))[1]
    np.testing.assert_array_equal(a, b)
    th = kin.inverse_kinematics(P, HOME_POSE)
    assert dyn.joint_space_model(P, th, np.zeros(4), HOME_POSE)["M"].shape == (4, 4)
    assert dyn.kinetic_energy(P, X, np.ones(4) * 0.1).shape == (3,)


def test_plant_refuses_a_wrong_config_at_construction() -> None:
    with pytest.raises(TypeError, match="config"):
        Plant(P, [resolve_scenario("paper")], config={"tau_max": 30.0})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="nominal"):
        Plant("robot", [resolve_scenario("paper")])  # type: ignore[arg-type]
