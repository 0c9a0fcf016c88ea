"""Decision statistics on the TDE residual (Eq. 42): the paper's detector and two designs
that tell the drive train's friction from a fault, each selectable by name.

A design turns one episode's filtered residual r_f (:class:`controllers.fdi.TDEResidual`)
and measured joint rates into a per-actuator score s_i(t) >= 0 (0 before the warm-up);
actuator i alarms when s_i > Z_i, with Z_i = max(m · max s_i over fault-free
calibration runs, floor), m = ``FDIDesignParams.calibration_margin`` (Eq. 43's rule,
:mod:`controllers.fdi_thresholds`).

* ``eq42`` — the paper's detector: s = |r_f| (Eqs. 42-43 as printed; the baseline).
* ``friction`` — s = |r_f + f̂(Θ̇)|_filtered: a per-joint Coulomb + viscous friction
  f̂_i = F_c,i tanh(θ̇_i / ε) + F_v,i θ̇_i, identified by least squares on fault-free runs,
  added back to the residual (R = -(Φ + σ) with σ ∋ the friction, docs/paper.md slip 6).  The
  regressors go through the residual's own first-order filter, so by linearity the
  compensated filtered residual is r_f + F_c filt(tanh(θ̇/ε)) + F_v filt(θ̇) exactly.
* ``cusum`` — the friction-compensated residual, normalised by its fault-free spread
  (z = (r_c - μ) / σ), into a two-sided CUSUM (Page 1954) sampled every ``cusum_stride``
  periods: g⁺ = max(0, g⁺ + z - ν), g⁻ = max(0, g⁻ - z - ν), s = max(g⁺, g⁻): evidence
  accumulates while a fault persists, where a peak threshold sees one sample at a time.

A new design is one :func:`register` call with its :class:`Design`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import optimize
from scipy.signal import lfilter

from controllers.params import FDIDesignParams, FDIParams


@dataclass(frozen=True)
class ResidualRun:
    """One episode's inputs to a design, on the grid t_k = k L (k = 0..K).

    :param t: (K+1,) sample times [s].
    :param residual: (K+1, 4) filtered residual r_f of Eq. 42 (sample k: the residual of
        sample k-1 computed at t_k, as :meth:`controllers.fdi.TDEResidual.run` returns it).
    :param theta_dot: (K+1, 4) measured joint rates [rad/s] (None: a design that needs no
        rates).  Rows after a loss are NaN in both.
    :param alpha: the residual filter's coefficient 1 - exp(-L / T_f).
    """

    t: np.ndarray
    residual: np.ndarray
    theta_dot: np.ndarray | None
    alpha: float


Score = Callable[[ResidualRun, dict[str, Any], FDIParams, FDIDesignParams], np.ndarray]
Fit = Callable[[Sequence[ResidualRun], FDIParams, FDIDesignParams], dict[str, Any]]


@dataclass(frozen=True)
class Design:
    """A decision statistic on the residual.

    :param name: the registry name (a thresholds file's ``design``).
    :param fit: fault-free runs -> the design's model (JSON-ready numbers).
    :param score: one run and the model -> (K+1, 4) score >= 0 (0 before the warm-up and
        after a loss).
    :param floor: the smallest threshold (the score's units).
    :param uses: the :class:`FDIDesignParams` fields the design reads (a thresholds file
        made with other values of them is refused).
    :param needs_rates: the score reads the measured rates (the engine logs them).
    """

    name: str
    label: str
    unit: str
    fit: Fit
    score: Score
    floor: Callable[[FDIParams, FDIDesignParams], float]
    uses: tuple[str, ...] = ()
    needs_rates: bool = False


_DESIGNS: dict[str, Design] = {}


def register(d: Design) -> Design:
    """Add a design to the registry (its name must be new)."""
    if d.name in _DESIGNS:
        raise ValueError(f"FDI design {d.name!r} is registered already")
    _DESIGNS[d.name] = d
    return d


def design(name: str) -> Design:
    """The registered design ``name``."""
    if name not in _DESIGNS:
        raise ValueError(f"unknown FDI design {name!r}; known: {', '.join(_DESIGNS)}")
    return _DESIGNS[name]


def names() -> list[str]:
    """The registered designs, in registration order (the baseline first)."""
    return list(_DESIGNS)


def _masked(run: ResidualRun, x: np.ndarray, p: FDIParams) -> np.ndarray:
    """|x| with NaN (a lost tail) as 0 and 0 before the warm-up (Eq. 43's t >= T_w)."""
    s = np.abs(np.where(np.isfinite(x), x, 0.0))
    s[np.asarray(run.t) < p.warmup] = 0.0
    return s


# -- eq42: the paper's peak threshold on |r_f| -------------------------------------------

def _eq42_score(run: ResidualRun, model: dict[str, Any], p: FDIParams,
                dp: FDIDesignParams) -> np.ndarray:
    return _masked(run, np.asarray(run.residual, dtype=np.float64), p)


# -- friction: Coulomb + viscous identified and compensated ------------------------------

def filtered(run: ResidualRun, x: np.ndarray) -> np.ndarray:
    """A regressor x (K+1, 4), sampled as the residual is (row k holds x of sample k-1),
    through the residual's first-order filter (0 at k = 0, as r_f)."""
    out = np.zeros_like(x)
    a = run.alpha
    out[1:] = lfilter([a], [1.0, a - 1.0], x[:-1], axis=0)
    return out


def regressors(run: ResidualRun, dp: FDIDesignParams) -> np.ndarray:
    """(K+1, 4, 2) filtered friction regressors [tanh(θ̇/ε), θ̇] per joint (NaN rates as 0:
    the rows after a loss are not scored)."""
    if run.theta_dot is None:
        raise ValueError("the friction model needs the measured joint rates of every run")
    w = np.where(np.isfinite(run.theta_dot), run.theta_dot, 0.0)
    return np.stack([filtered(run, np.tanh(w / dp.friction_width)), filtered(run, w)], axis=-1)


def identify_friction(runs: Sequence[ResidualRun], p: FDIParams,
                      dp: FDIDesignParams) -> dict[str, Any]:
    """Per joint (F_c, F_v) by least squares on every fault-free sample after the warm-up:
    min Σ (r_f,i + F_c,i φ_c,i + F_v,i φ_v,i)², since r_f ≈ -filt(f(θ̇)) there (Eq. 42's
    R = -(Φ + σ), no fault)."""
    A = [[] for _ in range(4)]
    b = [[] for _ in range(4)]
    for run in runs:
        phi = regressors(run, dp)
        ok = (np.asarray(run.t) >= p.warmup)[:, None] & np.isfinite(run.residual)
        for i in range(4):
            A[i].append(phi[ok[:, i], i])
            b[i].append(-np.asarray(run.residual)[ok[:, i], i])
    coulomb, viscous = [], []
    for i in range(4):
        Ai, bi = np.concatenate(A[i]), np.concatenate(b[i])
        if Ai.shape[0] < 2:
            raise ValueError(f"no fault-free sample after the warm-up on joint {i + 1}")
        (fc, fv), *_ = np.linalg.lstsq(Ai, bi, rcond=None)
        coulomb.append(float(fc))
        viscous.append(float(fv))
    return {"coulomb": coulomb, "viscous": viscous, "friction_width": dp.friction_width}


def compensated(run: ResidualRun, model: dict[str, Any], dp: FDIDesignParams) -> np.ndarray:
    """r_f + filt(f̂(θ̇)): the filtered residual with the identified friction taken out."""
    phi = regressors(run, dp)
    coef = np.stack([model["coulomb"], model["viscous"]], axis=-1)  # (4, 2)
    return np.asarray(run.residual, dtype=np.float64) + np.einsum("kij,ij->ki", phi, coef)


def _friction_score(run: ResidualRun, model: dict[str, Any], p: FDIParams,
                    dp: FDIDesignParams) -> np.ndarray:
    return _masked(run, compensated(run, model, dp), p)


# -- cusum: evidence accumulation on the compensated residual ----------------------------

def cusum_threshold(arl: float, drift: float) -> float:
    """h of a two-sided CUSUM on independent N(0, 1) increments whose in-control average
    run length is ``arl`` samples: Siegmund's approximation of the one-sided ARL,
    (e^{2νb} - 2νb - 1) / (2ν²) with b = h + 1.166, at 2·arl (two sides alarm
    independently, so their rates add)."""
    target = 2.0 * arl
    if drift == 0.0:
        return math.sqrt(target) - 1.166  # the limit ν -> 0: ARL ≈ b²

    def arl_one(h: float) -> float:
        b = 2.0 * drift * (h + 1.166)
        return (math.expm1(b) - b) / (2.0 * drift * drift)

    hi = 300.0 / drift  # exp(2 nu b) stays finite
    return float(optimize.brentq(lambda h: arl_one(h) - target, -1.0, hi))


def cusum(z: np.ndarray, drift: float) -> np.ndarray:
    """max(g⁺, g⁻) of a two-sided CUSUM over the rows of z (K, ...), from g = 0."""
    gp = np.zeros(z.shape[1:])
    gm = np.zeros(z.shape[1:])
    out = np.empty_like(z)
    for k in range(z.shape[0]):
        gp = np.maximum(0.0, gp + z[k] - drift)
        gm = np.maximum(0.0, gm - z[k] - drift)
        out[k] = np.maximum(gp, gm)
    return out


def _cusum_samples(run: ResidualRun, p: FDIParams, dp: FDIDesignParams) -> np.ndarray:
    """Rows the CUSUM reads: every ``cusum_stride``-th sample from the warm-up on."""
    k0 = int(np.searchsorted(np.asarray(run.t), p.warmup))
    return np.arange(k0, len(run.t), dp.cusum_stride)


def _cusum_fit(runs: Sequence[ResidualRun], p: FDIParams, dp: FDIDesignParams
               ) -> dict[str, Any]:
    model = identify_friction(runs, p, dp)
    xs = []
    for run in runs:
        r = compensated(run, model, dp)[_cusum_samples(run, p, dp)]
        xs.append(r[np.isfinite(r).all(axis=1)])
    x = np.concatenate(xs)
    model["mean"] = x.mean(axis=0).tolist()
    model["sigma"] = np.maximum(x.std(axis=0), dp.sigma_floor).tolist()
    return model


def _cusum_score(run: ResidualRun, model: dict[str, Any], p: FDIParams,
                 dp: FDIDesignParams) -> np.ndarray:
    rows = _cusum_samples(run, p, dp)
    r = compensated(run, model, dp)
    z = (r[rows] - np.asarray(model["mean"])) / np.asarray(model["sigma"])
    g = cusum(np.where(np.isfinite(z), z, 0.0), dp.cusum_drift)
    g[~np.isfinite(z)] = 0.0
    out = np.zeros_like(r)
    if rows.size:  # held between the CUSUM's samples (a decision is made at a sample)
        idx = np.clip(np.searchsorted(rows, np.arange(len(r)), side="right") - 1, 0, None)
        out = g[idx]
        out[: rows[0]] = 0.0
    out[~np.isfinite(r).all(axis=1)] = 0.0
    return out


EQ42 = register(Design(
    name="eq42", label="Eq. 42 residual, peak threshold (paper)", unit="N m",
    fit=lambda runs, p, dp: {}, score=_eq42_score, floor=lambda p, dp: p.floor))
FRICTION = register(Design(
    name="friction", label="Eq. 42 residual - identified Coulomb + viscous friction",
    unit="N m", fit=identify_friction, score=_friction_score, floor=lambda p, dp: p.floor,
    uses=("friction_width",), needs_rates=True))
CUSUM = register(Design(
    name="cusum", label="friction-compensated residual, two-sided CUSUM", unit="sigma",
    fit=_cusum_fit, score=_cusum_score,
    floor=lambda p, dp: cusum_threshold(dp.cusum_design_arl, dp.cusum_drift),
    uses=("friction_width", "cusum_drift", "cusum_stride", "cusum_design_arl",
          "sigma_floor"), needs_rates=True))


__all__ = ["CUSUM", "EQ42", "FRICTION", "Design", "ResidualRun", "compensated", "cusum",
           "cusum_threshold", "design", "filtered", "identify_friction", "names", "register",
           "regressors"]
