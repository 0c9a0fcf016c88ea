"""A batch of episodes: plant + reference + ITAE reward + termination, in one compiled step.

:class:`EpisodeBatch` is the single code path behind the Gymnasium environment (N = 1),
the native vector environments (N > 1), the residual-RL core
(:mod:`schonflies_env.envs.residual`) and the experiment rollouts.  One control period of one
episode:

1. action a in [-1, 1]^4 (clipped) -> command τ = τ_max a; the plant saturates,
   applies the fault and integrates one control period L (:mod:`schonflies_env.robot.kernels`);
2. the true joint error e_k = Θ(t_k) - Θ_d(t_k) at the end of the period gives the
   per-step contributions to Eq. 45 on the sample grid (right-endpoint rule):
   ITAE += t_k |e_k|_1 L,  ITASE += t_k |e_k|_2^2 L,  IASE += |e_k|_2^2 L;
3. reward r_k = -reward_scale (t_k |e_k|_1 + effort_weight |a_k|_2^2) L, so that with
   the default effort_weight = 0 the undiscounted return is -reward_scale ITAE;
4. the episode is *terminated* when the robot is lost (|e_k|_inf > error_bound, or the
   pose becomes unreachable/singular) and *truncated* at the end of the reference.
   A terminated episode is charged, on its last step, as if every remaining step had
   |e|_1 = 4 error_bound and |a|_2^2 = 4 (the most an in-bounds step can cost), so
   ending early never pays: its return is at most that of an episode that stays at the
   bound, at full torque, to the end.

One call of :meth:`EpisodeBatch.step` may hold the action over ``periods`` control
periods (the agent period of a torque-commanding agent, :mod:`schonflies_env.envs.residual`);
the reward is then the sum over the periods and an episode that ends inside stops there.
With ``skip_ended=True`` episodes that have already ended are left untouched (reward 0),
which is how the residual core runs a batch whose episodes end at different periods.

The measurement noise is drawn from the plant's per-robot stream
(:class:`~schonflies_env.sim.plant.Plant`, blocks of ``NOISE_BLOCK`` samples) and consumed
inside the compiled step, one sample per control period, so a noisy episode costs no
Python work per step and its noise sequence is the plant's, whatever ``periods`` is.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from schonflies_env.robot import kernels as K
from schonflies_env.robot.array_table import (
    B1_1D,
    F8_1D,
    F8_2D,
    F8_3D,
    I8_1D,
    I8_2D,
    ArrayTable,
    b1_1d,
    entry_point,
    f8_1d,
    f8_2d,
    f8_3d,
    i8_1d,
    i8_2d,
)
from schonflies_env.robot.compile_notice import notice, refresh
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import ERROR_BOUND, RobotParams, SimConfig
from schonflies_env.sim import plant as plant_module
from schonflies_env.sim.fidelity import Fidelity, FidelitySpec, resolve_fidelity
from schonflies_env.sim.plant import NOISE_BLOCK, Plant, plant_period, plant_row, take_noise
from schonflies_env.sim.scenario import Scenario
from schonflies_env.task import observation as O
from schonflies_env.task.trajectory import TrajectoryConfig, reference_table

LOST = -1  # status of an episode whose tracking error left the bound

_kw = {"cache": True, "nogil": True, "error_model": "numpy"}


# Columns of the packed per-episode float outputs OUT (start columns for the kernels).
OUT_REWARD, OUT_ITAE, OUT_ITASE, OUT_IASE = 0, 1, 2, 3
OUT_TASK0 = 4  # 𝒳 - 𝒳_d at the current instant (4)
OUT_TORQUE0 = 8  # saturated command τ of the last period [N m] (4)
OUT_FAULT0 = 12  # Φ = commanded - delivered torque of the last period [N m] (4)
OUT_PERIODS = 16  # control periods stepped by the last call
OUT_DIM = 17
OUT_TASK = slice(OUT_TASK0, OUT_TASK0 + 4)
OUT_TORQUE = slice(OUT_TORQUE0, OUT_TORQUE0 + 4)
OUT_FAULT = slice(OUT_FAULT0, OUT_FAULT0 + 4)

# Columns of the per-sample reference table REF: [Θ_d, Θ̇_d, Θ̈_d] in the observation's
# order (12 columns), then the task-space reference 𝒳_d (4).
REF_OBS = slice(0, 12)
REF_X0 = 12

# Columns of the scalar configuration CFG.
CFG_TAU_MAX, CFG_H, CFG_NSUB, CFG_L, CFG_K_END, CFG_ERR_BOUND, CFG_SCALE, CFG_EFFORT = range(8)
CFG_DIM = 8
# Columns of FLAGS: plant status, terminated, truncated, and which faults have begun as bits
# (bit i: actuator i's fault had begun at the last period's start, t >= onset).
FL_STATUS, FL_TERM, FL_TRUNC, FL_ACTIVE = 0, 1, 2, 3
FL_DIM = 4
_BITS = 1 << np.arange(4)  # FL_ACTIVE's bit of each actuator

MAX_REWARD_SCALE = 1e9
"""chosen: the raw reward is ~1e-8 per period (the RL recipe scales it by 100); 1e9 makes it
~10, and with MAX_EFFORT_WEIGHT the largest reward an episode can earn (the termination
charge of a whole episode at full effort, ~1e16) stays far from overflow."""
MAX_EFFORT_WEIGHT = 1e6
"""chosen: |a|^2 <= 4 against t |e|_1 ~ 1e-4 per period: a weight of 1e6 already makes the
effort term dominate any tracking error by 1e10."""

AUTO_MIN_EPISODES = 64
"""From this many episodes on, ``parallel=None`` lets the batch pick its kernel."""
AUTO_PROBE_FIRST = 5  # the first probe (the threaded kernel's first call loads it)
AUTO_PROBE_EVERY = 100
AUTO_PROBE_MAX = 12_800
"""chosen: a probe runs AUTO_PROBE_LEN calls of the kernel not in use, the next one
AUTO_PROBE_EVERY calls later, doubling up to AUTO_PROBE_MAX while probes lose: when
threading collapses (30x slower) probes cost < 1 % once backed off, and a machine that
frees up is noticed within AUTO_PROBE_MAX calls."""
AUTO_PROBE_LEN = 3

# Return codes of the batch kernels.
RC_OK, RC_NONFINITE, RC_ENDED, RC_REFILL = 0, 1, 2, 3


@njit(inline="always", **_kw)
def _pre(n, ACT, KIDX, NBLK, NPOS, NOISY, CFG, TC, T, NOISE, A2):
    """Before the plant's period: command τ = τ_max clip(a), its time, its noise sample."""
    tau_max = CFG[CFG_TAU_MAX]
    a2 = 0.0
    for i in range(4):
        a = ACT[n, i]
        a = 1.0 if a > 1.0 else (-1.0 if a < -1.0 else a)
        a2 += a * a
        TC[n, i] = tau_max * a
    A2[n] = a2
    T[n] = KIDX[n] * CFG[CFG_L]
    take_noise(n, NBLK, NPOS, NOISY, NOISE)


