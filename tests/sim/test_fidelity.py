"""The drive train (schonflies_env/sim/fidelity.py, docs/fidelity.md) checked by physics:
a k-period delay is an exact shift, a quantised reading lies within half a count, the
reported rate is the difference of quantised angles, friction work equals the energy the
mechanism lost; and bad fidelity input is refused, naming the field and its bound, before
anything changes."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from support import TINY

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.sim.families import ScenarioFamily
from schonflies_env.sim.fidelity import LEVEL_NAMES, Fidelity, level, resolve_fidelity
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import Scenario, named_scenario
from schonflies_env.task.episode import EpisodeBatch

STEPS = 600


def _torques(n: int = STEPS) -> np.ndarray:
    k = np.arange(n)[:, None]
    g = dyn.gravity_vector(RobotParams().perturbed(1.05, 0.1), HOME_POSE)
    return g + 0.6 * np.sin(3e-2 * k * np.array([1.0, 1.3, 0.7, 1.9]))


def _run(fid: object, tau: np.ndarray, scenario: str = "paper", sim: SimConfig | None = None):
    sc = dataclasses.replace(named_scenario(scenario), fidelity=fid)
    plant = Plant(RobotParams(), [sc], sim)
    meas = [plant.reset(HOME_POSE)[0].copy()]
    true, state, out = [plant.true[0].copy()], [plant.state[0].copy()], []
    for t in tau:
        meas.append(plant.step(t[None])[0].copy())
        true.append(plant.true[0].copy())
        state.append(plant.state[0].copy())
        out.append(plant.torque[0].copy())
        assert plant.status[0] == 0
    return np.array(meas), np.array(true), np.array(state), np.array(out)


@pytest.mark.parametrize("d", [1, 3])
def test_command_delay_is_an_exact_shift(d):
    """Delaying the command d periods equals feeding the ideal plant the command d periods
    later (zero before it): the same states bit for bit (paper fault included)."""
    tau = _torques()
    _, _, s_delay, out = _run({"command_delay": d}, tau)
    shifted = np.vstack([np.zeros((d, 4)), tau[:-d]])
    _, _, s_ideal, out_ideal = _run("ideal", shifted)
    assert np.array_equal(s_delay, s_ideal)
    assert np.array_equal(out[:, :4], np.clip(tau, -30, 30))  # the controller's command
    assert np.array_equal(out[:, 4:], out_ideal[:, 4:])  # what the actuator delivered


@pytest.mark.parametrize("d", [1, 4])
def test_measurement_delay_is_an_exact_shift(d):
    tau = _torques()
    m_delay, _, s_delay, _ = _run({"measurement_delay": d}, tau)
    m_ideal, _, s_ideal, _ = _run("ideal", tau)
    assert np.array_equal(s_delay, s_ideal)  # the plant itself is untouched
    assert np.array_equal(m_delay[d:], m_ideal[:-d])
    assert np.array_equal(m_delay[:d], np.repeat(m_ideal[:1], d, axis=0))


def test_quantised_angles_are_within_half_a_count():
    fid = Fidelity(encoder_counts=4096, gear_ratio=3.0)
    q = fid.quantum
    assert q == pytest.approx(2 * math.pi / (4096 * 3.0), rel=1e-15)
    meas, true, _, _ = _run(fid, _torques(), "paper_nofault")
    err = np.abs(meas[:, :4] - true[:, :4])
    assert err.max() <= 0.5 * q * (1 + 1e-9)
    assert err.max() > 0.3 * q  # it really quantises
    counts = meas[:, :4] / q
    assert np.abs(counts - np.round(counts)).max() < 1e-6
    # the rate is the difference of quantised angles over L (no filter: velocity_filter inf)
    L = SimConfig().sample_time
    rate = np.diff(meas[:, :4], axis=0) / L
    assert np.allclose(meas[1:, 4:], rate, rtol=0, atol=1e-9)


def test_velocity_filter_is_first_order():
    fid = Fidelity(encoder_counts=4096, velocity_filter=2000.0)
    meas, _, _, _ = _run(fid, _torques(), "paper_nofault")
    L = SimConfig().sample_time
    a = 1.0 - math.exp(-2000.0 * L)
    raw = np.diff(meas[:, :4], axis=0) / L
    vf = meas[:, 4:]
    assert np.allclose(vf[1:], vf[:-1] + a * (raw - vf[:-1]), rtol=0, atol=1e-9)


def _energy_gap(sample_time: float, fid: Fidelity) -> tuple[float, float]:
    """(E1 - E0 - (motor work - friction work), friction work) over 0.2 s without gravity:
    motor work exact under the held torque (tau . delta theta), friction work by the
    trapezoid rule on the true joint rates."""
    robot = RobotParams(g=0.0)
    sim = SimConfig(sample_time=sample_time)
    plant = Plant(robot, [Scenario(fidelity=fid)], sim)
    plant.reset(HOME_POSE, np.array([0.1, -0.05, 0.08, 0.9]))
    e0 = float(dyn.kinetic_energy(robot, plant.pose[0], plant.pose_dot[0]))
    wm = wf = 0.0
    th, thd = plant.true[0, :4].copy(), plant.true[0, 4:].copy()
    fr = fid.coulomb, fid.static, fid.viscous, fid.stribeck_velocity, fid.friction_width

    def friction(v):
        fc, fs, fv, vs, eps = fr
        return fv * v + (fc + (fs - fc) / (1.0 + (v / vs) ** 2)) * v / np.sqrt(v * v + eps**2)

    n = int(round(0.2 / sample_time))
    for k in range(n):
        tau = 0.3 * np.sin(np.array([5.0, 7.0, 3.0, 11.0]) * k * sample_time)
        plant.step(tau[None])
        th1, thd1 = plant.true[0, :4], plant.true[0, 4:]
        wm += tau @ (th1 - th)
        wf += 0.5 * (friction(thd) @ thd + friction(thd1) @ thd1) * sample_time
        th, thd = th1.copy(), thd1.copy()
    assert plant.status[0] == 0
    e1 = float(dyn.kinetic_energy(robot, plant.pose[0], plant.pose_dot[0]))
    return (e1 - e0) - (wm - wf), wf


def test_friction_work_equals_the_lost_energy():
    """dE = W_motor - W_friction; the residual is the trapezoid rule's, O(L^2): it falls
    about 4x when L halves and is a small fraction of the friction work."""
    fid = Fidelity(coulomb=0.5, static=0.61, viscous=0.225, friction_width=0.005)
    gap1, wf = _energy_gap(2e-4, fid)
    gap2, _ = _energy_gap(1e-4, fid)
    assert wf > 1e-3  # friction did real work
    assert abs(gap1) <= 2e-5 * wf, (gap1, wf)  # measured 6.3e-6
    assert abs(gap2) < abs(gap1) / 2.5, (gap1, gap2)


def test_levels_and_plain_data():
    assert level("ideal").is_ideal and Fidelity().is_ideal
    for name in LEVEL_NAMES[1:]:
        f = level(name)
        assert not f.is_ideal and f.name == name
        d = json.loads(json.dumps(f.to_dict()))
        assert resolve_fidelity(d) == f
        sc = Scenario(fidelity=name)
        assert Scenario.from_json(sc.to_json()) == sc
    worn, ind = level("worn"), level("industrial")
    assert worn.coulomb > ind.coulomb and worn.torque_bandwidth < ind.torque_bandwidth
    assert worn.command_delay > ind.command_delay
    custom = resolve_fidelity({"level": "industrial", "coulomb": 0.3})
    assert custom.coulomb == 0.3 and custom.gear_ratio == ind.gear_ratio
    assert "fidelity" not in Scenario().to_dict()  # ideal scenarios' data is unchanged


def test_a_family_draws_the_drive_train():
    fam = ScenarioFamily.from_dict({"family": "dr", "fidelity": {
        "level": "industrial", "coulomb": [0.2, 0.6], "static": [0.6, 0.9],
        "command_delay": [0, 2]}})
    rng = np.random.default_rng(0)
    draws = [fam.draw(rng) for _ in range(20)]
    c = [s.fidelity.coulomb for s in draws]
    assert 0.2 <= min(c) < max(c) <= 0.6
    assert {s.fidelity.command_delay for s in draws} <= {0, 1, 2}
    assert len({s.name for s in draws}) == 20
    # a family without a fidelity draws exactly what it drew before
    a, b = ScenarioFamily(), ScenarioFamily.from_dict({"family": "random"})
    assert a.draw(np.random.default_rng(3)) == b.draw(np.random.default_rng(3))
    with pytest.raises(ScenarioError, match="static range"):
        ScenarioFamily.from_dict({"family": "x", "fidelity": {"coulomb": [0.2, 1.0],
                                                              "static": [0.5, 1.2]}})


@pytest.mark.parametrize("spec, match", [
    ({"coulomb": -0.1}, r"fidelity\.coulomb must lie in \[0, 15\]"),
    ({"viscous": -1.0}, r"fidelity\.viscous must lie in \[0, 10\]"),
    ({"torque_bandwidth": 0.0}, r"fidelity\.torque_bandwidth must lie in \(0, inf\]"),
    ({"velocity_filter": -5.0}, r"fidelity\.velocity_filter must lie in \(0, inf\]"),
    ({"command_delay": 26}, r"fidelity\.command_delay must lie in \[0, 25\]"),
    ({"measurement_delay": 1.5}, r"fidelity\.measurement_delay must be an integer"),
    ({"coulomb": 1.0, "static": 0.5}, r"fidelity\.static must lie in \[1, 15\]"),
    ({"gear_efficiency": 0.0}, r"fidelity\.gear_efficiency must lie in \[0\.3, 1\]"),
    ({"encoder_counts": -1}, r"fidelity\.encoder_counts must lie in \[0, "),
    ({"colomb": 1.0}, r"unknown fidelity keys \['colomb'\]"),
    ("best", r"unknown fidelity level 'best'; levels: ideal, industrial, worn"),
    (3, r"fidelity must be a level name"),
])
def test_bad_fidelity_names_the_field_and_bound(spec, match):
    with pytest.raises(ScenarioError, match=match):
        resolve_fidelity(spec)


def test_stiff_friction_is_refused_with_the_width_it_needs():
    fid = Fidelity(coulomb=2.0, static=2.5, friction_width=1e-4)
    with pytest.raises(ScenarioError, match=r"fidelity\.friction_width must be >= 0\.0"):
        Plant(RobotParams(), [Scenario(fidelity=fid)])


def test_bad_fidelity_changes_nothing():
    """A delay longer than the episode, or any bad drive, fails before anything is set."""
    with pytest.raises(ScenarioError, match=r"command_delay must be shorter than the episode"):
        EpisodeBatch([Scenario()], trajectory=dataclasses.replace(TINY, dwell_end=0.0,
                                                                  motion_time=0.002,
                                                                  dwell_start=0.0),
                     fidelity={"command_delay": 20})
    batch = EpisodeBatch([Scenario(), Scenario()], trajectory=TINY)
    batch.reset()
    before = (batch.plant.params.copy(), batch.plant.js.copy(), list(batch.scenarios))
    stiff = Scenario(fidelity=Fidelity(coulomb=2.0, static=2.5, friction_width=1e-4))
    with pytest.raises(ScenarioError, match="friction_width"):
        batch.reset(scenarios=[Scenario(fidelity="worn"), stiff])
    assert np.array_equal(batch.plant.params, before[0])
    assert np.array_equal(batch.plant.js, before[1]) and batch.scenarios == before[2]
    with pytest.raises(ScenarioError, match="unknown fidelity level"):
        EpisodeBatch([Scenario()], trajectory=TINY, fidelity="perfect")
