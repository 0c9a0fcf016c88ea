"""The plant: a batch of robots integrated under a zero-order hold at the sample time L.

One control period: saturate the command (|τ_i| <= τ_max), apply the fault (Eqs. 26-27,
44), integrate the task-space state [𝒳, 𝒳̇] with ``substeps`` RK4 steps, measure
[Θ, Θ̇] (closed-form IK and J^-1 = J_theta^-1 J_X, no forward kinematics) and add the
scenario's sensor noise.  The same compiled step serves one environment and a batch.  A
scenario's drive train (``Scenario.fidelity``, docs/fidelity.md) adds command and measurement
delay, the torque loop, gear loss, reflected inertia, joint friction and the encoder inside
that period; the ideal one (default) takes exactly the rigid path.

One stepping path: :meth:`Plant.step` and the episode kernel
(:mod:`schonflies_env.task.episode`) both call :func:`plant_period` on the plant's own
arrays, and both take the measurement noise from the plant's per-robot streams with
:func:`take_noise` (blocks of ``NOISE_BLOCK`` draws, refilled by
:meth:`Plant.refill_noise`), so ``meas``, ``status`` and the noise sequence are the same
whichever drives the plant.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from schonflies_env.robot import kernels as K
from schonflies_env.robot import validation as V
from schonflies_env.robot.compile_notice import refresh
from schonflies_env.robot.errors import SingularPoseError, UnreachablePoseError
from schonflies_env.robot.kinematics import as_batch, check_regular
from schonflies_env.robot.params import (
    N_PARAMS,
    N_PLANT_PARAMS,
    P_DRIVE,
    P_IA,
    P_QUANT,
    RobotParams,
    SimConfig,
)
from schonflies_env.sim.faults import fault_table
from schonflies_env.sim.scenario import Scenario

NOISE_BLOCK = 2048  # control steps of noise drawn at once
MEAS_DIM = 8  # [Θ, Θ̇]

_kw = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(inline="always", **_kw)
def take_noise(n, NBLK, NPOS, NOISY, NOISE):
    """Robot n's next noise sample into NOISE[n] (zero for a noiseless robot).  The caller
    guarantees NPOS[n] < NOISE_BLOCK (:meth:`Plant.refill_noise`)."""
    if NOISY[n]:
        for r in range(MEAS_DIM):
            NOISE[n, r] = NBLK[n, NPOS[n], r]
        NPOS[n] += 1
    else:
        for r in range(MEAS_DIM):
            NOISE[n, r] = 0.0


@njit(inline="always", **_kw)
def plant_period(P, S, JS, TCMD, T, F, FEXT, tau_max, h, nsub, NOISE, MEAS, TOUT, STATUS, n0,
                 nb, ws):
    """One control period of robots n0 .. n0+nb-1 whose ws[BW_ACTIVE] is set (see
    :func:`~schonflies_env.robot.kernels.control_step_block`)."""
    K.control_step_block(P, S, JS, TCMD, T, F, FEXT, tau_max, h, nsub, NOISE, MEAS, TOUT, STATUS,
                         n0, nb, ws)


@njit(inline="always", **_kw)
def _plant_rows(lo, hi, P, S, JS, TAU, KIDX, L, F, FEXT, NBLK, NPOS, NOISY, tau_max, h, nsub,
                MEAS, TOUT, STATUS, T, NOISE, ws):
    for n0 in range(lo, hi, K.BLOCK):
        nb = min(K.BLOCK, hi - n0)
        for j in range(nb):
            n = n0 + j
            ws[K.BW_ACTIVE][j] = True
            T[n] = KIDX[n] * L
            take_noise(n, NBLK, NPOS, NOISY, NOISE)
        plant_period(P, S, JS, TAU, T, F, FEXT, tau_max, h, nsub, NOISE, MEAS, TOUT, STATUS, n0,
                     nb, ws)
        for j in range(nb):
            KIDX[n0 + j] += 1


@njit(**_kw)
def plant_step_batch(P, S, JS, TAU, KIDX, L, F, FEXT, NBLK, NPOS, NOISY, tau_max, h, nsub, MEAS,
                     TOUT, STATUS):
    """One control period of every robot (serial, block by block)."""
    n_env = S.shape[0]
    T, NOISE = np.empty(n_env), np.empty((n_env, MEAS_DIM))
    ws = K.new_block(min(K.BLOCK, n_env))
    _plant_rows(0, n_env, P, S, JS, TAU, KIDX, L, F, FEXT, NBLK, NPOS, NOISY, tau_max, h, nsub,
                MEAS, TOUT, STATUS, T, NOISE, ws)


@njit(parallel=True, **_kw)
def plant_step_batch_parallel(P, S, JS, TAU, KIDX, L, F, FEXT, NBLK, NPOS, NOISY, tau_max, h,
                              nsub, MEAS, TOUT, STATUS, n_chunks):
    """plant_step_batch in n_chunks contiguous chunks (one per thread)."""
    n_env = S.shape[0]
    n_chunks = max(1, min(n_chunks, n_env))
    T, NOISE = np.empty(n_env), np.empty((n_env, MEAS_DIM))
    for c in prange(n_chunks):
        lo = c * n_env // n_chunks
        hi = (c + 1) * n_env // n_chunks
        ws = K.new_block(K.BLOCK)
        _plant_rows(lo, hi, P, S, JS, TAU, KIDX, L, F, FEXT, NBLK, NPOS, NOISY, tau_max, h, nsub,
                    MEAS, TOUT, STATUS, T, NOISE, ws)


def plant_row(scenario: Scenario, nominal: RobotParams, config: SimConfig) -> np.ndarray:
    """A plant's parameter row: its true robot (``RobotParams.as_array``, the drive's
    reflected inertia N² J_m added to I_a), then its drive train (``Fidelity.drive_row``).

    :raises ScenarioError: a drive the step cannot integrate (nothing is changed then).
    """
    robot = scenario.plant_params(nominal).as_array()
    fid = scenario.fidelity
    row = np.empty(N_PLANT_PARAMS)
    row[N_PARAMS:] = fid.drive_row(robot[P_IA], config.h, config.sample_time)
    if not fid.is_ideal:
        robot[P_IA] += fid.armature
    row[:N_PARAMS] = robot
    return row


SOURCES = (Path(__file__), *K.SOURCES)
"""Files whose compiled code the cached plant kernels hold."""
_PREPARED: list[bool] = []


def _prepare_kernels() -> None:
    """Once per process, before the first kernel call: drop the plant kernels' caches that
    an edit of a file they depend on has made stale (numba checks only a kernel's own file)."""
    if not _PREPARED:
        _PREPARED.append(True)
        for d in (plant_step_batch, plant_step_batch_parallel):
            refresh(d, SOURCES)


class Plant:
    """N robots, each with its own scenario (faults, uncertainty, noise stream).

    :param nominal: the nominal robot; each plant is ``scenario.plant_params(nominal)``.
    :param scenarios: one :class:`Scenario` per robot.
    :param config: sampling, integration and saturation.
    :param seeds: seeds of the noise streams (default: each scenario's seed, else 0).
    :param parallel: use the threaded kernel (worth it from a few hundred robots).
    :param meas_out: (N, >= 8) C-contiguous array whose first 8 columns receive the
        measurement (default: the plant's own); the episode batch passes its observation
        buffer, so ``meas`` is the observation's first 8 columns, never a stale copy.

    Noise streams (public, shared with the episode kernel): ``noise_blocks`` (N,
    NOISE_BLOCK, 8) drawn samples, ``noise_pos`` (N,) the next unread one, ``noisy`` (N,).
    """

    def __init__(
        self,
        nominal: RobotParams,
        scenarios: Sequence[Scenario],
        config: SimConfig | None = None,
        seeds: Sequence[int | None] | None = None,
        parallel: bool | None = None,
        meas_out: np.ndarray | None = None,
    ) -> None:
        V.instance(nominal, RobotParams, "nominal")
        V.instance(config, SimConfig, "config", optional=True)
        V.optional_flag(parallel, "parallel", TypeError)
        _prepare_kernels()
        self.nominal = nominal
        self.config = config or SimConfig()
        self.n = len(scenarios)
        if self.n == 0:
            raise ValueError("a Plant needs at least one scenario")
        if seeds is not None:
            if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Sequence | np.ndarray) \
                    or len(seeds) != self.n:
                raise ValueError(f"seeds must be a list of {self.n} seeds (one per scenario) or "
                                 f"None, got {seeds!r:.80}")
            seeds = [V.seed(s, f"seeds[{i}]") for i, s in enumerate(seeds)]
        self.parallel = self.n >= 64 if parallel is None else parallel
        self.state = np.zeros((self.n, 8))
        self.step_count = np.zeros(self.n, dtype=np.int64)
        if meas_out is None:
            meas_out = np.zeros((self.n, MEAS_DIM))
        if meas_out.ndim != 2 or meas_out.shape[0] != self.n or meas_out.shape[1] < MEAS_DIM \
                or not meas_out.flags.c_contiguous or meas_out.dtype != np.float64:
            raise ValueError(f"meas_out must be a C-contiguous float64 ({self.n}, >= 8) array")
        self.meas_out = meas_out
        # true [Θ, Θ̇] at the current instant, then the drive train's state (kernels.D_*)
        self.js = np.zeros((self.n, K.JS_DIM))
        self.torque = np.zeros((self.n, 8))  # [saturated command, delivered]
        self.status = np.zeros(self.n, dtype=np.int64)
        self.scenarios: list[Scenario] = [None] * self.n  # type: ignore[list-item]
        self.params = np.zeros((self.n, N_PLANT_PARAMS))
        self.faults = np.zeros((self.n, 4, K.N_FAULT_COLS))
        self.wrench = np.zeros((self.n, 4))
        self.noise_std = np.zeros((self.n, 8))
        self._rngs: list[np.random.Generator | None] = [None] * self.n
        self._seeds = [0] * self.n
        self.noise_blocks = np.zeros((self.n, NOISE_BLOCK, MEAS_DIM))
        self.noise_pos = np.full(self.n, NOISE_BLOCK)
        self.noisy = np.zeros(self.n, dtype=bool)
        for i, sc in enumerate(scenarios):
            seed = None if seeds is None else seeds[i]
            self.set_scenario(i, sc, seed)

    # Configuration -----------------------------------------------------------------
    def set_scenario(self, i: int, scenario: Scenario, seed: int | None = None) -> None:
        """Give robot i a new scenario; its noise stream restarts from ``seed`` (default:
        the scenario's seed, else 0) at every :meth:`reset`."""
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        seed = V.seed(seed, "seed")
        params = plant_row(scenario, self.nominal, self.config)
        faults = fault_table(scenario.faults)
        self.scenarios[i] = scenario
        self.params[i] = params
        self.faults[i] = faults
        self.wrench[i] = scenario.wrench
        self.noise_std[i, :4] = scenario.noise_theta
        self.noise_std[i, 4:] = scenario.noise_theta_dot
        s = scenario.seed if seed is None else seed
        self._seeds[i] = 0 if s is None else int(s)
        self._rngs[i] = np.random.default_rng(self._seeds[i]) if scenario.has_noise else None
        self.noise_pos[i] = NOISE_BLOCK
        self.noisy[i] = scenario.has_noise

    # State -------------------------------------------------------------------------
    def reset(self, pose: np.ndarray, pose_dot: np.ndarray | None = None,
              index: np.ndarray | Sequence[int] | None = None) -> np.ndarray:
        """Place robots (all, or those in ``index``) at rest or moving; time restarts at 0.

        Returns the measured [Θ, Θ̇] of those robots (with noise).

        :raises UnreachablePoseError: nothing is changed then.
        :raises SingularPoseError: nothing is changed then.
        """
        idx = np.arange(self.n) if index is None else np.asarray(index, dtype=np.int64)
        X, _ = as_batch(pose, 4, "pose")
        X = np.broadcast_to(X, (len(idx), 4))
        Xd = np.zeros_like(X) if pose_dot is None else np.broadcast_to(
            as_batch(pose_dot, 4, "pose_dot")[0], (len(idx), 4))
        check_regular(self.nominal, X, "initial pose")
        new = np.concatenate([X, Xd], axis=1)
        meas = np.empty((len(idx), 8))
        for j, i in enumerate(idx):
            st = K.joint_state(self.params[i], new[j], meas[j, :4], meas[j, 4:])
            if st == K.UNREACHABLE:
                raise UnreachablePoseError(f"initial pose {new[j, :4]} is out of reach")
            if st != K.OK:
                raise SingularPoseError(f"initial pose {new[j, :4]} is singular")
        self.state[idx] = new
        self.true[idx] = meas
        for j, i in enumerate(idx):
            self._reset_drive(int(i), meas[j])
        self.step_count[idx] = 0
        self.torque[idx] = 0.0
        self.status[idx] = K.OK
        for j, i in enumerate(idx):  # every episode replays its noise stream from its seed
            self.noise_pos[i] = NOISE_BLOCK
            if self.noisy[i]:
                self._rngs[i] = np.random.default_rng(self._seeds[i])
                self.refill_noise(1, [i])
                meas[j] += self.noise_blocks[i, 0]
                self.noise_pos[i] = 1
        self.meas_out[idx, :MEAS_DIM] = meas
        return meas

    def refill_noise(self, periods: int, index: Sequence[int] | np.ndarray | None = None) -> None:
        """Give every noisy stream (of ``index``, default all) at least ``periods`` unread
        samples: keep the unread ones and append the stream's next draws.  numpy's
        Generator draws the same sequence whatever the chunking, so the stream is the same
        however often this is called."""
        if not 1 <= periods <= NOISE_BLOCK:
            raise ValueError(f"periods must lie in [1, {NOISE_BLOCK}], got {periods}")
        pos = self.noise_pos
        idx = np.arange(self.n) if index is None else np.asarray(index, dtype=np.int64)
        for i in idx[self.noisy[idx] & (pos[idx] + periods > NOISE_BLOCK)]:
            r = NOISE_BLOCK - int(pos[i])
            blk = self.noise_blocks[i]
            if r > 0:
                blk[:r] = blk[NOISE_BLOCK - r:].copy()
            blk[r:] = self._rngs[i].standard_normal((NOISE_BLOCK - r, MEAS_DIM)) * \
                self.noise_std[i]
            pos[i] = 0

    def step(self, tau: np.ndarray) -> np.ndarray:
        """Advance every robot by one control period under the torque command ``tau``.

        :param tau: (N, 4) commanded torques [N m]; saturated at ±tau_max here.
        :returns: (N, 8) measured [Θ, Θ̇] at the end of the period.  ``status`` tells,
            per robot, OK or why the step failed (unreachable/singular); a failed robot's
            state is left where it was.
        :raises ValueError: for a wrong shape or a non-finite torque (nothing changes).
        """
        tau = V.real_array(tau, "torque")  # real, numeric, finite (ValueError otherwise)
        if tau.shape != (self.n, 4):
            raise ValueError(f"torque must have shape ({self.n}, 4), got {tau.shape}")
        self.refill_noise(1)
        cfg = self.config
        args = (self.params, self.state, self.js, np.ascontiguousarray(tau), self.step_count,
                cfg.sample_time, self.faults, self.wrench, self.noise_blocks, self.noise_pos,
                self.noisy, cfg.tau_max, cfg.h, cfg.substeps, self.meas_out, self.torque,
                self.status)
        if self.parallel:
            plant_step_batch_parallel(*args, numba.get_num_threads())
        else:
            plant_step_batch(*args)
        return self.meas

    def _reset_drive(self, i: int, meas: np.ndarray) -> None:
        """Robot i's drive train at rest at the true [Θ, Θ̇] ``meas`` (its reading, written
        back into ``meas``): no torque in the loop, no command in the ring, the encoder's
        reading in every slot of the measurement ring (as :func:`kernels.drive_measure`)."""
        js, p = self.js[i], self.params[i]
        js[8:] = 0.0
        if p[P_DRIVE] == 0.0:
            return
        q = p[P_QUANT]
        if q > 0.0:
            meas[:4] = q * np.floor(meas[:4] / q + 0.5)
            js[K.D_QPREV:K.D_QPREV + 4] = meas[:4]
            js[K.D_VF:K.D_VF + 4] = meas[4:]
        js[K.D_MRING:K.D_MRING + 8 * K.RING] = np.tile(meas, K.RING)

    @property
    def true(self) -> np.ndarray:
        """(N, 8) true [Θ, Θ̇] at the current instant (a view of ``js``)."""
        return self.js[:, :MEAS_DIM]

    @property
    def meas(self) -> np.ndarray:
        """(N, 8) measured [Θ, Θ̇] at the current instant (with noise)."""
        return self.meas_out[:, :MEAS_DIM]

    @property
    def time(self) -> np.ndarray:
        """(N,) time of each robot's current instant [s]."""
        return self.step_count * self.config.sample_time

    # Views -------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        return self.state[:, :4]

    @property
    def pose_dot(self) -> np.ndarray:
        return self.state[:, 4:]
