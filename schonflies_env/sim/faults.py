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

from dataclasses import asdict, dataclass, fields

import numpy as np

from schonflies_env.robot import kernels as K
from schonflies_env.robot import validation as V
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


MAGNITUDE_BOUND: dict[str, str | None] = {
    "bias": "torque_magnitude",
    "loss_of_effectiveness": None,  # a fraction in [0, 1]
    "stuck": "torque_magnitude",
    "drift": "drift_magnitude",
    "intermittent": "torque_magnitude",
    "paper": "paper_magnitude",
}
"""The plausibility bound (schonflies_env.robot.validation.BOUNDS) of each kind's magnitude."""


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
        err = ScenarioError
        kind = V.text(self.kind, "fault kind", error=err)
        if kind not in FAULT_KINDS:
            raise ScenarioError(
                f"unknown fault type {kind!r:.60}; known: {', '.join(sorted(FAULT_KINDS))}"
            )
        set_ = object.__setattr__
        set_(self, "actuator", V.integer(self.actuator, "fault actuator", lo=0, hi=3, error=err))
        set_(self, "onset", V.bounded(self.onset, "fault onset", "onset", err))
        bound = MAGNITUDE_BOUND[kind]
        if bound is None:
            set_(self, "magnitude", V.real(self.magnitude, "fault magnitude (lost fraction)",
                                           lo=0.0, hi=1.0, error=err))
        else:
            set_(self, "magnitude", V.bounded(self.magnitude, f"fault magnitude ({kind})",
                                              bound, err))
        set_(self, "rate", V.bounded(self.rate, "fault rate", "rate", err))
        set_(self, "period", V.bounded(self.period, "fault period", "period", err))
        set_(self, "duty", V.bounded(self.duty, "fault duty", "duty", err))

    def row(self) -> np.ndarray:
        """The kernel's row: kind, onset, magnitude, rate, period, duty."""
        return np.array(
            [FAULT_KINDS[self.kind], self.onset, self.magnitude, self.rate, self.period, self.duty],
            dtype=np.float64,
        )

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: object, where: str = "fault") -> Fault:
        """A fault from a JSON object; every malformed input is a ScenarioError naming
        ``where`` (e.g. ``faults[1]``) and the field."""
        if not isinstance(d, dict):
            raise ScenarioError(f"{where} must be an object with keys actuator, kind, ..., "
                                f"got {type(d).__name__}")
        known = [f.name for f in fields(cls)]
        extra = [k for k in d if k not in known]
        if extra:
            raise ScenarioError(f"{where}: unknown keys {sorted(map(str, extra))}; "
                                f"known: {known}")
        missing = [k for k in ("actuator", "kind") if k not in d]
        if missing:
            raise ScenarioError(f"{where}: missing {missing}")
        try:
            return cls(**d)
        except ScenarioError as exc:
            raise ScenarioError(f"{where}: {exc}") from None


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
