"""Every number of the model in one place, each with its provenance.

The robot (Table I of the paper) is a frozen :class:`RobotParams`.  The plant and the
controllers' *nominal* model are two instances of the same type, so model mismatch
(the uncertainty sigma of Eq. 26) is simply two different values (see
:meth:`RobotParams.perturbed`).  Values the paper does not give are marked
``chosen: ... because ...``.  :func:`provenance_table` renders all of them.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

import numpy as np

from schonflies_env.errors import ParameterError

# Layout of the flat float64 array handed to the compiled kernels (see RobotParams.as_array).
P_L1, P_L2, P_L3, P_L4, P_L5, P_IA, P_ME, P_IEYY, P_GA, P_GME = range(10)
N_PARAMS = 10


def _p(default: float, provenance: str, unit: str = "") -> float:
    return field(default=default, metadata={"provenance": provenance, "unit": unit})


@dataclass(frozen=True)
class RobotParams:
    """Geometry and inertia of the modified Veloce (Table I; layout from docs/model.md).

    The lower links are point masses split half at the elbow and half at the platform
    (Section 4); the upper arm is a uniform rod (Eqs. 10 and 12).
    """

    l1: float = _p(0.2, "Table I: base radius, O to A_i", "m")
    l2: float = _p(0.3, "Table I: upper arm A_i B_i", "m")
    l3: float = _p(0.8, "Table I: lower (SS)^2 parallelogram B_i C_i", "m")
    l4: float = _p(0.11, "Table I: platform half-length along x'", "m")
    l5: float = _p(0.11, "Table I: platform shift of arms 2/4 along Y", "m")
    m_u: float = _p(0.4, "Table I: upper arm mass", "kg")
    m_l: float = _p(0.2, "Table I: lower link mass (lumped half at each end)", "kg")
    m_p: float = _p(0.1, "Table I: moving platform mass", "kg")
    i_pyy: float = _p(1.56e-3, "Table I: platform inertia about its y axis", "kg m^2")
    payload: float = _p(
        0.0, "chosen: 0 for the nominal robot; a scenario adds a payload to the plant", "kg"
    )
    g: float = _p(9.81, "standard gravity along +Z (Z down, docs/geometry.md §Frames)", "m/s^2")

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ParameterError(f"RobotParams.{f.name} must be a finite number, got {v!r}")
        for name in ("l1", "l2", "l3", "l4", "l5", "m_u", "m_l", "m_p", "i_pyy"):
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"RobotParams.{name} must be > 0, got {getattr(self, name)}")
        if self.payload < 0.0:
            raise ParameterError(f"RobotParams.payload must be >= 0, got {self.payload}")
        if self.g < 0.0:
            raise ParameterError(f"RobotParams.g must be >= 0, got {self.g}")

    # Derived quantities (Eqs. 10, 12, 13).
    @property
    def m_e(self) -> float:
        """Lumped end-effector mass m_e = m_p + 2 m_L (+ payload), Eq. 10."""
        return self.m_p + self.payload + 2.0 * self.m_l

    @property
    def i_eyy(self) -> float:
        """End-effector inertia about y, I_eyy = I_pyy + 2 m_L l4^2, Eq. 10."""
        return self.i_pyy + 2.0 * self.m_l * self.l4**2

    @property
    def i_a(self) -> float:
        """Scalar arm inertia, I_a = (m_U/3 + m_L/2) l2^2 (Eq. 12)."""
        return (self.m_u / 3.0 + 0.5 * self.m_l) * self.l2**2

    @property
    def g_a(self) -> float:
        """Gravity coefficient of an arm, 1/2 (m_U + m_L) g l2 (Eqs. 9, 13)."""
        return 0.5 * (self.m_u + self.m_l) * self.g * self.l2

    def as_array(self) -> np.ndarray:
        """Flat float64 array for the compiled kernels (layout P_* above)."""
        p = np.empty(N_PARAMS)
        p[P_L1], p[P_L2], p[P_L3], p[P_L4], p[P_L5] = self.l1, self.l2, self.l3, self.l4, self.l5
        p[P_IA], p[P_ME], p[P_IEYY] = self.i_a, self.m_e, self.i_eyy
        p[P_GA], p[P_GME] = self.g_a, self.m_e * self.g
        return p

    def perturbed(self, mass_scale: float = 1.0, payload: float = 0.0) -> RobotParams:
        """The plant as it really is: every mass scaled, plus a payload on the platform.

        This is the uncertainty sigma of Eq. 26, expressed as plant-vs-nominal mismatch.
        """
        if not (math.isfinite(mass_scale) and mass_scale > 0.0):
            raise ParameterError(f"mass_scale must be a finite number > 0, got {mass_scale}")
        return dataclasses.replace(
            self,
            m_u=self.m_u * mass_scale,
            m_l=self.m_l * mass_scale,
            m_p=self.m_p * mass_scale,
            i_pyy=self.i_pyy * mass_scale,
            payload=self.payload + payload,
        )


@dataclass(frozen=True)
class SimConfig:
    """Sampling, integration and actuator limits of the simulated plant."""

    sample_time: float = _p(
        2e-4,
        "chosen: L = 0.2 ms because Table II's M~ = 0.003 I gives a TDE loop time constant "
        "~L*lambda_max(M)/M~; at 1 ms the estimator-based laws chatter (docs/paper.md §TDE lag)",
        "s",
    )
    substeps: int = _p(
        1,
        "chosen: one RK4 step per control period (h = L = 0.2 ms): the task-space state "
        "with closed-form IK is smooth, h = 0.2 ms agrees with 20 substeps to ~3e-14 rad "
        "over 1 s (measured; tests/test_simulator.py asserts <= 1e-9 rad), where a "
        "joint-space engine needs 0.1 ms",
        "",
    )
    tau_max: float = _p(
        30.0,
        "chosen: 30 N m, above the ~23 N m peak that Eq. 44 demands on actuator 2 so the "
        "paper's fault is compensable (docs/paper.md §Torque limit), with 30 % margin",
        "N m",
    )

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sample_time) and self.sample_time > 0.0):
            raise ParameterError(f"sample_time must be > 0, got {self.sample_time}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ParameterError(f"substeps must be an integer >= 1, got {self.substeps}")
        if not (math.isfinite(self.tau_max) and self.tau_max > 0.0):
            raise ParameterError(f"tau_max must be > 0, got {self.tau_max}")

    @property
    def h(self) -> float:
        """Integration step L / substeps."""
        return self.sample_time / self.substeps


PAPER_FAULT_ONSET = 1.5  # s, Section 7 ("T_f = 1.5 s")
PAPER_FAULT_RATE = 10.0
"""chosen: delta = 10 1/s (Eq. 27 leaves delta open): the fault ramps in over ~0.3 s."""

ERROR_BOUND = 0.2
"""chosen: |e|_inf = 0.2 rad (11.5 deg) ends an episode as "lost": at the elbow (l2 = 0.3 m)
that is 6 cm, more than the whole 5 cm lift of the pick-and-place path, so the robot no longer
does the task.  Fixed from that argument, not from any controller's result (CTC reaches
the bound 1.73 s into the paper scenario, but its error keeps growing: it is lost at any bound
up to 1 rad, docs/controllers.md)."""

# Singularity guards.
COND_LIMIT_WORKSPACE = 20.0
"""cond(J_X diag(1,1,1,1/l4)) bound for every shipped pose and trajectory
(docs/geometry.md §Workspace)."""
COND_LIMIT_SINGULAR = 1e8
"""chosen: above this the pose is treated as singular and a SingularPoseError is raised."""

WORKSPACE = {"x": (-0.15, 0.15), "y": (-0.05, 0.05), "z": (0.70, 0.80), "psi": (0.7, 1.2)}
"""chosen: the default workspace [m, m, m, rad], on the tilted side where
cond(J_X diag(1,1,1,1/l4)) <= 19 (docs/geometry.md §Workspace; test_kinematics.py checks <= 20)."""

HOME_POSE = np.array([0.0, 0.0, 0.75, 0.9])
"""chosen: x = y = 0, z = 0.75 m, psi = 0.9 rad; on the tilted, well-conditioned side
(docs/geometry.md §Singularity: the symmetric pose psi = 0 is singular)."""


def provenance_table(*objs: object) -> str:
    """A Markdown table of every field of the given parameter dataclasses."""
    rows = ["| parameter | value | unit | provenance |", "|---|---|---|---|"]
    for obj in objs:
        for f in fields(obj):  # type: ignore[arg-type]
            rows.append(
                f"| {type(obj).__name__}.{f.name} | {getattr(obj, f.name)!r} | "
                f"{f.metadata.get('unit', '')} | {f.metadata.get('provenance', '')} |"
            )
    return "\n".join(rows)


# =====================================================================================
# Controllers (controllers/, docs/controllers.md): the gains of every analytic controller
# and of the fault detector, each with its provenance.
# =====================================================================================


def _check_positive(obj: object, names: tuple[str, ...], allow_zero: tuple[str, ...] = ()) -> None:
    for name in names:
        v = getattr(obj, name)
        ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
        if not ok or v < 0.0 or (v == 0.0 and name not in allow_zero):
            raise ParameterError(
                f"{type(obj).__name__}.{name} must be a finite number "
                f"{'>= 0' if name in allow_zero else '> 0'}, got {v!r}"
            )


@dataclass(frozen=True)
class TDEControlParams:
    """ANFITSM-TDE (Eqs. 29, 33-35) and its special cases Hsia (rho = 0) and Jin (rho const).

    gamma > 0: adaptive rho by Eq. 33 (ANFITSM); gamma = 0: rho stays at rho0 (Jin if
    rho0 > 0, Hsia if rho0 = 0).
    """

    m_bar: float = _p(0.003, "Table II: M~ = 0.003 I (printed 'M', docs/paper.md slip 7)",
                      "kg m^2")
    mu: float = _p(10.0, "Table II: mu of Eq. 29", "1/s")
    c1: float = _p(7.0, "Table II: c1 of Eq. 29", "")
    c2: float = _p(6.0, "Table II: c2 of Eq. 29", "")
    r1: float = _p(9.0, "Table II: r1 (odd), 1 < r1/r2 < 2", "")
    r2: float = _p(7.0, "Table II: r2 (odd)", "")
    phi: float = _p(1.5, "Table II: exponent phi of Eq. 29 (> r1/r2: nonsingular)", "")
    vartheta: float = _p(8e5, "Table II: normaliser vartheta of Eq. 33 (printed phi_i there)", "")
    gamma: float = _p(
        1e6,
        "tuned: adaptation gain of Eq. 33 (not in the paper) by the fair-tuning procedure "
        "(python -m baselines.tuning; docs/controllers.md); 1e4-1e6 give the same result "
        "to 3 digits because rho sits at its cap",
        "",
    )
    rho0: float = _p(0.0, "chosen: rho(0) = 0, the adaptation starts from nothing", "1/s")
    rho_max: float = _p(
        5.0,
        "tuned: anti-windup cap on rho (Eq. 33 has none, docs/paper.md slip 8), by the "
        "fair-tuning procedure (docs/controllers.md); rho > ~20 1/s excites the TDE loop "
        "(time constant ~L lambda(M)/M~ ~ 30 ms) and the torque oscillates",
        "1/s",
    )
    leak: float = _p(
        0.0,
        "chosen: no leakage; rho is frozen (not leaked) while its actuator saturates",
        "1/s",
    )
    freeze: bool = _p(
        True,
        "chosen: anti-windup by conditional integration: rho_ii does not grow while "
        "actuator i saturated in the previous period (False: Eq. 33 as printed)",
        "",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("m_bar", "mu", "c1", "c2", "r1", "r2", "phi", "vartheta"),
                        allow_zero=("c1", "c2", "mu"))
        _check_positive(self, ("gamma", "rho0", "leak"), allow_zero=("gamma", "rho0", "leak"))
        if not (isinstance(self.rho_max, (int, float)) and self.rho_max > 0.0):
            raise ParameterError(f"rho_max must be > 0 (inf: no cap), got {self.rho_max!r}")
        if not 1.0 < self.r1 / self.r2 < 2.0:
            raise ParameterError(f"Eq. 29 needs 1 < r1/r2 < 2, got {self.r1}/{self.r2}")
        if not self.phi > self.r1 / self.r2:
            raise ParameterError(f"Eq. 29 needs phi > r1/r2 (nonsingular), got {self.phi}")
        if self.rho0 > self.rho_max:
            raise ParameterError(f"rho0 = {self.rho0} exceeds rho_max = {self.rho_max}")


@dataclass(frozen=True)
class JinParams:
    """The constant rho of Jin's TDC (Eq. 35 with rho = rho I, paper Section 6.1)."""

    rho: float = _p(5.0, "tuned: fair-tuning procedure (python -m baselines.tuning; "
                    "docs/controllers.md)", "1/s")

    def __post_init__(self) -> None:
        _check_positive(self, ("rho",), allow_zero=("rho",))


