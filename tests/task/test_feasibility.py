"""The feasibility rule (schonflies_env/task/feasibility.py), checked by physics: the plant,
driven open loop by the rule's command, follows the reference when the rule says it can and
cannot when the rule says it cannot."""

from __future__ import annotations

import numpy as np
import pytest
from support import SHORT

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.faults import Fault, delivered_torque
from schonflies_env.sim.plant import Plant
from schonflies_env.sim.scenario import Scenario, named_scenario, random_scenario
from schonflies_env.task.feasibility import (
    FEASIBILITY_MARGIN,
    feasibility,
    required_command,
    required_torque,
)

NOM = RobotParams()
SIM = SimConfig()


def open_loop(sc: Scenario, hold: str = "sample") -> tuple[np.ndarray, np.ndarray]:
    """max_i |Θ_i − Θ_d,i| at every sample when the plant is fed the rule's command c(t_k)
    from the reference's start (``hold="sample"``: c from τ_req(t_k), what the rule checks;
    ``"mean"``: c from ½(τ_req(t_k) + τ_req(t_k+1)), the period's mean to second order)."""
    t, tau, ref = required_torque(sc, NOM, SHORT, SIM)
    if hold == "mean":
        tau = np.vstack([0.5 * (tau[:-1] + tau[1:]), tau[-1:]])
    c, _ = required_command(sc, t, tau, ref)
    plant = Plant(NOM, [sc], SIM)
    plant.reset(ref["X"][0])
    err = np.zeros(len(t))
    for k in range(len(t) - 1):
        plant.step(c[k:k + 1])
        err[k + 1] = np.abs(plant.true[0, :4] - ref["theta_d"][k + 1]).max()
    return err, c


def zoh_bound(sc: Scenario) -> float:
    """Error bound of the sample-and-hold feed-forward.  Holding τ(t_k) over [t_k, t_k+L]
    instead of τ(t) leaves a torque error of mean ≈ −½ L τ̇ per period; integrated once it is
    a velocity error ½ L M⁻¹ (τ(t) − τ(0)), integrated again a position error of at most
    ½ L T max|τ − τ(0)| / λ_min(M) over the run's duration T (|·|: 2-norm, which bounds
    the joint error's max-norm)."""
    t, tau, ref = required_torque(sc, NOM, SHORT, SIM)
    lam = np.linalg.eigvalsh(dyn.mass_matrix(sc.plant_params(NOM), ref["X"])).min()
    dtau = np.linalg.norm(tau - tau[0], axis=1).max()
    return 0.5 * SIM.sample_time * SHORT.duration * dtau / lam


def test_affine_torque_basis_equals_inverse_dynamics() -> None:
    """required_torque (affine in mass scale and payload) = dynamics.inverse_dynamics."""
    for seed in range(5):
        sc = random_scenario(np.random.default_rng(seed))
        t, tau, ref = required_torque(sc, NOM, SHORT, SIM)
        direct = dyn.inverse_dynamics(sc.plant_params(NOM), ref["X"], ref["Xd"],
                                      ref["theta_ddot_d"],
                                      np.broadcast_to(sc.wrench, ref["X"].shape))
        assert np.abs(tau - direct).max() <= 1e-12 * max(1.0, np.abs(direct).max())


@pytest.mark.parametrize("sc", [named_scenario("nominal"), named_scenario("paper_nofault"),
                                Scenario(mass_scale=1.1, payload=0.2, wrench=(1, -0.5, 0.7, 0))],
                         ids=["nominal", "paper_nofault", "wrench"])
def test_fault_free_required_torque_is_what_the_plant_needs(sc: Scenario) -> None:
    """(a) τ_req fed open loop keeps the plant on the reference: within the ZOH bound
    (measured 4.7e-4 rad against a bound of ~1e-2), and to < 5e-6 rad (measured 7e-7 to
    1.1e-6) with the period-mean hold, the second-order ZOH/RK4 residue: no dynamics
    mismatch is left."""
    assert feasibility(sc, NOM, SHORT, SIM).recoverable
    err, _ = open_loop(sc)
    assert err.max() <= zoh_bound(sc)
    err_mean, _ = open_loop(sc, "mean")
    assert err_mean.max() < 5e-6