@njit(inline="always", **_kw)
def _post(n, st, S, JS, KIDX, F, TOUT, OBS, OUT, FLAGS, REF, CFG, T, A2):
    """After the plant's period: error, Eq. 45 sums, reward, termination, observation."""
    L = CFG[CFG_L]
    err_bound = CFG[CFG_ERR_BOUND]
    scale = CFG[CFG_SCALE]
    effort = CFG[CFG_EFFORT]
    k_end = int(CFG[CFG_K_END])
    t0 = T[n]
    a2 = A2[n]
    k = KIDX[n] + 1
    KIDX[n] = k
    t = k * L
    e1 = 0.0
    e2 = 0.0
    einf = 0.0
    for i in range(4):
        e = JS[n, i] - REF[k, i]
        ae = abs(e)
        e1 += ae
        e2 += e * e
        einf = max(einf, ae)
    active = 0
    for j in range(4):
        OUT[n, OUT_TASK0 + j] = S[n, j] - REF[k, REF_X0 + j]
        OUT[n, OUT_TORQUE0 + j] = TOUT[n, j]
        OUT[n, OUT_FAULT0 + j] = TOUT[n, j] - TOUT[n, 4 + j]
        if F[n, j, K.FK_KIND] != K.F_NONE and t0 >= F[n, j, K.FK_ONSET]:
            active |= 1 << j
    FLAGS[n, FL_ACTIVE] = active
    lost = st != K.OK or not (einf <= err_bound)
    if lost:
        # Charge this step and every remaining one at the bound (or worse, if worse).
        e1 = max(e1, 4.0 * err_bound) if st == K.OK else 4.0 * err_bound
        a2 = 4.0
        rest = 0.0  # sum of t_j for j = k+1 .. k_end
        if k_end > k:
            rest = L * (k_end * (k_end + 1) - k * (k + 1)) * 0.5
        r = -scale * ((t * e1 + effort * a2) * L
                      + (4.0 * err_bound * rest + effort * 4.0 * (k_end - k)) * L)
        FLAGS[n, FL_STATUS] = LOST if st == K.OK else st
    else:
        r = -scale * (t * e1 + effort * a2) * L
        OUT[n, OUT_ITAE] += t * e1 * L
        OUT[n, OUT_ITASE] += t * e2 * L
        OUT[n, OUT_IASE] += e2 * L
        FLAGS[n, FL_STATUS] = K.OK
    FLAGS[n, FL_TERM] = 1 if lost else 0
    FLAGS[n, FL_TRUNC] = 1 if ((not lost) and k >= k_end) else 0
    for j in range(12):
        OBS[n, O.REF0 + j] = REF[k, j]
    OBS[n, O.TIME] = t
    for j in range(4):
        OBS[n, O.TAU_PREV0 + j] = TOUT[n, j]
    return r