@dataclass(frozen=True)
class SMCParams:
    """Conventional SMC with a boundary layer on the nominal model (Slotine-Li form).

    s = e_dot + lam e;  tau = M^(Th_dd_d - lam e_dot) + C^ Th_dot + G^ - k sat(s / boundary).
    """

    lam: float = _p(20.0, "tuned: fair-tuning procedure (python -m baselines.tuning; "
                    "docs/controllers.md)", "1/s")
    k: float = _p(30.0, "tuned: fair-tuning procedure (grid top: k = tau_max)", "N m")
    boundary: float = _p(
        2.0,
        "tuned: fair-tuning procedure; boundary-layer width on s, k/boundary is the gain "
        "inside the layer",
        "rad/s",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("lam", "k", "boundary"), allow_zero=("k",))


@dataclass(frozen=True)
class CTCParams:
    """Computed-torque control on the nominal model: Kp = wn^2, Kd = 2 zeta wn."""

    omega_n: float = _p(20.0, "tuned: fair-tuning procedure (python -m baselines.tuning; "
                        "docs/controllers.md)", "rad/s")
    zeta: float = _p(1.0, "chosen: critical damping of the nominal error dynamics", "")

    def __post_init__(self) -> None:
        _check_positive(self, ("omega_n", "zeta"))


