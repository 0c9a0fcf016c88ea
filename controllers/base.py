"""One interface for every policy of the project, analytic or learned: SB3's ``predict``.

    action, state = policy.predict(observation, state=None, episode_start=None,
                                   deterministic=True)

* ``observation``: one observation (OBS_DIM,) or a batch (N, OBS_DIM), laid out as in
  :mod:`schonflies_env.task.observation` — measured Θ, Θ̇, the reference, time and the
  previous saturated torque.  Nothing privileged: no true parameters, no fault.
* ``action``: normalised torque τ / τ_max in [-1, 1]^4, the environment's action space.
* ``state``: the controller's memory, one row per environment (previous Θ̇ for the
  TDE, the integral of e, the adaptive gain ρ, a warm start for forward kinematics, ...).
  ``None`` means "fresh"; rows where ``episode_start`` is true are reset.  A new array
  is returned; the caller's is never modified.

So SB3's ``evaluate_policy`` accepts any :class:`Controller` directly, and a recurrent
policy's bookkeeping (SB3 passes ``state`` and ``episode_start`` back each step) is all
the memory a TDE controller needs.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numba
import numpy as np

from controllers import kernels as CK
from controllers.params import RESIDUAL_ACCEL_SCALE_MODEL, RESIDUAL_SCALE_TORQUE
from schonflies_env.robot import kernels as K
from schonflies_env.robot.array_table import ArrayTable, entry_point
from schonflies_env.robot.compile_notice import notice, refresh
from schonflies_env.robot.dynamics import joint_model_rows
from schonflies_env.robot.params import HOME_POSE, RobotParams, SimConfig
from schonflies_env.task.observation import OBS_DIM, as_obs_batch

_OBS1 = (OBS_DIM,)
_F8 = np.dtype(np.float64)  # (`dtype is _F8`: a native float64 array; `==` costs 0.1 µs)
_B1 = np.dtype(np.bool_)
_ONE = (1,)
_FLAGS = (bool, np.bool_, int)  # one episode_start flag, as the general path reads it

CONTROLLER_COMPILE_S = 10.0
"""Measured: a controller's first ``predict`` on a cold cache, 9.9 s on the 2-core reference
machine, idle (the laws' kernel with the nominal model 9.5 s of it, the single-observation
table kernel 0.4 s)."""


class Controller(ABC):
    """Base class of the analytic controllers.

    :param nominal: the controller's model of the robot (never the plant's true one).
    :param sim: sample time L and torque limit τ_max the controller is designed for.
    """

    #: columns of the memory array (subclasses set it)
    state_dim: int = 0
    #: α of a residual-RL agent on this base (the env's default ``residual_scale``)
    default_residual_scale: float = RESIDUAL_SCALE_TORQUE

    def __init__(self, nominal: RobotParams | None = None, sim: SimConfig | None = None) -> None:
        self.nominal = nominal or RobotParams()
        self.sim = sim or SimConfig()

    # --- to implement -------------------------------------------------------------
    @abstractmethod
    def initial_state(self, n: int) -> np.ndarray:
        """(n, state_dim) memory of n fresh episodes."""

    @abstractmethod
    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        """Torque command [N m] (N, 4) for the batch ``obs`` (N, OBS_DIM).

        Updates ``state`` (N, state_dim) in place: it is already a private copy.
        """

    # --- the SB3 contract ---------------------------------------------------------
    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | tuple | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's policy contract; returns (normalised action, new state)."""
        single = np.ndim(observation) == 1
        obs = as_obs_batch(observation)
        n = obs.shape[0]
        mem, start = self._memory(state, episode_start, n)
        if mem is None:
            mem = self.initial_state(n)
        elif start is not None and start.any():
            mem[start] = self.initial_state(int(start.sum()))
        tau = self.torque(obs, mem)
        action = np.clip(tau / self.sim.tau_max, -1.0, 1.0)
        return (action[0] if single else action), mem

    def _memory(self, state: np.ndarray | tuple | None, episode_start: object,
                n: int) -> tuple[np.ndarray | None, np.ndarray | None]:
        """SB3's ``state``/``episode_start`` checked: (a private copy of the memory, or None
        for fresh episodes; the (n,) rows to restart, or None)."""
        if type(state) is tuple:  # SB3 may hand back what we returned, as is
            state = state[0] if len(state) == 1 else None
        mem = None
        if state is not None:
            if type(state) is np.ndarray and state.dtype == np.float64:
                mem = state.copy()
            else:
                mem = np.array(state, dtype=np.float64)
            if mem.shape != (n, self.state_dim):
                raise ValueError(
                    f"{type(self).__name__}: state must have shape ({n}, {self.state_dim}), "
                    f"got {mem.shape}"
                )
        start = None
        if episode_start is not None:
            start = np.asarray(episode_start, dtype=np.bool_).reshape(-1)
            if start.shape != (n,):
                raise ValueError(f"episode_start must have {n} entries, got {start.shape}")
        return mem, start

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class NominalModel:
    """The controllers' model of the robot: M, C Θ̇, G at measured joints (Eq. 16).

    For numpy callers (the compiled laws of :mod:`controllers.kernels` evaluate the same
    kernel directly, row by row).  A thin, allocation-light wrapper of the compiled kernel behind
    :func:`schonflies_env.robot.dynamics.joint_space_model` (the same code as the plant, with
    the *nominal* parameters).  Forward kinematics is warm-started from a pose guess the
    caller keeps in its memory; a row whose Newton iteration fails is retried once from
    ``HOME_POSE`` and, failing that, reported in ``ok`` (the caller decides what to do).
    """

    def __init__(self, params: RobotParams) -> None:
        self.params = params
        self._p = params.as_array()

    def evaluate(
        self, theta: np.ndarray, theta_dot: np.ndarray, pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(M (n,4,4), C Θ̇ (n,4), G (n,4), ok (n,)); ``pose`` (n,4) is updated in place."""
        th = np.ascontiguousarray(theta, dtype=np.float64)
        thd = np.ascontiguousarray(theta_dot, dtype=np.float64)
        X = np.ascontiguousarray(pose, dtype=np.float64)
        out = joint_model_rows(self._p, th, thd, X, True)
        M, cqd, G = out["M"], out["coriolis"], out["gravity"]
        bad = out["status"] != K.OK
        if bad.any():
            idx = np.flatnonzero(bad)
            Xr = np.ascontiguousarray(np.broadcast_to(HOME_POSE, (idx.size, 4))).copy()
            retry = joint_model_rows(self._p, th[idx], thd[idx], Xr, True)
            good = retry["status"] == K.OK
            gi = idx[good]
            X[gi], M[gi] = Xr[good], retry["M"][good]
            cqd[gi], G[gi] = retry["coriolis"][good], retry["gravity"][good]
            bad[gi] = False
        if X is not pose:
            pose[...] = X
        return M, cqd, G, ~bad


PARALLEL_MIN_ROWS = 256
"""chosen: a batch of at least this many rows per thread is split over numba's threads
(:func:`controllers.kernels.predict_rows_parallel`); below, starting the parallel region
costs more than the rows save (~0.3-1 µs each)."""


class CompiledController(Controller):
    """A controller whose law is one of the compiled kernels of :mod:`controllers.kernels`.

    The law is identified by ``law_kind`` (``KIND_*``) and its gains by the packed vector
    ``gains`` (built once, at construction: the parameter dataclasses are frozen).  The
    same kernel runs ``predict``/``torque`` for one observation or a batch, and the suite
    runner's compiled closed loop (:mod:`baselines.engine.runner`).
    """

    #: law code of :func:`controllers.kernels.law_row`
    law_kind: int = -1
    #: α [rad/s²] of the acceleration injection on this base (None: it has none)
    accel_scale: float | None = None
    _warm = False  # the compile notice has been given (class-wide, once per process)

    def __init__(self, nominal: RobotParams | None = None, sim: SimConfig | None = None) -> None:
        super().__init__(nominal, sim)
        self.nominal_array = self.nominal.as_array()  # the kernels' flat parameters
        self._ws = CK.new_scratch()
        self._cap = 0  # size of the cached per-call buffers below
        self._last_n = -1  # batch size of the views in self._last
        self._one: tuple | None = None  # the single-observation path (built at first use)
        cls = type(self)
        #: the compiled law is this controller's whole behaviour (a subclass that overrides
        #: ``torque`` or ``initial_state`` runs through the generic ``Controller.predict``)
        self.is_compiled_law = (self.law_kind >= 0
                                and cls.torque is CompiledController.torque
                                and cls.initial_state is CompiledController.initial_state)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_one"] = None  # an array table (addresses): built again on first use
        return state

    @property
    def default_accel_scale(self) -> float:
        """α [rad/s²] of an acceleration residual (``injection="acceleration"`` of the
        residual environment); AttributeError where the law takes no offset (a subclass
        that overrides the compiled law), so ``hasattr`` tells whether it does."""
        if self.accel_scale is None or not self.is_compiled_law:
            raise AttributeError(f"{type(self).__name__} takes no acceleration offset")
        return float(self.accel_scale)

    @property
    def gains(self) -> np.ndarray:
        """Packed gains of the law (``controllers.kernels.G_*`` columns)."""
        return self._g

    @property
    def initial_row(self) -> np.ndarray:
        """Memory row of a fresh episode."""
        return self._init

    def _pack(self, gains: dict[int, float], init: np.ndarray) -> None:
        g = np.zeros(CK.N_GAINS)
        g[CK.G_L] = self.sim.sample_time
        g[CK.G_TAU_MAX] = self.sim.tau_max
        for k, v in gains.items():
            g[k] = v
        self._g = g
        self._init = np.ascontiguousarray(init, dtype=np.float64)
        self._one = None  # its table points at the arrays above: built again on first use

    def initial_state(self, n: int) -> np.ndarray:
        return np.tile(self._init, (n, 1))

    def _buffers(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if n == self._last_n:  # the same batch size as the last call: the same views
            return self._last
        if n > self._cap:
            if not CompiledController._warm:
                CompiledController._warm = True
                for kernel in (CK.predict_rows_accel, CK.predict_rows_parallel,
                               CK.predict_table):
                    refresh(kernel, CK.SOURCES)
                notice("controller", [CK.predict_rows_accel, CK.predict_table],
                       CONTROLLER_COMPILE_S)
            self._cap = max(n, 2 * self._cap)
            self._tau = np.empty((self._cap, 4))
            self._no = np.zeros(self._cap, dtype=np.bool_)
            self._all = np.ones(self._cap, dtype=np.bool_)
        self._last_n, self._last = n, (self._tau[:n], self._no[:n], self._all[:n])
        return self._last

    def torque(self, obs: np.ndarray, state: np.ndarray) -> np.ndarray:
        obs = np.ascontiguousarray(obs, dtype=np.float64)
        n = obs.shape[0]
        if state.shape != (n, self.state_dim) or state.dtype != np.float64 or \
                not state.flags.c_contiguous:
            raise ValueError(f"state must be a C-contiguous float64 ({n}, {self.state_dim}) "
                             f"array, got {state.shape}")
        _, no, _ = self._buffers(n)
        tau = np.empty((n, 4))
        act = np.empty((n, 4))
        self._rows(obs, state, no, None, tau, act)
        return tau

    def predict(
        self,
        observation: np.ndarray,
        state: np.ndarray | tuple | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
        accel_offset: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """SB3's policy contract; returns (normalised action, new state).  One compiled
        call; the Python around it is kept to the checks the contract needs.

        :param accel_offset: (4,) or (N, 4) [rad/s²] added to the law's acceleration
            command inside the law (the residual environment's ``injection=
            "acceleration"``, :func:`controllers.kernels.law_row_accel`); None: the law
            alone (an offset of zeros gives the same bits).
        """
        if not self.is_compiled_law:
            if accel_offset is not None:
                raise ValueError(f"{type(self).__name__} overrides the compiled law: it takes "
                                 "no accel_offset")
            return super().predict(observation, state, episode_start, deterministic)
        if accel_offset is None and type(observation) is np.ndarray \
                and observation.shape == _OBS1 and observation.dtype is _F8:
            out = self._predict_one(observation, state, episode_start)
            if out is not None:
                return out
        obs = observation
        if type(obs) is not np.ndarray or obs.dtype != np.float64 or \
                not obs.flags.c_contiguous:
            obs = np.ascontiguousarray(obs, dtype=np.float64)
        single = obs.ndim == 1
        if obs.shape[-1] != OBS_DIM or obs.ndim > 2:
            raise ValueError(
                f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), got {obs.shape}")
        if single:
            obs = obs.reshape(1, OBS_DIM)
        n = obs.shape[0]
        tau, no, everyone = self._buffers(n)
        mem, start = self._memory(state, episode_start, n)
        if mem is None:
            mem, start = np.empty((n, self.state_dim)), everyone
        elif start is None:
            start = no
        act = np.empty((n, 4))
        off = None
        if accel_offset is not None:
            off = np.ascontiguousarray(np.broadcast_to(
                np.asarray(accel_offset, dtype=np.float64), (n, 4)))
            if not np.isfinite(off).all():
                raise ValueError("accel_offset must be finite")
        self._rows(obs, mem, start, off, tau, act)
        return (act[0] if single else act), mem

    def _predict_one(self, observation: np.ndarray, state: object,
                     episode_start: object) -> tuple[np.ndarray, np.ndarray] | None:
        """``predict`` of one float64 observation whose ``state`` is None or a (1, state_dim)
        float64 array and ``episode_start`` None or one bool (as a list, tuple or (1,)
        array): the single environment's loop.  One compiled call through an array table
        on buffers kept from call to call (the same law, the same bits as the batched path:
        tests/controllers/test_predict_rows.py); None where the arguments are of another
        kind (the general path checks them)."""
        kind = type(episode_start)
        if episode_start is None:
            fresh = False
        elif (kind is list or kind is tuple) and len(episode_start) == 1 \
                and type(episode_start[0]) in _FLAGS:
            fresh = bool(episode_start[0])
        elif kind is np.ndarray and episode_start.shape == _ONE and episode_start.dtype is _B1:
            fresh = bool(episode_start[0])
        else:
            return None
        entry, mem_shape, obs1, mem1, act1, _, table = self._one or self._single()
        if state is None:
            fresh = True
        elif not (type(state) is np.ndarray and state.shape == mem_shape
                  and state.dtype is _F8):
            return None
        else:
            mem1[...] = state
        obs1[...] = observation
        entry(table, self.law_kind, fresh)
        return act1.copy(), mem1.copy()

    def _single(self) -> tuple:
        """The buffers of :meth:`_predict_one` and their table: (entry point, memory shape,
        observation row, memory, action row, table arrays, table)."""
        self._buffers(1)  # the compile notice, once
        obs, mem = np.zeros((1, OBS_DIM)), np.zeros((1, self.state_dim))
        start, tau, act = np.zeros(1, dtype=np.bool_), np.zeros((1, 4)), np.zeros((1, 4))
        table = ArrayTable((obs, mem, start, self._init, self._g, self.nominal_array, self._ws,
                            CK.NO_OFFSET, tau, act), CK.PREDICT_LAYOUT)
        entry = entry_point(CK.predict_table, table.table, self.law_kind, True)
        self._one = (entry, mem.shape, obs[0], mem, act[0], table, table.table)
        return self._one

    def _rows(self, obs: np.ndarray, mem: np.ndarray, start: np.ndarray,
              off: np.ndarray | None, tau: np.ndarray, act: np.ndarray) -> None:
        """The law on every row: one compiled call, or contiguous chunks on numba's threads
        for a large batch (rows are independent: the same bits either way)."""
        n = obs.shape[0]
        # (asking numba for its thread count costs more than a small batch's law)
        chunks = 1 if n < 2 * PARALLEL_MIN_ROWS else min(numba.get_num_threads(),
                                                         n // PARALLEL_MIN_ROWS)
        off = CK.NO_OFFSET if off is None else off
        if chunks <= 1:
            CK.predict_rows_accel(self.law_kind, obs, mem, start, self._init, self._g,
                                  self.nominal_array, self._ws, off, tau, act)
            return
        # one parallel region (1.9x the serial law at N = 1024 on 2 cores; a Python thread
        # pool handing each thread a chunk reached 1.3x)
        CK.predict_rows_parallel(self.law_kind, obs, mem, start, self._init, self._g,
                                 self.nominal_array, off, tau, act, chunks)


class ModelBasedController(CompiledController):
    """Shared memory handling of the controllers that evaluate the nominal model.

    Memory: the pose estimate 𝒳̂ (warm start of forward kinematics of the nominal model,
    Eq. 16 through :func:`schonflies_env.robot.kernels.joint_model`; a failed solve is
    retried once from ``HOME_POSE``).  A row whose model evaluation fails (pose
    unreachable/singular for the nominal model) holds its previous command τ_{t-L}.
    """

    state_dim = CK.MODEL_STATE
    accel_scale = RESIDUAL_ACCEL_SCALE_MODEL

    def __init__(
        self,
        nominal: RobotParams | None = None,
        sim: SimConfig | None = None,
        initial_pose: np.ndarray | None = None,
    ) -> None:
        super().__init__(nominal, sim)
        pose = HOME_POSE if initial_pose is None else np.asarray(initial_pose, dtype=np.float64)
        if pose.shape != (4,) or not np.isfinite(pose).all():
            raise ValueError(f"initial_pose must be 4 finite numbers, got {initial_pose!r}")
        self.initial_pose = pose.copy()


__all__ = ["CompiledController", "Controller", "ModelBasedController", "NominalModel", "OBS_DIM"]
