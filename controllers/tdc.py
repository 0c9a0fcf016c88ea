"""Time-delay control with a sliding manifold: ANFITSM-TDE and its special cases (Section 6.1).

With e = Θ - Θ_d (measured), the sliding variable of Eq. 29 with sign-preserving powers
sig(e)^a = |e|^a sign(e) (docs/paper.md, slip 3):

    S = ė + 2μ e + μ² ∫e dt + c1 sig(e)^(r1/r2) + c2 sig(e)^φ                    (Eq. 29)

the time-delay estimate of the lumped dynamics H of Eq. 28 (Eq. 34):

    Ĥ = τ_{t-L} - M̃ Θ̈_{t-L},   Θ̈_{t-L} ≈ (Θ̇_t - Θ̇_{t-L}) / L

(τ_{t-L} is the previous *saturated* command, from the observation) and the control law of
Eq. 35 with the feedback signs that make Ṡ = -ρ S + M̃⁻¹ ε hold (docs/paper.md, slip 2):

    τ = Ĥ + M̃ [Θ̈_d - 2μ ė - μ² e - (r1/r2) c1 |e|^((r1-r2)/r2) ė - c2 φ |e|^(φ-1) ė - ρ S]

The law is compiled once (:func:`controllers.kernels.tde_row`), for one environment and
for a batch alike.  The gain ρ = diag(ρ_ii) follows Eq. 33,
ρ̇_ii = γ |S_i| sgn(|S_i| - ρ_ii²/ϑ), discretised
with the sample time L, plus an anti-windup the paper lacks (slip 8): ρ_ii is clipped to
[0, ρ_max] and (``freeze``) does not grow while actuator i saturated in the previous
period (conditional integration); an optional leak -leak·ρ_ii is available (default 0).
``rho_max = inf, freeze = False`` is Eq. 33 as printed.

Special cases (the paper's Section 6.1): γ = 0 keeps ρ at ρ0 — Jin's TDC for ρ0 > 0 and
Hsia's TDC for ρ0 = 0.  ``signs="printed"`` uses Eq. 35 exactly as printed (all "+"), to
show that it diverges (tests/controllers/test_controllers.py).

**The acceleration residual** (``predict(..., accel_offset=a)``, the residual environment's
``injection="acceleration"``, a = α clip(a_RL) in rad/s²) enters Eq. 35 as v ← v + a:

    τ_t = Ĥ_t + M̃ (v_t + a_t),   Ĥ_t = τ_{t-L} - M̃ Θ̈_{t-L}                  (Eqs. 34-35)

With the plant written as Eq. 28, τ = M̃ Θ̈ + H (H = (M - M̃) Θ̈ + N, everything the
constant M̃ does not model), and τ_{t-L} the *applied* command of the previous period
(residual included), Eq. 34 gives Ĥ_t = H_{t-L} whatever a_{t-L} was: the previous
residual left the estimate together with the acceleration it caused.  Hence

    Θ̈_t = v_t + a_t + (H_{t-L} - H_t) / M̃

— the TDE neither cancels a (it is not in Ĥ) nor scales it (it acts 1:1 as an
acceleration), up to the TDE error that every command sees.  Since H holds (M - M̃) Θ̈,
a step of a reaches its full effect through the recursion
M Θ̈_t = (M - M̃) Θ̈_{t-L} + M̃ (v_t + a_t) + ..., i.e. with the lag L M / M̃ of the TDE
loop itself (2-50 ms for M's eigenvalues 0.033-0.74 kg m² at the home pose;
tests/envs/test_injection.py measures the shift).

Is that not the torque residual r = M̃ a added to the command?  In the closed loop, as
long as nothing saturates, it is the same: r_{t-L} is in τ_{t-L} as well, so the same
argument gives Θ̈_t = v_t + r_t / M̃ + ... (the 333 rad/s² per N m of docs/rl.md).  What
the TDE *would* cancel is a residual it does not see in τ_{t-L}: then Ĥ_t = H_{t-L} -
r_{t-L} and only the change r_t - r_{t-L} would pass.  The injection points differ in
three ways: (i) saturation — the acceleration offset is inside the law, so the sum is
saturated once (the torque residual is added to a base command already clipped to
±τ_max: at the limit, a residual of the other sign moves it off the limit by r, here it
may not); (ii) units — α is in rad/s², the closed loop's own unit, independent of M̃ and
τ_max (one α means the same reach on Hsia's, Jin's and ANFITSM-TDE with any M̃); (iii)
the agent's observation of the base's coming command is the law's without the offset.
Neither changes S or ρ (Eq. 29 and 33 use e and the previous saturation only).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np

from controllers import kernels as CK
from controllers.base import CompiledController
from controllers.params import (
    RESIDUAL_ACCEL_SCALE_TDE,
    RESIDUAL_SCALE_TDE,
    HsiaParams,
    JinParams,
    TDEControlParams,
)
from controllers.registry import ControllerSpec, register, split_overrides, stored_fields
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.task.observation import as_obs_batch

# Columns of the memory: previous measured Θ̇, ∫e, ρ, "has a previous sample" flag.
_THD = slice(0, 4)
_INT = slice(4, 8)
_RHO = slice(8, 12)
_STARTED = 12


def sig(x: np.ndarray, a: float) -> np.ndarray:
    """Sign-preserving power sig(x)^a = |x|^a sign(x) of Eq. 29 (docs/paper.md, slip 3),
    elementwise; the law's own function (:func:`controllers.kernels.sig`)."""
    xa = np.asarray(x, dtype=np.float64)
    flat = np.ascontiguousarray(xa).reshape(-1)
    out = np.empty_like(flat)
    CK.sig_array(flat, float(a), out)
    return out.reshape(xa.shape)