@njit(inline="always", **_kw)
def _block(n0, nb, P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, OBS, OUT, FLAGS, REF,
           CFG, periods, ws, TC, T, NOISE, A2, PST, RSUM, DONE):
    """Up to ``periods`` control periods of episodes n0 .. n0+nb-1 under their held actions.

    The plant steps the block together (:func:`~schonflies_env.robot.kernels.control_step_block`);
    an episode that ends inside the block's periods stops there (ws[K.BW_ACTIVE] marks who steps).
    Episodes that have already ended are skipped (skip_ended) with reward 0.
    """
    ACTIVE = ws[K.BW_ACTIVE]
    for j in range(nb):
        n = n0 + j
        ACTIVE[j] = FLAGS[n, FL_TERM] == 0 and FLAGS[n, FL_TRUNC] == 0
        RSUM[n] = 0.0
        DONE[n] = 0
    for _ in range(periods):
        stepping = False
        for j in range(nb):
            if ACTIVE[j]:
                stepping = True
                _pre(n0 + j, ACT, KIDX, NBLK, NPOS, NOISY, CFG, TC, T, NOISE, A2)
        if not stepping:
            break
        plant_period(P, S, JS, TC, T, F, FEXT, CFG[CFG_TAU_MAX], CFG[CFG_H], int(CFG[CFG_NSUB]),
                     NOISE, OBS, TOUT, PST, n0, nb, ws)
        for j in range(nb):
            if ACTIVE[j]:
                n = n0 + j
                RSUM[n] += _post(n, PST[n], S, JS, KIDX, F, TOUT, OBS, OUT, FLAGS, REF, CFG, T,
                                 A2)
                DONE[n] += 1
                if FLAGS[n, FL_TERM] != 0 or FLAGS[n, FL_TRUNC] != 0:
                    ACTIVE[j] = False
    for j in range(nb):
        n = n0 + j
        OUT[n, OUT_REWARD] = RSUM[n]
        OUT[n, OUT_PERIODS] = DONE[n]


@njit(**_kw)
def _validate(ACT, FLAGS, NPOS, NOISY, periods, skip_ended, block):
    """RC_OK when the batch may be stepped: every action finite, no ended episode (unless
    skipped), enough noise left in every stream; else the first problem's code."""
    for n in range(ACT.shape[0]):
        if FLAGS[n, FL_TERM] != 0 or FLAGS[n, FL_TRUNC] != 0:
            if skip_ended:
                continue
            return RC_ENDED
        for i in range(ACT.shape[1]):
            if not math.isfinite(ACT[n, i]):
                return RC_NONFINITE
        if NOISY[n] and NPOS[n] + periods > block:
            return RC_REFILL
    return RC_OK


@njit(**_kw)
def episode_scratch(n_env):
    """The per-episode scratch of :func:`episode_step_ws`: command TC, time T, noise NOISE,
    effort A2, reward sum RSUM, periods DONE; with a block's (``K.new_block(min(K.BLOCK,
    n_env))``) all the scratch it needs, allocated once by a caller that steps many times."""
    return (np.empty((n_env, 4)), np.empty(n_env), np.empty((n_env, 8)), np.empty(n_env),
            np.empty(n_env), np.empty(n_env, dtype=np.int64))


