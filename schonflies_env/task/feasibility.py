"""Feasibility of a scenario on a reference: can *any* admissible command track it exactly?

The rule is physics, not a heuristic.  Exact tracking of the reference Θ_d(t) by the true
plant of the scenario (``scenario.plant_params(nominal)``, its wrench) needs, at every
sampling instant t_k = k L, the delivered torque of Eq. 16 (Eq. 26 with the fault moved to
the actuators)

    τ_req(t_k) = M(Θ_d) Θ̈_d + C(Θ_d, Θ̇_d) Θ̇_d + G(Θ_d) − J^T F_ext            (Eq. 16)

(:func:`schonflies_env.robot.dynamics.inverse_dynamics` on the true parameters, vectorised
over the samples).  Actuator i delivers f_i(c_i) for the saturated command c_i
(:mod:`schonflies_env.sim.faults`' table, ν of Eq. 27); the command that delivers τ_req is
the inverse of that map, actuator by actuator (every fault acts on its own actuator, and
Eq. 44's φ_i depends on the state and on c_i only):

=================  ======================================================================
kind               command c_i that delivers τ_i = τ_req,i (t ≥ onset)
=================  ======================================================================
healthy            c = τ
bias               c = τ − ν b
loss_of_effect.    c = τ / (1 − ν m); none if ν m = 1 and τ ≠ 0
stuck              c = (τ − ν m) / (1 − ν); none once ν = 1 unless τ = m  (see below)
drift              c = τ − m (t − onset)
intermittent       c = τ − m while on, τ while off; rated on the worst phase: max(|τ|, |τ − m|)
paper, i = 1, 2    c = τ + ν m φ_i(Θ_d, Θ̇_d)                                     (Eq. 44)
paper, i = 3, 4    c − ν m (0.3 c + 6 cos θ̇_i) = τ  ⇒  c = (τ + 6 ν m cos θ̇_i) / (1 − 0.3 ν m)
=================  ======================================================================

The scenario is *recoverable* when |c_i(t_k)| ≤ τ_max (1 − margin) for every actuator and
sample (then saturation never acts and the plant follows the reference up to ZOH/RK4
error), and no actuator is stuck.

**Stuck actuators are unrecoverable, always.**  Once ν = 1 a stuck actuator delivers its
stuck torque whatever it is commanded; exact tracking then requires τ_req,i(t) ≡ m for the
rest of the run, a set of measure zero (docs/paper.md §Stuck actuators: three motors for four
degrees of freedom).  Before ν reaches 1 the inverse exists but grows as 1/(1 − ν) =
e^{rate (t − onset)}: any finite limit is passed ln(τ_max/|τ − m|)/rate after the onset, and
the fault is permanent, so an episode that ends first hides the loss only by its horizon.
The rule rates every stuck fault unrecoverable (reason ``"stuck"``) and still reports the
inverse's numbers (the first time it leaves the limit, if inside the horizon; else the onset).

The margin is the headroom the tracking feedback needs on top of the exact feed-forward:
see :data:`FEASIBILITY_MARGIN`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from schonflies_env.robot import dynamics as dyn
from schonflies_env.robot.kinematics import raise_for_status
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task.trajectory import TrajectoryConfig, reference_table

FEASIBILITY_MARGIN = 0.10
"""chosen: 10 % of τ_max (3 N m at 30 N m) kept for the tracking feedback, because that is
what the analytic controllers use on top of the exact feed-forward on fault-free runs,
rounded up: max_t |τ_cmd − τ_req| / τ_max on the default path is 0.071 for the TDE laws
(ANFITSM-TDE, Hsia, Jin; at t = 0, where the TDE starts from τ = 0), 0.010 for SMC and CTC
(paper_nofault plant; 0.061 / ~2e-6 on the nominal plant); measured by
``tests/task/test_feasibility.py::test_margin_covers_fault_free_feedback``."""

STUCK_TOL = 1e-9
"""chosen: |τ_req − m| [N m] below which a fully stuck actuator (ν = 1) still delivers what
the reference needs at that sample (round-off of τ_req, ~1e-14 relative); informational
only: stuck faults are rated unrecoverable whatever the numbers."""


@dataclass(frozen=True)
class Feasibility:
    """The rule's verdict on one scenario and reference.

    :param recoverable: an admissible command tracks the reference exactly.
    :param reason: ``"ok"``, ``"stuck"``, or ``"limit"`` (a required command leaves
        τ_max (1 − margin)), ``"no-inverse"`` (no command delivers τ_req: total loss).
    :param first_infeasible_time: first sample [s] whose required command is out of the
        limit (or has no inverse); for ``"stuck"`` within the horizon the same, else the
        earliest stuck onset; None when recoverable.
    :param peak_ratio: per actuator, max_k |c_i(t_k)| / τ_max (inf: no inverse).
    :param margin: the margin the verdict used.
    :param limiting_actuator: 0-based actuator with the largest peak ratio.
    """

    recoverable: bool
    reason: str
    first_infeasible_time: float | None
    peak_ratio: tuple[float, float, float, float]
    margin: float
    limiting_actuator: int

    @property
    def detail(self) -> str:
        """One line for tables: verdict, limiting actuator (1-based), its peak ratio."""
        a = self.limiting_actuator
        t = "" if self.first_infeasible_time is None else f" at {self.first_infeasible_time:.3f} s"
        return f"{self.reason}: a{a + 1} peak |c|/τmax = {self.peak_ratio[a]:.3f}{t}"

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data (inf as the string "inf")."""
        return {
            "recoverable": self.recoverable,
            "reason": self.reason,
            "first_infeasible_time": self.first_infeasible_time,
            "peak_ratio": [r if np.isfinite(r) else "inf" for r in self.peak_ratio],
            "margin": self.margin,
            "limiting_actuator": self.limiting_actuator,
        }