@dataclass(frozen=True)
class FDIParams:
    """TDE residual (Eq. 42) filtering and threshold calibration (Eq. 43)."""

    filter_time: float = _p(
        5e-3,
        "chosen: first-order low-pass on the residual, T = 5 ms: the backward-difference "
        "acceleration amplifies rate noise by ~lambda(M)/L; 5 ms keeps the delay to a few ms",
        "s",
    )
    margin: float = _p(
        1.5,
        "chosen: threshold = 1.5 x the largest filtered fault-free residual "
        "(docs/paper.md §FDI thresholds)",
        "",
    )
    floor: float = _p(
        0.2,
        "chosen: smallest threshold, so a noiseless exact model still has a dead band",
        "N m",
    )
    warmup: float = _p(
        0.02,
        "chosen: residual ignored for the first 20 ms (filter start-up and the TDE's "
        "initial gravity transient); faults before that cannot be told from the start",
        "s",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("filter_time", "margin", "floor", "warmup"),
                        allow_zero=("filter_time", "floor", "warmup"))


@dataclass(frozen=True)
class TuningParams:
    """The one fair-tuning procedure applied to every controller (docs/controllers.md).

    Each controller's free gains (those the paper does not give) are swept on a grid on
    the fault-free paper plant with sensor noise; the chosen point minimises ITAE
    (Eq. 45) among the points that (a) are never lost, (b) never touch the torque limit
    and (c) keep the mean step-to-step torque change of every actuator within
    ``chatter_budget``.  The gains so chosen are stored in this section.
    """

    noise_theta: float = _p(
        1e-5,
        "chosen: encoder-level angle noise, half the top of the random-scenario range "
        "(schonflies_env.scenario.RANDOM_RANGES); without noise no gain limit exists",
        "rad",
    )
    noise_theta_dot: float = _p(
        1e-3, "chosen: rate noise, half the top of the random-scenario range", "rad/s"
    )
    seed: int = _p(1, "chosen: noise seed of the tuning runs (deterministic)", "")
    chatter_budget: float = _p(
        0.03,
        "chosen: mean abs(tau_k - tau_(k-1)) <= 0.1 % of tau_max (0.03 N m) per control period "
        "on every actuator, i.e. TV <= 525 N m over the 3.5 s episode: a torque ripple a "
        "current loop resolves, set before comparing controllers",
        "N m",
    )

    def __post_init__(self) -> None:
        _check_positive(self, ("noise_theta", "noise_theta_dot", "chatter_budget"),
                        allow_zero=("noise_theta", "noise_theta_dot"))
