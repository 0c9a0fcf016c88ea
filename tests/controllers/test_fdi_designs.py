"""The FDI's decision statistics (controllers.fdi_designs): the friction model recovers a
known Coulomb + viscous pair, the CUSUM's false-alarm rate is its design value, the Eq. 42
design is the paper's rule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.fdi import alarms, calibrate_thresholds
from controllers.fdi_designs import (
    EQ42,
    Design,
    ResidualRun,
    cusum,
    cusum_threshold,
    design,
    filtered,
    identify_friction,
    names,
    register,
)
from controllers.params import FDIDesignParams, FDIParams

L = 2e-4
ALPHA = 1.0 - math.exp(-L / FDIParams().filter_time)


def _synthetic(fc: np.ndarray, fv: np.ndarray, seed: int, noise: float = 0.3,
               k1: int = 15_001) -> ResidualRun:
    """A fault-free run whose raw residual is -(F_c tanh(θ̇/ε) + F_v θ̇) + white noise
    (row k holds the residual of sample k-1, as the residual generator's), filtered as
    r_f is."""
    rng = np.random.default_rng(seed)
    t = np.arange(k1) * L
    w = 0.8 * np.sin(2 * np.pi * np.array([0.7, 1.1, 0.5, 0.9]) * t[:, None] + seed)
    eps = FDIDesignParams().friction_width
    raw = -(fc * np.tanh(w / eps) + fv * w) + noise * rng.standard_normal(w.shape)
    run = ResidualRun(t, np.zeros_like(w), w, ALPHA)
    return ResidualRun(t, filtered(run, raw), w, ALPHA)


def test_identified_friction_recovers_a_known_coulomb_viscous_pair() -> None:
    fc, fv = np.array([1.5, 0.5, 1.8, 0.0]), np.array([0.675, 0.225, 0.0, 0.4])
    runs = [_synthetic(fc, fv, s) for s in range(3)]
    m = identify_friction(runs, FDIParams(), FDIDesignParams())
    np.testing.assert_allclose(m["coulomb"], fc, atol=0.01)
    np.testing.assert_allclose(m["viscous"], fv, atol=0.01)
    # and the compensated residual is the noise alone: far below the uncompensated one
    d = design("friction")
    comp = d.score(runs[0], m, FDIParams(), FDIDesignParams()).max(axis=0)
    raw = EQ42.score(runs[0], {}, FDIParams(), FDIDesignParams()).max(axis=0)
    assert np.all(comp[:3] < 0.3 * raw[:3])


def test_cusum_false_alarm_rate_on_independent_noise_is_its_design_value() -> None:
    """Two-sided CUSUM on i.i.d. N(0, 1): the mean run length to the first alarm with h
    from Siegmund's approximation is the design ARL (within 10 %: the approximation's
    accuracy at h ~ 4 and the 2000 runs' standard error of ~2 %)."""
    arl, drift = 200.0, 0.5
    h = cusum_threshold(arl, drift)
    z = np.random.default_rng(7).standard_normal((3000, 2000))
    g = cusum(z, drift)
    hit = g > h
    assert hit.any(axis=0).all(), "a run without an alarm: make the runs longer"
    run_length = hit.argmax(axis=0) + 1
    assert abs(run_length.mean() / arl - 1.0) < 0.10, run_length.mean()


def test_cusum_threshold_grows_with_the_design_run_length() -> None:
    hs = [cusum_threshold(a, 0.5) for a in (100.0, 1e3, 1e4)]
    assert hs[0] < hs[1] < hs[2]
    assert cusum_threshold(1e4, 0.0) == pytest.approx(math.sqrt(2e4) - 1.166)


def test_eq42_design_is_the_papers_peak_rule() -> None:
    """The eq42 score's calibration and alarms are controllers.fdi's (Eq. 43) exactly."""
    p, dp = FDIParams(), FDIDesignParams()
    runs = [_synthetic(np.full(4, 0.5), np.full(4, 0.2), s) for s in range(2)]
    peak = np.max([EQ42.score(r, {}, p, dp).max(axis=0) for r in runs], axis=0)
    z = np.maximum(p.margin * peak, EQ42.floor(p, dp))
    z_paper = calibrate_thresholds(runs[0].t, [r.residual for r in runs], p)
    np.testing.assert_array_equal(z, z_paper)
    np.testing.assert_array_equal(EQ42.score(runs[1], {}, p, dp) > z,
                                  alarms(runs[1].t, runs[1].residual, z_paper, p))


def test_friction_design_without_friction_is_eq42() -> None:
    run = _synthetic(np.zeros(4), np.zeros(4), 3)
    zero = {"coulomb": [0.0] * 4, "viscous": [0.0] * 4}
    np.testing.assert_array_equal(design("friction").score(run, zero, FDIParams(),
                                                           FDIDesignParams()),
                                  EQ42.score(run, {}, FDIParams(), FDIDesignParams()))


def test_registry_names_and_errors() -> None:
    assert names()[:3] == ["eq42", "friction", "cusum"]
    with pytest.raises(ValueError, match="unknown FDI design 'nope'.*eq42"):
        design("nope")
    with pytest.raises(ValueError, match="registered already"):
        register(Design("eq42", "x", "", EQ42.fit, EQ42.score, EQ42.floor))


def test_friction_needs_rates() -> None:
    run = ResidualRun(np.arange(10) * L, np.zeros((10, 4)), None, ALPHA)
    with pytest.raises(ValueError, match="measured joint rates"):
        identify_friction([run], FDIParams(), FDIDesignParams())