def _joint_torque(p: np.ndarray, ref: dict, wrench: np.ndarray | None) -> np.ndarray:
    """Eq. 16 on the reference's own (Θ_d, Θ̇_d, 𝒳_d) for the parameter row ``p``: the
    terms of ``dynamics.inverse_dynamics`` in one compiled call (IK is not re-solved)."""
    out = dyn.joint_model_rows(p, np.ascontiguousarray(ref["theta_d"]),
                               np.ascontiguousarray(ref["theta_dot_d"]),
                               np.array(ref["X"], dtype=float, order="C"), False)
    if np.any(out["status"] != 0):
        raise_for_status(out["status"], out["pose"], "required_torque")
    tau = np.einsum("nij,nj->ni", out["M"], ref["theta_ddot_d"]) + out["coriolis"]
    tau += out["gravity"]
    if wrench is not None:
        tau -= np.einsum("nji,j->ni", out["J"], wrench)
    return tau


@lru_cache(maxsize=16)
def _torque_basis(nominal: RobotParams, trajectory: TrajectoryConfig,
                  sample_time: float) -> tuple[np.ndarray, ...]:
    """τ_req at (mass_scale, payload) = (1, 0), its change per unit mass scale and per kg of
    payload, and J^T per sample (for the wrench term), all read-only.

    Eq. 16 is linear in the inertial parameters (M, C Θ̇, G all are; J is geometric) and
    ``RobotParams.perturbed`` makes those affine in (mass_scale, payload), so
    τ_req(s, q) = τ(1, 0) + (s − 1) ∂_s τ + q ∂_q τ exactly; ``tests/task/test_feasibility.py``
    checks it against ``dynamics.inverse_dynamics`` on random scenarios.
    """
    ref = reference_table(nominal, trajectory, sample_time)
    t0 = _joint_torque(nominal.perturbed(1.0, 0.0).as_array(), ref, None)
    ts = _joint_torque(nominal.perturbed(2.0, 0.0).as_array(), ref, None) - t0
    tq = _joint_torque(nominal.perturbed(1.0, 1.0).as_array(), ref, None) - t0
    out = dyn.joint_model_rows(nominal.as_array(), np.ascontiguousarray(ref["theta_d"]),
                               np.ascontiguousarray(ref["theta_dot_d"]),
                               np.array(ref["X"], dtype=float, order="C"), False)
    jt = np.ascontiguousarray(np.swapaxes(out["J"], 1, 2))
    for a in (t0, ts, tq, jt):
        a.setflags(write=False)
    return t0, ts, tq, jt