FEASIBLE = [
    Fault(1, "bias", onset=0.1, magnitude=5.0, rate=20.0),
    Fault(0, "bias", onset=0.12, magnitude=-20.0, rate=0.0),
    Fault(2, "loss_of_effectiveness", onset=0.1, magnitude=0.6, rate=10.0),
    Fault(3, "drift", onset=0.1, magnitude=-6.0),
    Fault(1, "intermittent", onset=0.1, magnitude=8.0, period=0.05, duty=0.5),
    Fault(0, "paper", onset=0.1, rate=10.0),
    # Eq. 44's φ₂ has 15 θ̇₃: on this 0.3 s motion the full φ₂ needs 1.9 τ_max; 0.3 φ₂ fits.
    Fault(1, "paper", onset=0.1, magnitude=0.3, rate=10.0),
]
# Eq. 44 on a3/a4 is left to test_inverse_matches_the_kernel_fault_map: its φ = 0.3 τ +
# 6 cos θ̇ makes the delivered torque grow with the joint rate (∂/∂θ̇ = +6 ν sin θ̇, an
# anti-damping of up to 6 N m s/rad against M's smallest eigenvalue 0.03 kg m²), so open
# loop any O(L²) rate error grows (to 0.04 rad in 0.3 s here): the inverse exists, keeping
# the robot on it needs feedback.


@pytest.mark.parametrize("fault", FEASIBLE, ids=lambda f: f"{f.kind}-a{f.actuator + 1}")
def test_feasible_fault_inverse_keeps_the_plant_on_the_reference(fault: Fault) -> None:
    """(b) a fault rated recoverable: the rule's inverse command keeps the error at the
    fault-free level (the delivered torque is τ_req), for every kind's inverse."""
    sc = Scenario(faults=(fault,))
    res = feasibility(sc, NOM, SHORT, SIM)
    assert res.recoverable, res
    if fault.kind != "paper":
        err, _ = open_loop(sc)
        assert err.max() <= zoh_bound(sc)
    # Eq. 44's φ depends on the true state (15 θ̇₃, 6 cos θ̇ᵢ): the sample hold's velocity
    # error (½ L M⁻¹ Δτ ~ 1e-2 rad/s) changes the delivered torque and, open loop, grows
    # (0.12 rad for a3/a4 here); the period-mean hold leaves O(L²) and checks the inverse.
    err_mean, _ = open_loop(sc, "mean")
    assert err_mean.max() < 5e-6


def test_inverse_matches_the_kernel_fault_map() -> None:
    """delivered(c) = τ_req sample by sample, through the plant's own fault kernel."""
    faults = (Fault(0, "paper", onset=0.1), Fault(1, "loss_of_effectiveness", onset=0.1,
                                                  magnitude=0.4, rate=5.0),
              Fault(2, "paper", onset=0.1, rate=0.0), Fault(3, "paper", onset=0.12, rate=10.0))
    sc2 = Scenario(faults=(Fault(0, "intermittent", onset=0.1, magnitude=3.0, period=0.02),
                           Fault(1, "paper", onset=0.1, magnitude=0.3),
                           Fault(2, "drift", onset=0.1, magnitude=4.0),
                           Fault(3, "bias", onset=0.1, magnitude=-7.0, rate=3.0)))
    for sc in (Scenario(faults=faults), sc2):
        t, tau, ref = required_torque(sc, NOM, SHORT, SIM)
        c, _ = required_command(sc, t, tau, ref)
        for k in range(0, len(t), 7):
            d = delivered_torque(sc.faults, t[k], c[k], ref["theta_d"][k],
                                 ref["theta_dot_d"][k])
            np.testing.assert_allclose(d, tau[k], atol=1e-12)