@njit(inline="always", **_kw)
def episode_step_ws(P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, PST, OBS, OUT, FLAGS,
                    REF, CFG, periods, skip_ended, TC, T, NOISE, A2, RSUM, DONE, ws):
    """``periods`` control periods of every episode (serial, block by block), on the caller's
    scratch (:func:`episode_scratch` and a block's).  Returns RC_OK, or a code from
    :func:`_validate` before anything changed.

    The scratch carries nothing from one period (or block) to the next: every kernel writes
    a slot before it reads it, as it always did between the periods and blocks of one call,
    so reused scratch gives the bits of fresh scratch (the threaded kernel allocates per
    call: tests/envs/test_vector_env.py compares the two)."""
    bad = _validate(ACT, FLAGS, NPOS, NOISY, periods, skip_ended, NBLK.shape[1])
    if bad:
        return bad
    n_env = S.shape[0]
    for n0 in range(0, n_env, K.BLOCK):
        nb = min(K.BLOCK, n_env - n0)
        _block(n0, nb, P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, OBS, OUT, FLAGS,
               REF, CFG, periods, ws, TC, T, NOISE, A2, PST, RSUM, DONE)
    return RC_OK


STEP_LAYOUT = (F8_2D, F8_2D, F8_2D, F8_2D, I8_1D, F8_3D, F8_2D, F8_3D, I8_1D, B1_1D, F8_2D,
               I8_1D, F8_2D, F8_2D, I8_2D, F8_2D, F8_1D,  # P .. CFG
               F8_2D, F8_1D, F8_2D, F8_1D, F8_1D, I8_1D,  # TC .. DONE
               *K.BLOCK_LAYOUT)
"""(dtype, ndim) of the rows of :func:`episode_step_table`'s table, in its order (the views
it takes them with)."""


@njit(**_kw)
def episode_step_table(TAB, periods, skip_ended):
    """:func:`episode_step_ws` with its 42 arrays given as one array table
    (:mod:`schonflies_env.robot.array_table`, layout :data:`STEP_LAYOUT`): a single
    environment's step hands over one array instead of 17, and allocates nothing."""
    ws = K.block_from_table(TAB, 23)
    return episode_step_ws(
        f8_2d(TAB, 0), f8_2d(TAB, 1), f8_2d(TAB, 2), f8_2d(TAB, 3), i8_1d(TAB, 4),
        f8_3d(TAB, 5), f8_2d(TAB, 6), f8_3d(TAB, 7), i8_1d(TAB, 8), b1_1d(TAB, 9),
        f8_2d(TAB, 10), i8_1d(TAB, 11), f8_2d(TAB, 12), f8_2d(TAB, 13), i8_2d(TAB, 14),
        f8_2d(TAB, 15), f8_1d(TAB, 16), periods, skip_ended,
        f8_2d(TAB, 17), f8_1d(TAB, 18), f8_2d(TAB, 19), f8_1d(TAB, 20), f8_1d(TAB, 21),
        i8_1d(TAB, 22), ws)


@njit(parallel=True, **_kw)
def episode_step_batch_parallel(P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, PST, OBS,
                                OUT, FLAGS, REF, CFG, periods, skip_ended, n_chunks):
    """:func:`episode_step_ws` over threads, one contiguous chunk of episodes each (with its
    own scratch)."""
    bad = _validate(ACT, FLAGS, NPOS, NOISY, periods, skip_ended, NBLK.shape[1])
    if bad:
        return bad
    n_env = S.shape[0]
    n_chunks = max(1, min(n_chunks, n_env))
    TC, T, NOISE, A2, RSUM, DONE = episode_scratch(n_env)
    for c in prange(n_chunks):
        lo = c * n_env // n_chunks
        hi = (c + 1) * n_env // n_chunks
        ws = K.new_block(K.BLOCK)
        for n0 in range(lo, hi, K.BLOCK):
            nb = min(K.BLOCK, hi - n0)
            _block(n0, nb, P, S, JS, ACT, KIDX, F, FEXT, NBLK, NPOS, NOISY, TOUT, OBS, OUT,
                   FLAGS, REF, CFG, periods, ws, TC, T, NOISE, A2, PST, RSUM, DONE)
    return RC_OK


