"""The plant: a batch of robots integrated under a zero-order hold at the sample time L.

One control period: saturate the command (|τ_i| <= τ_max), apply the fault (Eqs. 26-27,
44), integrate the task-space state [𝒳, 𝒳̇] with ``substeps`` RK4 steps, measure
[Θ, Θ̇] (closed-form IK and J^-1 = J_theta^-1 J_X, no forward kinematics) and add the
scenario's sensor noise.  The same compiled step serves one environment and a batch.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from schonflies_env.robot import kernels as K
from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import SingularPoseError, UnreachablePoseError
from schonflies_env.robot.kinematics import as_batch, check_regular
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.faults import fault_table
from schonflies_env.sim.scenario import Scenario

NOISE_BLOCK = 2048  # control steps of noise drawn at once


class Plant:
    """N robots, each with its own scenario (faults, uncertainty, noise stream).

    :param nominal: the nominal robot; each plant is ``scenario.plant_params(nominal)``.
    :param scenarios: one :class:`Scenario` per robot.
    :param config: sampling, integration and saturation.
    :param seeds: seeds of the noise streams (default: each scenario's seed, else 0).
    :param parallel: use the threaded kernel (worth it from a few hundred robots).
    """

    def __init__(
        self,
        nominal: RobotParams,
        scenarios: Sequence[Scenario],
        config: SimConfig | None = None,
        seeds: Sequence[int | None] | None = None,
        parallel: bool | None = None,
    ) -> None:
        V.instance(nominal, RobotParams, "nominal")
        V.instance(config, SimConfig, "config", optional=True)
        V.optional_flag(parallel, "parallel", TypeError)
        self.nominal = nominal
        self.config = config or SimConfig()
        self.n = len(scenarios)
        if self.n == 0:
            raise ValueError("a Plant needs at least one scenario")
        self.parallel = self.n >= 64 if parallel is None else parallel
        self.state = np.zeros((self.n, 8))
        self.step_count = np.zeros(self.n, dtype=np.int64)
        self.meas = np.zeros((self.n, 8))
        self.true = np.zeros((self.n, 8))  # true [Θ, Θ̇] at the current instant
        self.torque = np.zeros((self.n, 8))  # [saturated command, delivered]
        self.status = np.zeros(self.n, dtype=np.int64)
        self._noise = np.zeros((self.n, 8))
        self._zero_noise = np.zeros((self.n, 8))
        self.scenarios: list[Scenario] = [None] * self.n  # type: ignore[list-item]
        self.params = np.zeros((self.n, len(nominal.as_array())))
        self.faults = np.zeros((self.n, 4, K.N_FAULT_COLS))
        self.wrench = np.zeros((self.n, 4))
        self.noise_std = np.zeros((self.n, 8))
        self._rngs: list[np.random.Generator | None] = [None] * self.n
        self._seeds = [0] * self.n
        self._blocks = np.zeros((self.n, NOISE_BLOCK, 8))
        self._block_pos = np.full(self.n, NOISE_BLOCK)
        self._noisy = np.zeros(self.n, dtype=bool)
        self._all = np.arange(self.n)
        for i, sc in enumerate(scenarios):
            seed = None if seeds is None else seeds[i]
            self.set_scenario(i, sc, seed)

    # Configuration -----------------------------------------------------------------
    def set_scenario(self, i: int, scenario: Scenario, seed: int | None = None) -> None:
        """Give robot i a new scenario; its noise stream restarts from ``seed`` (default:
        the scenario's seed, else 0) at every :meth:`reset`."""
        if not isinstance(scenario, Scenario):
            raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
        params = scenario.plant_params(self.nominal).as_array()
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
        self._block_pos[i] = NOISE_BLOCK
        self._noisy[i] = scenario.has_noise
        self.any_noise = bool(self._noisy.any())

    # State -------------------------------------------------------------------------
    def reset(self, pose: np.ndarray, pose_dot: np.ndarray | None = None,
              index: np.ndarray | Sequence[int] | None = None) -> np.ndarray:
        """Place robots (all, or those in ``index``) at rest or moving; time restarts at 0.

        Returns the measured [Θ, Θ̇] of those robots (with noise).

        :raises UnreachablePoseError, SingularPoseError: nothing is changed then.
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
        self.step_count[idx] = 0
        self.torque[idx] = 0.0
        self.status[idx] = K.OK
        for i in idx:  # every episode of robot i replays its noise stream from its seed
            self._block_pos[i] = NOISE_BLOCK
            if self._noisy[i]:
                self._rngs[i] = np.random.default_rng(self._seeds[i])
        self._draw_noise(idx)
        meas = meas + self._noise[idx]
        self.meas[idx] = meas
        return meas

    def _draw_noise(self, idx: np.ndarray) -> None:
        """Next noise sample of robots ``idx`` (blocks of NOISE_BLOCK draws per robot)."""
        idx = idx[self._noisy[idx]]
        if idx.size == 0:
            return
        for i in idx[self._block_pos[idx] >= NOISE_BLOCK]:
            self._blocks[i] = self._rngs[i].standard_normal((NOISE_BLOCK, 8)) * self.noise_std[i]
            self._block_pos[i] = 0
        self._noise[idx] = self._blocks[idx, self._block_pos[idx]]
        self._block_pos[idx] += 1

    def step(self, tau: np.ndarray) -> np.ndarray:
        """Advance every robot by one control period under the torque command ``tau``.

        :param tau: (N, 4) commanded torques [N m]; saturated at ±tau_max here.
        :returns: (N, 8) measured [Θ, Θ̇] at the end of the period.  ``status`` tells,
            per robot, OK or why the step failed (unreachable/singular); a failed robot's
            state is left where it was.
        :raises ValueError: for a wrong shape or a non-finite torque (nothing changes).
        """
        tau = np.asarray(tau, dtype=np.float64)
        if tau.shape != (self.n, 4):
            raise ValueError(f"torque must have shape ({self.n}, 4), got {tau.shape}")
        if not np.isfinite(tau).all():
            raise ValueError(f"torque must be finite, got {tau}")
        noise = self._zero_noise
        if self.any_noise:
            self._draw_noise(self._all)
            noise = self._noise
        cfg = self.config
        args = (self.params, self.state, self.true, tau, self.time, self.faults, self.wrench,
                cfg.tau_max, cfg.h, cfg.substeps, noise, self.meas, self.torque, self.status)
        if self.parallel:
            K.control_step_batch_parallel(*args, numba.get_num_threads())
        else:
            K.control_step_batch(*args)
        self.step_count += 1
        return self.meas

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
