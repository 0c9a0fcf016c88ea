"""Time-delay control with a sliding manifold: ANFITSM-TDE and its special cases (Section 6.1).

With e = Θ - Θ_d (measured), the sliding variable of Eq. 29 with sign-preserving powers
sig(e)^a = |e|^a sign(e) (docs/paper.md, slip 3):

    S = ė + 2μ e + μ² ∫e dt + c1 sig(e)^(r1/r2) + c2 sig(e)^φ                    (Eq. 29)

the time-delay estimate of the lumped dynamics H of Eq. 28 (Eq. 34):

    Ĥ = τ_{t-L} - M̃ Θ̈_{t-L},   Θ̈_{t-L} ≈ (Θ̇_t - Θ̇_{t-L}) / L

(τ_{t-L} is the previous *saturated* command, from the observation) and the control law of
Eq. 35 with the feedback signs that make Ṡ = -ρ S + M̃⁻¹ ε hold (docs/paper.md, slip 2):

    τ = Ĥ + M̃ [Θ̈_d - 2μ ė - μ² e - (r1/r2) c1 |e|^((r1-r2)/r2) ė - c2 φ |e|^(φ-1) ė - ρ S]

The gain ρ = diag(ρ_ii) follows Eq. 33, ρ̇_ii = γ |S_i| sgn(|S_i| - ρ_ii²/ϑ), discretised
with the sample time L, plus an anti-windup the paper lacks (slip 8): ρ_ii is clipped to
[0, ρ_max] and (``freeze``) does not grow while actuator i saturated in the previous
period (conditional integration); an optional leak -leak·ρ_ii is available (default 0).
``rho_max = inf, freeze = False`` is Eq. 33 as printed.

Special cases (the paper's Section 6.1): γ = 0 keeps ρ at ρ0 — Jin's TDC for ρ0 > 0 and
Hsia's TDC for ρ0 = 0.  ``signs="printed"`` uses Eq. 35 exactly as printed (all "+"), to
show that it diverges (tests/test_controllers.py).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from controllers.base import Controller
from controllers.params import RESIDUAL_SCALE_TDE, JinParams, TDEControlParams
from controllers.registry import ControllerSpec, register, split_overrides
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.task import observation as O

# Columns of the memory: previous measured Θ̇, ∫e, ρ, "has a previous sample" flag.
_THD = slice(0, 4)
_INT = slice(4, 8)
_RHO = slice(8, 12)
_STARTED = 12


def sig(x: np.ndarray, a: float) -> np.ndarray:
    """Sign-preserving power sig(x)^a = |x|^a sign(x) (docs/paper.md, slip 3)."""
    return np.sign(x) * np.abs(x) ** a


class TDEController(Controller):
    """ANFITSM-TDE (γ > 0), Jin's TDC (γ = 0, ρ0 > 0) or Hsia's TDC (γ = 0, ρ0 = 0).

    :param params: gains (Table II defaults, see :class:`~controllers.params.TDEControlParams`).
    :param signs: ``"fixed"`` (default, docs/paper.md slip 2) or ``"printed"`` (Eq. 35 as
        printed; diverges).
    """

    state_dim = 13
    default_residual_scale = RESIDUAL_SCALE_TDE

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        params: TDEControlParams | None = None,
        signs: str = "fixed",
    ) -> None:
        super().__init__(nominal, sim)
        if signs not in ("fixed", "printed"):
            raise ValueError(f"signs must be 'fixed' or 'printed', got {signs!r}")
        self.params = params or TDEControlParams()
        self.signs = signs
        p = self.params
        self._a1 = p.r1 / p.r2  # exponent of the terminal term
        self._fb = -1.0 if signs == "fixed" else 1.0

    def initial_state(self, n: int) -> np.ndarray:
        mem = np.zeros((n, self.state_dim))
        mem[:, _RHO] = self.params.rho0
        return mem

    def sliding_variable(self, e: np.ndarray, e_dot: np.ndarray, int_e: np.ndarray) -> np.ndarray:
        """S of Eq. 29 (sign-preserving powers)."""
        p = self.params
        return (e_dot + 2.0 * p.mu * e + p.mu**2 * int_e + p.c1 * sig(e, self._a1)
                + p.c2 * sig(e, p.phi))

    def tde_estimate(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Ĥ = τ_{t-L} - M̃ Θ̈_{t-L} (Eq. 34) from the observation and the memory (no update)."""
        thd = obs[:, O.THETA_DOT]
        acc = (thd - state[:, _THD]) / self.sim.sample_time
        acc *= state[:, _STARTED:_STARTED + 1]  # no previous sample: Θ̈ estimate 0
        return obs[:, O.TAU_PREV] - self.params.m_bar * acc

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        p = self.params
        L = self.sim.sample_time
        th, thd = obs[:, O.THETA], obs[:, O.THETA_DOT]
        e = th - obs[:, O.THETA_D]
        ed = thd - obs[:, O.THETA_DOT_D]
        h_hat = self.tde_estimate(obs, state)
        state[:, _INT] += L * e
        s = self.sliding_variable(e, ed, state[:, _INT])
        # Eq. 33 (vartheta is the normaliser) with anti-windup.
        rho = state[:, _RHO]
        if p.gamma > 0.0:
            abs_s = np.abs(s)
            d_rho = p.gamma * abs_s * np.sign(abs_s - rho**2 / p.vartheta) - p.leak * rho
            if p.freeze:
                saturated = np.abs(obs[:, O.TAU_PREV]) >= self.sim.tau_max * (1.0 - 1e-9)
                d_rho = np.where(saturated & (d_rho > 0.0), 0.0, d_rho)
            np.clip(rho + L * d_rho, 0.0, p.rho_max, out=rho)
        ae = np.abs(e)
        fb = (2.0 * p.mu * ed + p.mu**2 * e + self._a1 * p.c1 * ae ** (self._a1 - 1.0) * ed
              + p.c2 * p.phi * ae ** (p.phi - 1.0) * ed + rho * s)
        tau = h_hat + p.m_bar * (obs[:, O.THETA_DDOT_D] + self._fb * fb)
        state[:, _THD] = thd
        state[:, _STARTED] = 1.0
        return tau

    def __repr__(self) -> str:
        return f"TDEController({self.params}, signs={self.signs!r})"


