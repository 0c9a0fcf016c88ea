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

Actuator numbering: wherever a person reads or writes a fault — scenario dicts and JSON,
reset info, tables, docs — actuators are **a1..a4**, ``"actuator": 1..4`` (1-based).  In
Python, :attr:`Fault.actuator` is the 0-based array index 0..3 (as every (4,) array of the
kernels and the info); ``Fault.label`` gives "a1".."a4".  A dict may give the 0-based index
instead under the explicit key ``"actuator_index"`` (never both).

A fault's dict holds only the fields its kind uses (:data:`FAULT_FIELDS`): a bias has no
period or duty, a drift no rate.  Fields a kind does not use are reset to their defaults
in the object and refused in a dict.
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

FAULT_FIELDS: dict[str, tuple[str, ...]] = {
    "bias": ("onset", "magnitude", "rate"),
    "loss_of_effectiveness": ("onset", "magnitude", "rate"),
    "stuck": ("onset", "magnitude", "rate"),
    "drift": ("onset", "magnitude"),
    "intermittent": ("onset", "magnitude", "period", "duty"),
    "paper": ("onset", "magnitude", "rate"),
}
"""The parameters each kind uses in the kernel (``robot.kernels.fault_torque``)."""


@dataclass(frozen=True)
class Fault:
    """One fault on one actuator (``actuator``: the 0-based index 0..3; a1..a4 in dicts,
    JSON and info, see the module docstring)."""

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
        for f in fields(self):  # a parameter the kind does not use: its default
            if f.name not in ("actuator", "kind") and f.name not in FAULT_FIELDS[kind]:
                set_(self, f.name, f.default)

    @property
    def label(self) -> str:
        """The actuator as the docs and tables name it: "a1".."a4"."""
        return f"a{self.actuator + 1}"

    def row(self) -> np.ndarray:
        """The kernel's row: kind, onset, magnitude, rate, period, duty."""
        return np.array(
            [FAULT_KINDS[self.kind], self.onset, self.magnitude, self.rate, self.period, self.duty],
            dtype=np.float64,
        )

    def to_dict(self) -> dict:
        """Plain data: 1-based ``actuator`` (1..4), ``kind`` and only the kind's fields."""
        d = asdict(self)
        out: dict = {"actuator": self.actuator + 1, "kind": self.kind}
        out.update((k, d[k]) for k in FAULT_FIELDS[self.kind])
        return out

    @classmethod
    def from_dict(cls, d: object, where: str = "fault") -> Fault:
        """A fault from a JSON object: ``actuator`` 1..4 (or the 0-based ``actuator_index``
        0..3), ``kind`` and the kind's fields; every malformed input is a ScenarioError
        naming ``where`` (e.g. ``faults[1]``) and the field."""
        if not isinstance(d, dict):
            raise ScenarioError(f"{where} must be an object with keys actuator, kind, ..., "
                                f"got {type(d).__name__}")
        known = ["actuator", "actuator_index"] + [f.name for f in fields(cls)][1:]
        extra = [k for k in d if k not in known]
        if extra:
            raise ScenarioError(f"{where}: unknown keys {sorted(map(str, extra))}; "
                                f"known: {known}")
        if "kind" not in d or ("actuator" not in d and "actuator_index" not in d):
            raise ScenarioError(f"{where}: missing {'kind' if 'kind' in d else 'actuator'} "
                                "(actuator: 1..4 as a1..a4)")
        if "actuator" in d and "actuator_index" in d:
            raise ScenarioError(f"{where}: give actuator (1..4) or actuator_index (0..3), "
                                "not both")
        kw = {k: v for k, v in d.items() if k not in ("actuator", "actuator_index")}
        kind = kw["kind"]
        if isinstance(kind, str) and kind in FAULT_FIELDS:
            unused = [k for k in kw if k != "kind" and k not in FAULT_FIELDS[kind]]
            if unused:
                raise ScenarioError(f"{where}: a {kind} fault has no {sorted(unused)} (its "
                                    f"fields: {', '.join(FAULT_FIELDS[kind])})")
        try:
            if "actuator" in d:
                n = V.integer(d["actuator"], "fault actuator (1..4)", lo=1, hi=4,
                              error=ScenarioError)
                return cls(actuator=n - 1, **kw)
            return cls(actuator=d["actuator_index"], **kw)
        except ScenarioError as exc:
            msg = str(exc)
            if "actuator" in d and d["actuator"] == 0 and not isinstance(d["actuator"], bool):
                msg += ("; actuators are numbered 1..4 (a1..a4) since 0.2.0: a 0-based "
                        "index goes under 'actuator_index'")
            raise ScenarioError(f"{where}: {msg}") from None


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
            raise ScenarioError(f"two faults on actuator {f.label}: one per actuator")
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
