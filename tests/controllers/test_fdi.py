"""Fault detection and isolation from the TDE residual (Eqs. 42-43)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from support import MEDIUM

from baselines.rollout import Row, rollout
from controllers import make_controller
from controllers.fdi import TDEResidual, alarms, calibrate_thresholds, fdi_metrics
from controllers.params import FDIParams, TuningParams
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.scenario import named_scenario
from schonflies_env.task.trajectory import TrajectoryConfig

ONSET = 0.6  # s: mid-motion of MEDIUM
BIAS = 4.0  # N m: about twice the gravity torques, ~3-5x the noisy thresholds


def test_residual_is_minus_the_fault_on_the_exact_model():
    """Nominal plant = model (σ = 0): R = -(Φ + σ) = -Φ (the sign of Eq. 42 fixed).

    A bias of +BIAS on actuator 2 means the actuator delivers τ + BIAS, Φ = -BIAS, so
    R_2 -> +BIAS after the filter has settled (5 time constants); the other residuals and
    every residual before the onset stay within 0.05 N m (discretisation of Θ̈ only).
    """
    sc = dataclasses.replace(named_scenario("nominal"),
                             faults=(Fault(1, "bias", onset=ONSET, magnitude=BIAS),))
    log = rollout({"c": make_controller("anfitsm")}, [Row("c", sc)], trajectory=MEDIUM,
                  record=("torque", "delivered"), residual=TDEResidual())
    t, r = log.t, log.residual[:, 0]
    phi = log.fault_torque[:, 0]
    settled = (t > ONSET + 5 * FDIParams().filter_time + 1e-3)
    before = (t > FDIParams().warmup) & (t < ONSET)
    np.testing.assert_allclose(phi[settled, 1], -BIAS)
    assert np.abs(r[settled, 1] + phi[settled, 1]).max() < 0.05
    assert np.abs(r[settled][:, [0, 2, 3]]).max() < 0.05
    assert np.abs(r[before]).max() < 0.05


def test_online_residual_equals_replay_of_the_log():
    sc = dataclasses.replace(named_scenario("paper"), noise_theta=1e-5, noise_theta_dot=1e-3,
                             seed=3)
    short = TrajectoryConfig(motion_time=0.2, dwell_start=0.05, dwell_end=0.05)
    log = rollout({"c": make_controller("hsia")}, [Row("c", sc)], trajectory=short,
                  residual=TDEResidual())
    raw, filt = TDEResidual().run(log.obs)
    np.testing.assert_allclose(raw, log.residual_raw, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(filt, log.residual, rtol=1e-12, atol=1e-12)


def test_step_fault_on_each_actuator_is_detected_and_isolated_without_false_alarm():
    """Paper plant (uncertainty) with sensor noise, ANFITSM-TDE in the loop.

    Thresholds: calibrated on three fault-free noisy runs (seeds 11-13).  A fourth
    fault-free run with an unseen seed must raise no alarm; a step bias of BIAS on one
    actuator (same unseen seed) must be flagged on that actuator only, within 25 ms.
    """
    tp = TuningParams()
    base = dataclasses.replace(named_scenario("paper_nofault"), noise_theta=tp.noise_theta,
                               noise_theta_dot=tp.noise_theta_dot)
    rows = [Row("c", dataclasses.replace(base, seed=s), s) for s in (11, 12, 13)]
    rows.append(Row("c", dataclasses.replace(base, seed=14), 14))
    for i in range(4):
        sc = dataclasses.replace(base, seed=14, faults=(Fault(i, "bias", onset=ONSET,
                                                              magnitude=BIAS),))
        rows.append(Row("c", sc, 14))
    log = rollout({"c": make_controller("anfitsm")}, rows, trajectory=MEDIUM,
                  record=("torque",), residual=TDEResidual(), log_states=False)
    assert (log.lost_step == -1).all()
    t = log.t
    z = calibrate_thresholds(t, log.residual[:, :3])
    assert np.all(z > 0.0) and np.all(z < BIAS / 2)
    m = fdi_metrics(t, alarms(t, log.residual[:, 3], z), [False] * 4, None)
    assert m["false_alarm_rate"] == 0.0 and math.isnan(m["false_alarm_time"])
    for i in range(4):
        truth = [k == i for k in range(4)]
        m = fdi_metrics(t, alarms(t, log.residual[:, 4 + i], z), truth, ONSET)
        assert m["false_alarm_rate"] == 0.0, i
        assert m["missed"] == [], i
        assert m["isolated"] == [i], i
        assert m["isolation_accuracy"] == 1.0
        assert 0.0 <= m["detection_delay"][i] < 0.025, i


# ----------------------------------------------------------------------------- the metrics


def test_fdi_metrics_on_synthetic_alarms():
    L = 1e-3
    t = np.arange(2001) * L  # 2 s
    a = np.zeros((t.size, 4), dtype=bool)
    a[(t >= 1.010), 1] = True  # actuator 2: detected 10 ms after the onset at 1.0 s
    a[(t >= 1.500) & (t < 1.6), 3] = True  # actuator 4 (healthy) flags later
    a[(t >= 0.300) & (t < 0.302), 0] = True  # a false alarm of 2 samples before the onset
    p = FDIParams()
    m = fdi_metrics(t, a, [False, True, True, False], 1.0, p)
    pre = (t >= p.warmup) & (t < 1.0)
    assert m["false_alarm_rate"] == pytest.approx(2 / pre.sum())
    assert m["false_alarm_time"] == pytest.approx(0.300)
    assert m["detection_delay"][1] == pytest.approx(0.010)
    assert math.isnan(m["detection_delay"][2]) and m["missed"] == [2]
    assert m["isolated"] == [1, 3]
    assert m["isolation_accuracy"] == pytest.approx(0.5)  # 1 right, 2 missed, 3 wrong, 0 right
    assert m["first_detection_delay"] == pytest.approx(0.010)
    with pytest.raises(ValueError):
        fdi_metrics(t, a[:, :3], [True] * 4, 1.0)


def test_thresholds_and_alarms():
    p = FDIParams()
    t = np.arange(1001) * 1e-3
    r = np.zeros((t.size, 2, 4))
    r[:, 0, 0] = 0.4
    r[:, 1, 0] = -0.8
    r[:, 0, 1] = 0.01  # below the floor
    r[: int(p.warmup / 1e-3) - 1, :, 2] = 100.0  # start-up transient: ignored
    z = calibrate_thresholds(t, r, p)
    np.testing.assert_allclose(z, [p.margin * 0.8, p.floor, p.floor, p.floor])
    z_seq = calibrate_thresholds(t, [r[:, 0], r[:, 1]], p)
    np.testing.assert_allclose(z_seq, z)
    on = alarms(t, r[:, 1], z, p)
    assert not on.any()
    big = r[:, 1].copy()
    big[500:, 3] = 2 * p.floor
    on = alarms(t, big, z, p)
    assert on[500:, 3].all() and not on[:500].any() and not on[:, :3].any()
    with pytest.raises(ValueError):
        calibrate_thresholds(t[:10], r, p)


def test_thresholds_from_lost_runs_are_refused():
    """Calibration on runs with no fault-free sample left (all NaN) must not give NaN
    thresholds that silently never alarm."""
    import warnings

    t = np.arange(1000) * 2e-4
    r = np.full((1000, 4), np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # nanmax of all-NaN
        with pytest.raises(ValueError, match="calibrate"):
            calibrate_thresholds(t, r)