def test_infeasible_bias_cannot_be_tracked() -> None:
    """(b) a bias beyond the limit: rated unrecoverable at its onset, and the clipped
    command (what the saturation delivers) loses the reference (error > 0.05 rad, 250x the
    feasible runs)."""
    sc = Scenario(faults=(Fault(1, "bias", onset=0.1, magnitude=35.0, rate=0.0),))
    res = feasibility(sc, NOM, SHORT, SIM)
    assert not res.recoverable and res.reason == "limit" and res.limiting_actuator == 1
    assert res.first_infeasible_time == pytest.approx(0.1, abs=SIM.sample_time)
    assert res.peak_ratio[1] > 1.0
    err, c = open_loop(sc)
    assert np.abs(c).max() > SIM.tau_max  # the plant clips it
    assert err.max() > 0.05


def test_bias_at_the_margin() -> None:
    """The verdict flips where |τ_req − b| crosses τ_max (1 − margin)."""
    t, tau, _ = required_torque(Scenario(), NOM, SHORT, SIM)
    limit = SIM.tau_max * (1 - FEASIBILITY_MARGIN)
    hi = limit + tau[:-1, 1].min()  # c = τ − b reaches −limit where τ is smallest
    for scale, ok in ((0.999, True), (1.001, False)):
        sc = Scenario(faults=(Fault(1, "bias", onset=0.0, magnitude=scale * hi),))
        assert feasibility(sc, NOM, SHORT, SIM).recoverable is ok


@pytest.mark.parametrize("rate", [0.0, 0.5, 30.0])
@pytest.mark.parametrize("mag", [-3.0, 0.0, 1.5])
def test_stuck_actuator_is_unrecoverable(rate: float, mag: float) -> None:
    """(c) a stuck actuator is rated unrecoverable whatever its rate and torque."""
    sc = Scenario(faults=(Fault(2, "stuck", onset=0.1, magnitude=mag, rate=rate),))
    res = feasibility(sc, NOM, SHORT, SIM)
    assert not res.recoverable and res.reason == "stuck"
    assert res.first_infeasible_time is not None and res.first_infeasible_time >= 0.1
    if rate == 0.0:
        assert res.peak_ratio[2] == np.inf  # no command delivers τ_req once ν = 1


def test_total_loss_of_effectiveness_has_no_inverse() -> None:
    sc = Scenario(faults=(Fault(0, "loss_of_effectiveness", onset=0.1, magnitude=1.0),))
    res = feasibility(sc, NOM, SHORT, SIM)
    assert not res.recoverable and res.reason == "no-inverse"


def test_paper_scenario_verdict() -> None:
    """(c) Eq. 44 on the default path with the paper's uncertainty: recoverable; actuator 2
    needs the most, 0.64 τ_max = 19.3 N m (docs/paper.md §Torque limit: φ₂ reaches 21 N m,
    ANFITSM-TDE's command peaks at 19.4 N m)."""
    res = feasibility(named_scenario("paper"))
    assert res.recoverable and res.reason == "ok"
    assert res.limiting_actuator == 1
    assert 0.60 < res.peak_ratio[1] < 0.70
    # Without headroom for feedback it is still feasible; at 40 % margin it is not.
    assert feasibility(named_scenario("paper"), margin=0.0).recoverable
    assert not feasibility(named_scenario("paper"), margin=0.4).recoverable


def test_margin_covers_fault_free_feedback() -> None:
    """FEASIBILITY_MARGIN's measurement: on fault-free runs of the default path, what every
    analytic controller commands beyond the exact feed-forward, max_t |τ_cmd − τ_req| / τ_max,
    stays below the margin (measured 0.071 for the TDE laws, at t = 0; 0.010 SMC/CTC)."""
    from baselines.rollout import Row, rollout
    from controllers import make_controller, names

    ctrls = {n: make_controller(n) for n in names()}
    rows = [Row(n, named_scenario(s), 0, s) for n in ctrls for s in ("nominal", "paper_nofault")]
    log = rollout(ctrls, rows, record=("torque",))
    used = {}
    for i, r in enumerate(rows):
        _, tau, _ = required_torque(r.scenario)
        assert log.lost_step[i] < 0
        used[(r.controller, r.scenario.name)] = np.abs(log.torque[1:, i] - tau[:-1]).max() \
            / SIM.tau_max
    worst = max(used.values())
    assert 0.03 < worst < FEASIBILITY_MARGIN, used