SOURCES = tuple(dict.fromkeys((Path(__file__), *plant_module.SOURCES, Path(O.__file__))))
"""Files whose compiled code the cached episode kernels hold (the plant's own kernels are
refreshed by :class:`~schonflies_env.sim.plant.Plant`)."""
ENV_COMPILE_S = 8.5
"""Measured: the episode step's kernel on a cold cache (8.2-8.4 s on the 2-core reference
machine, idle; the batch's own small kernels, ~3 s, compile before it, at construction)."""
_PREPARED: list[bool] = []


def _prepare_kernels() -> None:
    """Once per process, before the first kernel call: drop caches that an edit of a file they
    depend on has made stale (numba checks only a kernel's own file)."""
    if _PREPARED:
        return
    _PREPARED.append(True)
    for d in (episode_scratch, episode_step_table, episode_step_batch_parallel):
        refresh(d, SOURCES)


def _first_serial_step(tab: np.ndarray, periods: int, skip_ended: bool) -> int:
    """The first serial step of the process: say when the step is about to compile (a
    process that builds batches but steps them elsewhere, as the suite runner's closed loop,
    hears nothing), then step; later calls go straight to the kernel's compiled entry point
    (:func:`~schonflies_env.robot.array_table.entry_point`: :meth:`EpisodeBatch.step` has
    checked that ``periods`` is an int; ``skip_ended`` is a bool)."""
    global _serial_step
    notice("environment", [episode_step_table], ENV_COMPILE_S)
    _serial_step = entry_point(episode_step_table, tab, periods, skip_ended)
    return _serial_step(tab, periods, skip_ended)


_serial_step = _first_serial_step


