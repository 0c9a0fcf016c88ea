"""Actuator faults (Eqs. 26-27, 44) and a taxonomy beyond the paper, as plain data.

The plant obeys M Θ̈ + C Θ̇ + G + F + Φ + σ = τ (Eq. 26), i.e. an actuator commanded
with the (saturated) torque τ_i delivers τ_i - Φ_i.  Each fault below says what actuator
i delivers; ν(t) = 1 - exp(-rate (t - onset)) for t >= onset (Eq. 27, printed garbled in
the paper), ν = 1 (a step) when rate = 0.  Before the onset every actuator is healthy.

=================  ===========================================  =====================
kind               delivered torque for t >= onset              magnitude means
=================  ===========================================  =====================
bias               τ_i + ν · magnitude                          offset [N m]
loss_of_effect.    (1 - ν · magnitude) · τ_i                    lost fraction in [0, 1]
stuck              τ_i + ν · (magnitude - τ_i)                  torque it sticks at [N m]
drift              τ_i + magnitude · (t - onset)  (no ν)        slope [N m / s]
intermittent       τ_i + magnitude while (t-onset) mod period   offset [N m]
                   < duty · period, else τ_i
paper              τ_i - ν · magnitude · φ_i(Θ, Θ̇, τ)  (Eq. 44)  scale of φ (1 = paper)
=================  ===========================================  =====================

The fault is evaluated at each sampling instant from the state at that instant and held,
like the command, over the control period (zero-order hold).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from schonflies_env.robot import kernels as K
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import PAPER_FAULT_ONSET, PAPER_FAULT_RATE

FAULT_KINDS: dict[str, int] = {
    "bias": K.F_BIAS,
    "loss_of_effectiveness": K.F_LOE,
    "stuck": K.F_STUCK,
    "drift": K.F_DRIFT,
    "intermittent": K.F_INTERMITTENT,
    "paper": K.F_PAPER,
}


@dataclass(frozen=True)
class Fault:
    """One fault on one actuator (index 0..3)."""

    actuator: int
    kind: str
    onset: float = PAPER_FAULT_ONSET
    magnitude: float = 1.0
    rate: float = 0.0
    period: float = 0.1
    duty: float = 0.5

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ScenarioError(
                f"unknown fault type {self.kind!r}; known: {', '.join(sorted(FAULT_KINDS))}"
            )
        if isinstance(self.actuator, bool) or int(self.actuator) != self.actuator or not (
            0 <= self.actuator <= 3
        ):
            raise ScenarioError(f"fault actuator must be 0, 1, 2 or 3, got {self.actuator!r}")
        for name in ("onset", "magnitude", "rate", "period", "duty"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"fault {name} must be a finite number, got {v!r}")
        if self.onset < 0.0 or self.rate < 0.0:
            raise ScenarioError("fault onset and rate must be >= 0")
        if self.kind == "loss_of_effectiveness" and not (0.0 <= self.magnitude <= 1.0):
            raise ScenarioError(f"loss of effectiveness must be in [0, 1], got {self.magnitude}")
        if self.kind == "intermittent" and not (self.period > 0.0 and 0.0 <= self.duty <= 1.0):
            raise ScenarioError("intermittent fault needs period > 0 and 0 <= duty <= 1")

    def row(self) -> np.ndarray:
        """The kernel's row: kind, onset, magnitude, rate, period, duty."""
        return np.array(
            [FAULT_KINDS[self.kind], self.onset, self.magnitude, self.rate, self.period, self.duty],
            dtype=np.float64,
        )

    def to_dict(self) -> dict:
        return asdict(self)


def paper_faults(onset: float = PAPER_FAULT_ONSET, rate: float = PAPER_FAULT_RATE) -> tuple:
    """The complex fault of Eq. 44 on all four actuators, time profile of Eq. 27."""
    return tuple(Fault(i, "paper", onset=onset, magnitude=1.0, rate=rate) for i in range(4))


def fault_table(faults: tuple[Fault, ...] | list[Fault]) -> np.ndarray:
    """(4, 6) kernel rows; actuators without a fault get kind 0 (healthy).

    :raises ScenarioError: when two faults name the same actuator.
    """
    rows = np.zeros((4, K.N_FAULT_COLS))
    seen: set[int] = set()
    for f in faults:
        if f.actuator in seen:
            raise ScenarioError(f"two faults on actuator {f.actuator}: one per actuator")
        seen.add(f.actuator)
        rows[f.actuator] = f.row()
    return rows


def delivered_torque(
    faults: tuple[Fault, ...] | list[Fault],
    t: float,
    tau: np.ndarray,
    theta: np.ndarray,
    theta_dot: np.ndarray,
) -> np.ndarray:
    """What the four actuators deliver for the saturated command ``tau`` at time t.

    The same kernel the plant runs; exposed for tests, FDI ground truth and plots.
    """
    rows = fault_table(faults)
    tau = np.asarray(tau, float)
    th = np.asarray(theta, float)
    thd = np.asarray(theta_dot, float)
    return np.array([K.fault_torque(rows, i, float(t), tau, th, thd) for i in range(4)])