class TDEController(CompiledController):
    """ANFITSM-TDE (γ > 0), Jin's TDC (γ = 0, ρ0 > 0) or Hsia's TDC (γ = 0, ρ0 = 0).

    The law is :func:`controllers.kernels.tde_row` (Eqs. 29, 33-35).

    :param params: gains (Table II defaults, see :class:`~controllers.params.TDEControlParams`).
    :param signs: ``"fixed"`` (default, docs/paper.md slip 2) or ``"printed"`` (Eq. 35 as
        printed; diverges).
    """

    state_dim = CK.TDE_STATE
    default_residual_scale = RESIDUAL_SCALE_TDE
    accel_scale = RESIDUAL_ACCEL_SCALE_TDE
    law_kind = CK.KIND_TDE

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
        a1 = p.r1 / p.r2  # exponent of the terminal term
        init = np.zeros(self.state_dim)
        init[_RHO] = p.rho0
        self._pack({
            CK.G_MBAR: p.m_bar, CK.G_2MU: 2.0 * p.mu, CK.G_MU2: p.mu**2, CK.G_C1: p.c1,
            CK.G_A1: a1, CK.G_C2: p.c2, CK.G_PHI: p.phi, CK.G_VARTHETA: p.vartheta,
            CK.G_GAMMA: p.gamma, CK.G_RHO_MAX: p.rho_max, CK.G_LEAK: p.leak,
            CK.G_FREEZE: 1.0 if p.freeze else 0.0,
            CK.G_FB: -1.0 if signs == "fixed" else 1.0,
            CK.G_SAT: self.sim.tau_max * (1.0 - 1e-9),
            CK.G_A1C1: a1 * p.c1, CK.G_C2PHI: p.c2 * p.phi, CK.G_A1M1: a1 - 1.0,
            CK.G_PHIM1: p.phi - 1.0,
        }, init)

    def tde_estimate(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Ĥ = τ_{t-L} - M̃ Θ̈_{t-L} (Eq. 34) from the observation and the memory (no update)."""
        o = np.ascontiguousarray(as_obs_batch(obs))
        mem = np.ascontiguousarray(state, dtype=np.float64)
        h = np.empty((o.shape[0], 4))
        CK.tde_estimate_rows(o, mem, self._g, h)
        return h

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
    """Hsia's TDC (ρ = 0); overrides: HsiaParams fields (its own loop gains) and ``signs``."""
    f, kw = split_overrides(HsiaParams, overrides, ("signs",))
    own = dataclasses.replace(HsiaParams(), **f)
    return TDEController(nominal, sim, hsia_params(TDEControlParams(**own.loop_gains())), **kw)


def build_jin(nominal: RobotParams | None = None, sim: SimConfig | None = None,
              **overrides: Any) -> TDEController:
    """Jin's TDC (constant ρ); overrides: JinParams fields (its own loop gains and ``rho``)
    and ``signs``."""
    fixed = {"gamma", "rho0"} & set(overrides)
    if fixed:
        raise ValueError(f"Jin's TDC has a constant rho (gamma = 0, rho0 = rho): cannot "
                         f"override {sorted(fixed)}")
    f, kw = split_overrides(JinParams, overrides, ("signs",))
    own = dataclasses.replace(JinParams(), **f)
    base = TDEControlParams(**own.loop_gains())
    return TDEController(nominal, sim, jin_params(own.rho, base), **kw)


# the parameters each builder takes, whole (controllers.registry.gain_vector)
build_anfitsm.params_cls = TDEControlParams  # type: ignore[attr-defined]
build_hsia.params_cls = HsiaParams  # type: ignore[attr-defined]
build_jin.params_cls = JinParams  # type: ignore[attr-defined]


LOOP_BOX: dict[str, tuple[float, float]] = {
    # M~ (kg m^2): the TDE loop of Eqs. 34-35 is stable while ||I - M(Θ)^-1 M~|| < 1, i.e.
    # M~ < 2 λ_min(M); over 2626 workspace poses λ_min = 0.0296-0.0340 kg m^2, so the top
    # is 0.06 (just beyond the bound: the search sees the edge); the bottom, 0.1 × Table
    # II's 0.003, is where the loop's lag L λ_max/M~ (λ_max ≤ 3.76) reaches 2.5 s, longer
    # than the 3.5 s episode's segments
    "m_bar": (3e-4, 0.06),
    # μ (1/s): the double pole of Eq. 29's linear part, from 0.5 (slower than the path) to
    # 200, 25 × below the sample rate 1/L = 5000 1/s (the TDE's one-period delay)
    "mu": (0.5, 200.0),
    # c1, c2: the fractional terms' weights of Eq. 29, four decades around Table II's 7, 6
    "c1": (0.1, 1000.0),
    "c2": (0.1, 1000.0),
}
"""The TDE family's loop-gain box (Eq. 29's error dynamics and Eq. 34's M~), the same for
ANFITSM-TDE, Hsia's and Jin's TDC; r1, r2, φ stay Table II's (the structure of the
fractional terms, not a gain)."""


def _tde_stored(cls: type, keys: tuple[str, ...]) -> Callable[[], dict[str, float]]:
    return stored_fields(cls, tuple(LOOP_BOX) + keys)


register(ControllerSpec(
    name="anfitsm", label="ANFITSM-TDE", build=build_anfitsm, color="tab:red",
    tuning={**LOOP_BOX, "vartheta": (10.0, 1e6), "gamma": (1e2, 1e7)},
    stored=_tde_stored(TDEControlParams, ("vartheta", "gamma"))))
register(ControllerSpec(
    name="hsia", label="Hsia TDC", build=build_hsia, color="tab:orange",
    tuning=dict(LOOP_BOX), stored=_tde_stored(HsiaParams, ())))
register(ControllerSpec(
    name="jin", label="Jin TDC", build=build_jin, color="tab:purple",
    tuning={**LOOP_BOX, "rho": (0.5, 200.0)},
    stored=_tde_stored(JinParams, ("rho",)),
    line_style=(0, (4, 2))))