def hsia_params(base: TDEControlParams | None = None) -> TDEControlParams:
    """Hsia's TDC: Eq. 35 with ρ = 0 (no adaptation)."""
    return dataclasses.replace(base or TDEControlParams(), gamma=0.0, rho0=0.0)


def jin_params(rho: float, base: TDEControlParams | None = None) -> TDEControlParams:
    """Jin's TDC: Eq. 35 with a constant ρ = rho I."""
    b = base or TDEControlParams()
    return dataclasses.replace(b, gamma=0.0, rho0=rho, rho_max=max(b.rho_max, rho))


__all__ = ["TDEController", "hsia_params", "jin_params", "sig"]


def build_anfitsm(nominal: RobotParams | None = None, sim: SimConfig | None = None,
                  **overrides: Any) -> TDEController:
    """ANFITSM-TDE; overrides: TDEControlParams fields and ``signs``."""
    f, kw = split_overrides(TDEControlParams, overrides, ("signs",))
    return TDEController(nominal, sim, dataclasses.replace(TDEControlParams(), **f), **kw)


def build_hsia(nominal: RobotParams | None = None, sim: SimConfig | None = None,
               **overrides: Any) -> TDEController:
    """Hsia's TDC (ρ = 0); overrides: TDEControlParams fields and ``signs``."""
    f, kw = split_overrides(TDEControlParams, overrides, ("signs",))
    p = hsia_params(dataclasses.replace(TDEControlParams(), **f))
    return TDEController(nominal, sim, p, **kw)


def build_jin(nominal: RobotParams | None = None, sim: SimConfig | None = None,
              **overrides: Any) -> TDEController:
    """Jin's TDC (constant ρ); overrides: ``rho``, TDEControlParams fields but γ and ρ0,
    and ``signs``."""
    ov = dict(overrides)
    rho = ov.pop("rho", JinParams().rho)
    JinParams(rho=rho)  # validates rho
    fixed = {"gamma", "rho0"} & set(ov)
    if fixed:
        raise ValueError(f"Jin's TDC has a constant rho (gamma = 0, rho0 = rho): cannot "
                         f"override {sorted(fixed)}")
    f, kw = split_overrides(TDEControlParams, ov, ("signs",))
    base = dataclasses.replace(TDEControlParams(), **f)
    return TDEController(nominal, sim, jin_params(rho, base), **kw)


register(ControllerSpec(
    name="anfitsm", label="ANFITSM-TDE", build=build_anfitsm, color="tab:red",
    tuning={"gamma": [1e4, 1e5, 1e6], "rho_max": [2.5, 5.0, 10.0, 20.0, 40.0, math.inf]},
    stored=lambda: {"gamma": TDEControlParams().gamma, "rho_max": TDEControlParams().rho_max}))
register(ControllerSpec(
    name="hsia", label="Hsia TDC", build=build_hsia, color="tab:orange"))
register(ControllerSpec(
    name="jin", label="Jin TDC", build=build_jin, color="tab:purple",
    tuning={"rho": [1.25, 2.5, 5.0, 10.0, 20.0, 40.0]},
    stored=lambda: {"rho": JinParams().rho},
    line_style=(0, (4, 2))))

