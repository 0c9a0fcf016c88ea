"""Every number of the model in one place, each with its provenance.

The robot (Table I of the paper) is a frozen :class:`RobotParams`.  The plant and the
controllers' *nominal* model are two instances of the same type, so model mismatch
(the uncertainty sigma of Eq. 26) is simply two different values (see
:meth:`RobotParams.perturbed`).  Values the paper does not give are marked
``chosen: ... because ...``.  :func:`provenance_table` renders all of them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

import numpy as np

from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ParameterError  # noqa: F401  (re-exported)

# Layout of the flat float64 array handed to the compiled kernels (see RobotParams.as_array).
P_L1, P_L2, P_L3, P_L4, P_L5, P_IA, P_ME, P_IEYY, P_GA, P_GME = range(10)
N_PARAMS = 10

# The plant's row continues with its drive train (schonflies_env.sim.fidelity.drive_row):
# joint friction (viscous, Coulomb, static - Coulomb, 1 / Stribeck velocity, width^2), the
# torque loop's decay over half and a whole integration step, the gear efficiency (these
# rows are copied into the block scratch, N_BLOCK_PARAMS), then whether any drive effect is
# on, the command and measurement delays [periods], the encoder's quantum at the joint
# [rad] (0: exact angles) and the velocity filter's weight per period (1: no filter).
(P_FV, P_FC, P_FSC, P_IVS, P_EPS2, P_LAG1, P_LAG2, P_ETA, P_DRIVE, P_DCMD, P_DMEAS, P_QUANT,
 P_VALPHA) = range(N_PARAMS, N_PARAMS + 13)
N_BLOCK_PARAMS = P_ETA + 1
"""Rows of the plant's parameter row that the integrator's block reads."""
N_PLANT_PARAMS = N_PARAMS + 13
"""Length of a plant's parameter row (robot, then drive train)."""
MAX_DELAY = 25
"""chosen: at most 25 control periods (5 ms) of command or measurement delay: five times
the worn level's longest; the delay lines are rings of MAX_DELAY + 1 samples per robot."""


def param(default: float, provenance: str, unit: str = "") -> float:
    """A dataclass field with its provenance and unit (see :func:`provenance_table`)."""
    return field(default=default, metadata={"provenance": provenance, "unit": unit})


@dataclass(frozen=True)
class RobotParams:
    """Geometry and inertia of the modified Veloce (Table I; layout from docs/model.md).

    The lower links are point masses split half at the elbow and half at the platform
    (Section 4); the upper arm is a uniform rod (Eqs. 10 and 12).
    """

    l1: float = param(0.2, "Table I: base radius, O to A_i", "m")
    l2: float = param(0.3, "Table I: upper arm A_i B_i", "m")
    l3: float = param(0.8, "Table I: lower (SS)^2 parallelogram B_i C_i", "m")
    l4: float = param(0.11, "Table I: platform half-length along x'", "m")
    l5: float = param(0.11, "Table I: platform shift of arms 2/4 along Y", "m")
    m_u: float = param(0.4, "Table I: upper arm mass", "kg")
    m_l: float = param(0.2, "Table I: lower link mass (lumped half at each end)", "kg")
    m_p: float = param(0.1, "Table I: moving platform mass", "kg")
    i_pyy: float = param(1.56e-3, "Table I: platform inertia about its y axis", "kg m^2")
    payload: float = param(
        0.0, "chosen: 0 for the nominal robot; a scenario adds a payload to the plant", "kg"
    )
    g: float = param(9.81, "standard gravity along +Z (Z down, docs/geometry.md §Frames)", "m/s^2")

    def __post_init__(self) -> None:
        kinds = {"l1": "length", "l2": "length", "l3": "length", "l4": "length",
                 "l5": "length", "m_u": "mass", "m_l": "mass", "m_p": "mass",
                 "i_pyy": "inertia", "payload": "robot_payload", "g": "gravity"}
        for name, bound in kinds.items():
            object.__setattr__(self, name, V.bounded(getattr(self, name),
                                                     f"RobotParams.{name}", bound))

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
        mass_scale = V.bounded(mass_scale, "mass_scale", "mass_scale")
        payload = V.bounded(payload, "payload", "payload")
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

    sample_time: float = param(
        2e-4,
        "chosen: L = 0.2 ms because Table II's M~ = 0.003 I gives a TDE loop time constant "
        "~L*lambda_max(M)/M~; at 1 ms the estimator-based laws chatter (docs/paper.md §TDE lag)",
        "s",
    )
    substeps: int = param(
        1,
        "chosen: one RK4 step per control period (h = L = 0.2 ms): the task-space state "
        "with closed-form IK is smooth, h = 0.2 ms agrees with 20 substeps to ~3e-14 rad "
        "over 1 s (measured; tests/sim/test_simulator.py asserts <= 1e-9 rad), where a "
        "joint-space engine needs 0.1 ms",
        "",
    )
    tau_max: float = param(
        30.0,
        "chosen: 30 N m, above the ~23 N m peak that Eq. 44 demands on actuator 2 so the "
        "paper's fault is compensable (docs/paper.md §Torque limit), with 30 % margin",
        "N m",
    )

    def __post_init__(self) -> None:
        object.__setattr__(self, "sample_time", V.bounded(self.sample_time,
                                                          "SimConfig.sample_time",
                                                          "sample_time"))
        object.__setattr__(self, "substeps", V.integer(self.substeps, "SimConfig.substeps",
                                                       lo=1, hi=V.MAX_SUBSTEPS))
        object.__setattr__(self, "tau_max", V.bounded(self.tau_max, "SimConfig.tau_max",
                                                      "tau_max"))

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

# Forward kinematics (Newton on the four loop constraints, docs/model.md).
FK_TOL = 1e-15
"""chosen: converged when max_i |f_i| / l3^2 <= 1e-15, a few ulps of the constraint
|C_i - B_i|^2 = l3^2: the controllers' model then matches the plant to round-off."""
FK_MAX_ITER = 30
"""chosen: Newton iterations before NOT_CONVERGED; from a warm start (the previous control
period's pose, 1e-4 off) it converges in 2-3, from HOME_POSE anywhere in WORKSPACE in <= 5
(2,000 random poses), so 30 leaves a wide margin."""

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