class EpisodeBatch:
    """N episodes of the tracking task, stepped together.

    :param scenarios: one scenario per episode.
    :param nominal: nominal robot (the plant of each episode is the scenario's perturbation).
    :param sim: sample time, substeps, torque limit.
    :param trajectory: the reference (shared by the batch).
    :param error_bound: |e|_inf [rad] beyond which the robot is lost (terminated).
    :param reward_scale: constant factor on the reward (return = -reward_scale ITAE).
    :param parallel: True/False force the threaded/serial kernel; None (default): serial
        below 64 episodes, from 64 on whichever of the two is faster *now* (see
        :data:`AUTO_PROBE_EVERY`).  Both give bit-identical results.
    :param effort_weight: weight w of the optional effort term -reward_scale w |a|² L
        (a = normalised command); 0 (off) by default.
    :param fidelity: the drive train of every episode's plant (a level name "ideal",
        "industrial", "worn", a dict of the effects' parameters or a
        :class:`~schonflies_env.sim.fidelity.Fidelity`), replacing the scenarios' own; None
        (default): each scenario's own (ideal unless it names one).  docs/fidelity.md.
    """

    def __init__(
        self,
        scenarios: Sequence[Scenario],
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        trajectory: TrajectoryConfig | None = None,
        error_bound: float = ERROR_BOUND,
        reward_scale: float = 1.0,
        parallel: bool | None = None,
        effort_weight: float = 0.0,
        fidelity: FidelitySpec = None,
    ) -> None:
        if not (isinstance(error_bound, (int, float)) and math.isfinite(error_bound)
                and error_bound > 0.0):
            raise ValueError(f"error_bound must be a finite number > 0, got {error_bound!r}")
        if not (isinstance(reward_scale, (int, float)) and math.isfinite(reward_scale)
                and 0.0 < reward_scale <= MAX_REWARD_SCALE):
            raise ValueError(f"reward_scale must lie in (0, {MAX_REWARD_SCALE:g}], got "
                             f"{reward_scale!r}")
        if not (isinstance(effort_weight, (int, float)) and math.isfinite(effort_weight)
                and 0.0 <= effort_weight <= MAX_EFFORT_WEIGHT):
            raise ValueError(f"effort_weight must lie in [0, {MAX_EFFORT_WEIGHT:g}], got "
                             f"{effort_weight!r}")
        for name, v, cls in (("nominal", nominal, RobotParams), ("sim", sim, SimConfig),
                             ("trajectory", trajectory, TrajectoryConfig)):
            if v is not None and not isinstance(v, cls):
                raise TypeError(f"{name} must be a {cls.__name__}, got {type(v).__name__}")
        self.fidelity: Fidelity | None = None if fidelity is None else \
            resolve_fidelity(fidelity)
        _prepare_kernels()
        self.nominal = nominal or RobotParams()
        self.sim = sim or SimConfig()
        self.trajectory = trajectory or TrajectoryConfig()
        self.error_bound = float(error_bound)
        self.reward_scale = float(reward_scale)
        self.effort_weight = float(effort_weight)
        self._bind_reference()
        ref = self.reference
        self.k_end = len(ref["t"]) - 1
        scenarios = self.prepare_scenarios(scenarios)
        n = len(scenarios)
        self.obs = np.zeros((n, O.OBS_DIM))  # the plant measures into its first 8 columns
        self.plant = Plant(self.nominal, scenarios, self.sim, parallel=parallel,
                           meas_out=self.obs)
        self.n = self.plant.n
        self.k = self.plant.step_count  # shared: the plant's clock is the episode's
        self.out = np.zeros((n, OUT_DIM))
        self.flags = np.zeros((n, FL_DIM), dtype=np.int64)
        self.flags[:, FL_TRUNC] = 1  # not started: reset() first
        self.action = np.zeros((n, 4))  # the held action of the next step()
        self.cfg = np.zeros(CFG_DIM)
        self.cfg[CFG_TAU_MAX] = self.sim.tau_max
        self.cfg[CFG_H] = self.sim.h
        self.cfg[CFG_NSUB] = self.sim.substeps
        self.cfg[CFG_L] = self.sim.sample_time
        self.cfg[CFG_K_END] = self.k_end
        self.cfg[CFG_ERR_BOUND] = self.error_bound
        self.cfg[CFG_SCALE] = self.reward_scale
        self.cfg[CFG_EFFORT] = self.effort_weight
        self._bind_args()
        self._threads = numba.get_num_threads()
        self._auto = parallel is None and self.n >= AUTO_MIN_EPISODES
        #: callables ``meter(batch)`` run after every successful :meth:`step` (the
        #: evaluation engine's per-period effort measures on the Python path)
        self.meters: list = []
        self._parallel = bool(parallel)  # auto starts serial
        self._calls = 0
        self._cost = math.inf  # recent seconds per period of the kernel in use
        self._probing = 0
        self._probe_best = math.inf
        self._probe_every = AUTO_PROBE_EVERY
        self._next_probe = AUTO_PROBE_FIRST

    def prepare_scenarios(self, scenarios: Sequence[Scenario]) -> list[Scenario]:
        """The scenarios as this batch runs them: the batch's fidelity (if it has one) in
        place of theirs, each checked as the plant will use it (its parameter row; its
        delays shorter than the episode).  Changes nothing.

        :raises ScenarioError: naming the field and its bound.
        """
        out = []
        for sc in scenarios:
            if not isinstance(sc, Scenario):
                raise TypeError(f"scenario must be a Scenario, got {type(sc).__name__}")
            if self.fidelity is not None and sc.fidelity != self.fidelity:
                sc = dataclasses.replace(sc, fidelity=self.fidelity)
            d = sc.fidelity
            for f in ("command_delay", "measurement_delay"):
                if getattr(d, f) >= self.k_end:
                    raise ScenarioError(f"fidelity.{f} must be shorter than the episode "
                                        f"({self.k_end} periods), got {getattr(d, f)}")
            plant_row(sc, self.nominal, self.sim)
            out.append(sc)
        return out

    def _bind_reference(self) -> None:
        """The reference table (derived from nominal, trajectory and sample time)."""
        ref = reference_table(self.nominal, self.trajectory, self.sim.sample_time)
        self.reference = ref
        # [Θ_d, Θ̇_d, Θ̈_d, 𝒳_d] per sample
        self.ref = np.ascontiguousarray(np.concatenate(
            [ref["theta_d"], ref["theta_dot_d"], ref["theta_ddot_d"], ref["X"]], axis=1))

    def _bind_args(self) -> None:
        p = self.plant
        # Every array the kernel touches, bound once (the hot path builds no tuple).
        self._args = (p.params, p.state, p.js, self.action, self.k, p.faults, p.wrench,
                      p.noise_blocks, p.noise_pos, p.noisy, p.torque, p.status, self.obs,
                      self.out, self.flags, self.ref, self.cfg)
        # The serial step's arrays and its scratch as one table (what a single env hands
        # over per step); the table holds them, so they outlive it.
        scratch = (*episode_scratch(self.n), *K.new_block(min(K.BLOCK, self.n)))
        self._table = ArrayTable((*self._args, *scratch), STEP_LAYOUT)
        self._tab = self._table.table

    @property
    def kernel_args(self) -> tuple:
        """The arrays :func:`episode_step_ws` takes before ``periods`` (P .. CFG), bound
        once: for drivers that call the compiled step themselves (the suite runner)."""
        return self._args

    def __getstate__(self) -> dict:
        """Pickled without the derived reference table (MBs): rebuilt on unpickling."""
        state = self.__dict__.copy()
        for k in ("reference", "ref", "_args", "_table", "_tab"):
            state.pop(k)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_reference()
        self._bind_args()

    # Views of the packed outputs.
    @property
    def reward(self) -> np.ndarray:
        """(N,) reward of the last step (summed over its control periods)."""
        return self.out[:, OUT_REWARD]

    @property
    def criteria(self) -> np.ndarray:
        """(N, 3) ITAE, ITASE, IASE so far (joint space, Eq. 45)."""
        return self.out[:, OUT_ITAE:OUT_IASE + 1]

    @property
    def task_error(self) -> np.ndarray:
        """(N, 4) 𝒳 - 𝒳_d at the current instant."""
        return self.out[:, OUT_TASK]

    @property
    def torque(self) -> np.ndarray:
        """(N, 4) saturated command of the last control period [N m]."""
        return self.out[:, OUT_TORQUE]

    @property
    def fault_torque(self) -> np.ndarray:
        """(N, 4) ground truth Φ = commanded - delivered of the last period [N m]."""
        return self.out[:, OUT_FAULT]

    @property
    def fault_active(self) -> np.ndarray:
        """(N, 4) whether actuator i's fault had begun at the last period's start."""
        return (self.flags[:, FL_ACTIVE:FL_ACTIVE + 1] & _BITS) != 0

    @property
    def terminated(self) -> np.ndarray:
        return self.flags[:, FL_TERM].astype(bool)

    @property
    def truncated(self) -> np.ndarray:
        return self.flags[:, FL_TRUNC].astype(bool)

    @property
    def ended(self) -> np.ndarray:
        """(N,) terminated or truncated."""
        return (self.flags[:, FL_TERM] | self.flags[:, FL_TRUNC]).astype(bool)

    @property
    def status(self) -> np.ndarray:
        return self.flags[:, FL_STATUS]

    @property
    def scenarios(self) -> list[Scenario]:
        return self.plant.scenarios

    @property
    def time(self) -> np.ndarray:
        """(N,) time of each episode's current instant [s]."""
        return self.k * self.sim.sample_time

    def reset(self, index: Sequence[int] | np.ndarray | None = None,
              scenarios: Sequence[Scenario] | None = None,
              seeds: Sequence[int | None] | None = None) -> np.ndarray:
        """Restart episodes (all, or ``index``) at rest on the reference's start pose.

        :param scenarios: new scenarios for those episodes (else they keep theirs).
        :param seeds: seeds of their noise streams.
        :returns: the observations of those episodes (M, OBS_DIM).
        """
        idx = np.arange(self.n) if index is None else np.asarray(index, dtype=np.int64)
        if idx.ndim != 1 or (idx.size and (idx.min() < 0 or idx.max() >= self.n)) or \
                len(np.unique(idx)) != len(idx):
            raise ValueError(f"index must list distinct episodes in [0, {self.n}), got {index!r}")
        if scenarios is not None:
            if len(scenarios) != len(idx):
                raise ValueError("one scenario per reset episode")
            scenarios = self.prepare_scenarios(scenarios)  # all checked before any is set
            for j, i in enumerate(idx):
                self.plant.set_scenario(int(i), scenarios[j],
                                        None if seeds is None else seeds[j])
        elif seeds is not None:
            if len(seeds) != len(idx):
                raise ValueError("one seed per reset episode")
            for j, i in enumerate(idx):
                self.plant.set_scenario(int(i), self.plant.scenarios[i], seeds[j])
        self.plant.reset(self.ref[0, REF_X0:REF_X0 + 4], None, idx)  # measures into obs
        self.out[idx] = 0.0
        self.flags[idx] = 0
        obs = self.obs
        obs[idx, O.REFERENCE] = self.ref[0, REF_OBS]
        obs[idx, O.TIME] = 0.0
        obs[idx, O.TAU_PREV] = 0.0
        return obs[idx].copy()

    def step(self, action: np.ndarray | None = None, periods: int = 1,
             skip_ended: bool = False) -> None:
        """Advance every episode by ``periods`` control periods under a held action.

        Results in ``obs``, ``reward`` (summed over the periods), ``terminated``,
        ``truncated``, ``criteria``, ``task_error``, ``torque``, ``fault_torque``,
        ``fault_active``, ``plant.torque``.  An episode that ends inside stops there.

        :param action: (N, 4) normalised torques; None steps the batch's ``action`` buffer
            (the environments write it in place: no copy, no conversion).
        :param periods: control periods to hold the action (>= 1).
        :param skip_ended: leave episodes that have ended untouched (reward 0) instead of
            raising.
        :raises ValueError: wrong shape or non-finite action (nothing changes).
        :raises RuntimeError: stepping an episode that has ended (reset it first).
        """
        if type(periods) is not int or not 1 <= periods <= NOISE_BLOCK:
            raise ValueError(f"periods must be an integer in [1, {NOISE_BLOCK}], got {periods!r}")
        if action is not None:
            a = np.asarray(action)
            if a.shape != (self.n, 4):
                raise ValueError(f"action must have shape ({self.n}, 4), got {a.shape}")
            self.action[:] = a
        if self._auto:
            bad = self._step_auto(periods, skip_ended)
        elif self._parallel:
            bad = episode_step_batch_parallel(*self._args, periods, skip_ended, self._threads)
        else:
            bad = _serial_step(self._tab, periods, skip_ended)
        if bad:
            self._fail(bad, periods, skip_ended)  # a refill steps again (meters run there)
            return
        if self.meters:
            for m in self.meters:
                m(self, periods)

    def _step_auto(self, periods: int, skip_ended: bool) -> int:
        """The kernel that is faster now.  On a shared machine a thread of the team may
        wait milliseconds for a core at numba's OpenMP barrier, and threading a batch then
        costs up to 30x instead of saving 2x (benchmarks/bench_env.py).  The batch starts
        serial; now and then the other kernel runs AUTO_PROBE_LEN times and, if the best of
        those beats the recent cost of the one in use, takes over.  A probe that loses
        doubles the interval to the next one (up to AUTO_PROBE_MAX calls)."""
        self._calls += 1
        if not self._probing and self._calls >= self._next_probe:
            self._probing = AUTO_PROBE_LEN
            self._probe_best = math.inf
        probe = self._probing > 0
        threaded = self._parallel != probe
        t0 = time.perf_counter()
        if threaded:
            bad = episode_step_batch_parallel(*self._args, periods, skip_ended, self._threads)
        else:
            bad = _serial_step(self._tab, periods, skip_ended)
        dt = (time.perf_counter() - t0) / periods
        if probe:
            self._probe_best = min(self._probe_best, dt)
            self._probing -= 1
            if not self._probing:
                if self._probe_best < self._cost:
                    self._parallel = threaded
                    self._cost = self._probe_best
                    self._probe_every = AUTO_PROBE_EVERY
                else:
                    self._probe_every = min(2 * self._probe_every, AUTO_PROBE_MAX)
                self._next_probe = self._calls + self._probe_every
        else:
            c = self._cost
            self._cost = dt if c == math.inf else 0.8 * c + 0.2 * dt
        return bad

    @property
    def threaded(self) -> bool:
        """Whether the threaded kernel is the one in use."""
        return self._parallel

    def _fail(self, bad: int, periods: int, skip_ended: bool) -> None:
        if bad == RC_REFILL:
            self.plant.refill_noise(periods)
            return self.step(None, periods, skip_ended)
        if bad == RC_NONFINITE:
            raise ValueError(f"action must be finite, got {self.action.tolist()}")
        if bad == RC_ENDED:
            raise RuntimeError("step() on an episode that has ended: call reset() first")
        raise RuntimeError(f"episode kernel failed with code {bad}")  # pragma: no cover