def required_torque(scenario: Scenario, nominal: RobotParams | None = None,
                    trajectory: TrajectoryConfig | None = None,
                    sim: SimConfig | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """(t, τ_req, ref): the torque the true plant needs to follow the reference exactly.

    τ_req (K+1, 4) by Eq. 16 on ``scenario.plant_params(nominal)`` with the scenario's
    wrench (F = −J^T F_ext), at the reference's samples t_k = k L (``reference_table``,
    which ``ref`` is).  Evaluated through the affine basis of :func:`_torque_basis`.
    """
    nominal = nominal or RobotParams()
    trajectory = trajectory or TrajectoryConfig()
    sim = sim or SimConfig()
    ref = reference_table(nominal, trajectory, sim.sample_time)
    t0, ts, tq, jt = _torque_basis(nominal, trajectory, float(sim.sample_time))
    tau = t0 + (scenario.mass_scale - 1.0) * ts + scenario.payload * tq
    if any(w != 0.0 for w in scenario.wrench):
        tau = tau - jt @ np.asarray(scenario.wrench, float)
    return ref["t"], tau, ref


def _nu(t: np.ndarray, onset: float, rate: float) -> np.ndarray:
    """ν(t) of Eq. 27 as the kernel computes it (0 before the onset, a step if rate = 0)."""
    dt = t - onset
    if rate > 0.0:
        nu = 1.0 - np.exp(-rate * np.maximum(dt, 0.0))
    else:
        nu = np.ones_like(t)
    return np.where(t < onset, 0.0, nu)


def required_command(scenario: Scenario, t: np.ndarray, tau_req: np.ndarray,
                     ref: dict) -> tuple[np.ndarray, np.ndarray]:
    """(c, envelope): the command that delivers τ_req under the scenario's faults.

    ``c`` (K+1, 4) is the exact inverse of the delivered-torque map (module table; the
    intermittent fault with its actual phase; ±inf/NaN-free: inf where no command exists);
    ``envelope`` (K+1, 4) is what the rule checks: |c|, except for an intermittent fault,
    max(|τ|, |τ − m|) after its onset (worst phase).
    """
    c = np.array(tau_req, dtype=float, copy=True)
    env = np.abs(c)
    th, thd = ref["theta_d"], ref["theta_dot_d"]
    for f in scenario.faults:
        i = f.actuator
        tau = tau_req[:, i]
        nu = _nu(t, f.onset, f.rate)
        on = t >= f.onset
        m = f.magnitude
        if f.kind == "bias":
            ci = tau - nu * m
        elif f.kind == "loss_of_effectiveness":
            g = 1.0 - nu * m
            with np.errstate(divide="ignore", invalid="ignore"):
                ci = np.where(g > 0.0, tau / np.where(g > 0.0, g, 1.0),
                              np.where(tau == 0.0, 0.0, np.inf))
        elif f.kind == "stuck":
            g = 1.0 - nu
            with np.errstate(divide="ignore", invalid="ignore"):
                ci = np.where(g > 0.0, (tau - nu * m) / np.where(g > 0.0, g, 1.0),
                              np.where(np.abs(tau - m) <= STUCK_TOL, 0.0, np.inf))
        elif f.kind == "drift":
            ci = np.where(on, tau - m * (t - f.onset), tau)
        elif f.kind == "intermittent":
            dt = t - f.onset
            phase = dt - f.period * np.floor(dt / f.period)
            active = on & (phase < f.duty * f.period)
            ci = np.where(active, tau - m, tau)
            c[:, i] = ci
            env[:, i] = np.where(on, np.maximum(np.abs(tau), np.abs(tau - m)), np.abs(tau))
            continue
        elif f.kind == "paper":
            if i == 0:
                phi = 2.0 * th[:, 1] ** 2 + 5.0 * thd[:, 0] * th[:, 2] + 14.0 * np.sin(thd[:, 2])
                ci = tau + nu * m * phi
            elif i == 1:
                phi = 20.0 * th[:, 0] ** 2 + 15.0 * thd[:, 2] + 14.0 * np.cos(th[:, 0])
                ci = tau + nu * m * phi
            else:
                g = 1.0 - 0.3 * nu * m
                num = tau + 6.0 * nu * m * np.cos(thd[:, i])
                with np.errstate(divide="ignore", invalid="ignore"):
                    ci = np.where(g > 0.0, num / np.where(g > 0.0, g, 1.0), np.inf)
        else:  # pragma: no cover - Fault validates its kind
            raise ValueError(f"unknown fault kind {f.kind!r}")
        c[:, i] = ci
        env[:, i] = np.abs(ci)
    return c, env


def feasibility(scenario: Scenario, nominal: RobotParams | None = None,
                trajectory: TrajectoryConfig | None = None, sim: SimConfig | None = None,
                margin: float = FEASIBILITY_MARGIN) -> Feasibility:
    """The rule (module docstring) on one scenario and reference.

    Checks the samples t_0 .. t_{K-1} whose commands are applied (the command at t_K is
    never held over a period).
    """
    if not 0.0 <= margin < 1.0:
        raise ValueError(f"margin must lie in [0, 1), got {margin}")
    sim = sim or SimConfig()
    t, tau, ref = required_torque(scenario, nominal, trajectory, sim)
    _, env = required_command(scenario, t, tau, ref)
    env = env[:-1]
    ts = t[:-1]
    peak = env.max(axis=0) / sim.tau_max
    limit = sim.tau_max * (1.0 - margin)
    bad = ~(env <= limit)  # inf counts as bad
    rows = np.flatnonzero(bad.any(axis=1))
    t_bad = float(ts[rows[0]]) if rows.size else None
    limiting = int(np.argmax(np.where(np.isfinite(peak), peak, np.finfo(float).max)))
    stuck = [f for f in scenario.faults if f.kind == "stuck"]
    peak_t = tuple(float(x) for x in peak)
    if stuck:
        when = t_bad if t_bad is not None else min(f.onset for f in stuck)
        return Feasibility(False, "stuck", when, peak_t, margin,  # type: ignore[arg-type]
                           int(stuck[0].actuator) if t_bad is None else limiting)
    if rows.size:
        reason = "no-inverse" if not np.isfinite(env[rows[0]]).all() else "limit"
        return Feasibility(False, reason, t_bad, peak_t, margin, limiting)  # type: ignore[arg-type]
    return Feasibility(True, "ok", None, peak_t, margin, limiting)  # type: ignore[arg-type]


__all__ = ["FEASIBILITY_MARGIN", "Feasibility", "feasibility", "required_command",
           "required_torque"]
