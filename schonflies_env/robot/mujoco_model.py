"""An independent MuJoCo model of the same mechanism: the yardstick for the plant.

Optional: ``pip install -e ".[mujoco]"``.  ``mujoco`` is imported inside the functions,
so importing this module never fails; calling one without MuJoCo raises an ImportError
that names the extra.

The model (built from the project's own :class:`~schonflies_env.robot.params.RobotParams`, in
the base frame of docs/model.md: Z down, gravity +g Z)
-------------------------------------------------------------------------------------
* **platform**: one body on three slide joints (x, y, z) and a hinge about Y (psi), the
  Schönflies motion that the four (SS)^2 parallelograms allow; mass m_p + payload at P,
  inertia I_pyy about its y axis (the other two axes never turn).  ``qpos`` of these four
  joints *is* the task-space pose (x, y, z, psi) (joint ``ref`` values are the home pose).
* **upper arm i**: hinge at A_i about n_i = r_i x Z (the actuated joint, a ``motor``
  with gear 1, unlimited), uniform rod of mass m_U from A_i to B_i: m_U l2^2/3 about the
  hinge, as the project's Eq. 12 assumes.
* **lower link i**: a body hinged at the elbow B_i by a universal joint (two hinges
  perpendicular to the link) and tied to the platform at C_i by a ``connect`` equality
  (a ball joint).  Its mass is the project's lumping *exactly*: m_L/2 at B_i and m_L/2
  at C_i, i.e. mass m_L at the midpoint with inertia (m_L/2)(l3/2)^2 x 2 = m_L l3^2/4
  about every axis through the midpoint perpendicular to the link and **zero** about the
  link (two point masses).  MuJoCo needs a positive inertia: the axial component of the
  link and of the upper-arm rod (whose hinge is perpendicular to it, so it never enters)
  is ``EPS_INERTIA`` = 1e-12 kg m^2.  The acceleration error it causes is proportional
  to it (measured over the workspace: 8e-9 relative at 1e-8, 8e-13 at 1e-12, the
  rounding floor ~1e-14 at 1e-14).
  U instead of S at the elbow removes the link's idle spin, so the model has exactly
  16 dofs - 12 constraint rows = 4 degrees of freedom.

Kinetic and potential energy of this model are term by term those of Eqs. 9-10 (the
half-masses at C_i sum to 2 m_L at P and 2 m_L l4^2 about y because sum s_i = sum t_i = 0
and every C_i is l4 from the platform's y axis).  So accelerations can agree to rounding.

Constraint solve: two ways, both from MuJoCo's quantities
-----------------------------------------------------------
MuJoCo's own solver (``mj_forward``) treats every constraint as *soft*: it solves
J qacc = aref - R f with aref = -b (J qvel) - k r, the regulariser R = (1 - d)/d A_ii
and d <= 0.9999 (mjMAXIMP), **and it omits the velocity-product term Jdot qvel** (its
constraint acceleration is J qacc, not J qacc + Jdot qvel; the drift this leaves is what
the Baumgarte terms b, k pull back).  With the hardest settings (solimp d = 0.9999,
solref time constant 2 dt, Newton solver, tolerance 1e-14) that is measured in
tests/robot/test_mujoco.py: ~1e-4 relative at rest (the regulariser) and larger with velocity
(the missing Jdot qvel).  ``task_acceleration(..., method="kkt")`` (the default) takes
MuJoCo's mass matrix (``mj_fullM``), bias forces (``qfrc_bias``: Coriolis + gravity by
MuJoCo's recursive Newton-Euler), actuator forces, the constraint Jacobian (``mj_jac`` of
both ends of each connect) and Jdot qvel (``mj_jacDot``), and solves the rigid KKT system

    [M  J^T] [qacc  ]   [qfrc_actuator - qfrc_bias]
    [J  0  ] [lambda] = [-Jdot qvel               ]

with numpy: the hard-constraint acceleration, nothing of the project's model involved.
``method="mujoco"`` returns MuJoCo's own ``qacc``.
"""

from __future__ import annotations

import time

import numpy as np

from schonflies_env.robot import kernels as K
from schonflies_env.robot.kinematics import inverse_kinematics, joint_velocity
from schonflies_env.robot.params import HOME_POSE, RobotParams

INSTALL_HINT = 'MuJoCo is an optional dependency: pip install -e ".[mujoco]"'
EPS_INERTIA = 1e-12
"""kg m^2: the inertia MuJoCo needs where the project's point masses have none."""
# Hardest constraint settings MuJoCo accepts: impedance at mjMAXIMP everywhere, and the
# reference time constant at its safe minimum 2 dt (refsafe clamps anything smaller).
SOLIMP_HARD = (0.9999, 0.9999, 0.001, 0.5, 2.0)
PLATFORM_JOINTS = ("x", "y", "z", "psi")


def _mujoco():
    try:
        import mujoco
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(INSTALL_HINT) from exc
    return mujoco


def _fmt(v) -> str:
    return " ".join(repr(float(x)) for x in np.ravel(v))


def _rod_inertial(mass: float, centre: np.ndarray, transverse: float,
                  axis: np.ndarray) -> str:
    """An <inertial> whose principal z axis is ``axis``: ``transverse`` about the two
    perpendicular axes through ``centre``, EPS_INERTIA about ``axis`` itself (a thin rod,
    or two point masses at its ends)."""
    return (f'<inertial pos="{_fmt(centre)}" mass="{mass!r}" zaxis="{_fmt(axis)}" '
            f'diaginertia="{transverse!r} {transverse!r} {EPS_INERTIA!r}"/>')


def _geometry(params: RobotParams, pose: np.ndarray) -> dict[str, np.ndarray]:
    """A_i, B_i, C_i, P, theta at a pose (docs/model.md layout, the project's IK)."""
    th = inverse_kinematics(params, pose)
    r = np.stack([K.ARM_C, K.ARM_S, np.zeros(4)], axis=-1)
    zhat = np.array([0.0, 0.0, 1.0])
    A = params.l1 * r
    u = np.cos(th)[:, None] * r + np.sin(th)[:, None] * zhat
    B = A + params.l2 * u
    psi = pose[3]
    xp = np.array([np.cos(psi), 0.0, -np.sin(psi)])
    P = np.asarray(pose[:3], float)
    C = P + params.l4 * K.PLAT_S[:, None] * xp + params.l5 * K.PLAT_T[:, None] * [0.0, 1.0, 0.0]
    n = np.cross(r, zhat)  # hinge axes n_i = r_i x Z
    return {"A": A, "B": B, "C": C, "P": P, "theta": th, "u": u, "n": n}


def _link_axes(w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal (a1, a2, w_hat) with a1 x a2 = w_hat: the universal joint's axes."""
    wh = w / np.linalg.norm(w)
    ref = np.array([0.0, 1.0, 0.0]) if abs(wh[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    a1 = np.cross(ref, wh)
    a1 /= np.linalg.norm(a1)
    a2 = np.cross(wh, a1)
    return a1, a2, wh


DRIVE_KEYS = ("armature", "damping", "frictionloss", "time_constant", "gain")
"""The drive train MuJoCo can model on the actuated hinges (docs/fidelity.md): reflected
inertia [kg m^2], viscous damping [N m s/rad], dry friction [N m] (a friction-loss
constraint at the hardest settings), the actuator's first-order filter (``filterexact``)
time constant [s] (0: none) and the actuator gain (the gear efficiency)."""


def _drive(drive: dict | None) -> dict[str, float]:
    d = {"armature": 0.0, "damping": 0.0, "frictionloss": 0.0, "time_constant": 0.0,
         "gain": 1.0}
    if drive:
        bad = sorted(set(drive) - set(DRIVE_KEYS))
        if bad:
            raise ValueError(f"unknown drive keys {bad}; known: {list(DRIVE_KEYS)}")
        d.update({k: float(v) for k, v in drive.items()})
    return d


def mjcf(params: RobotParams, dt: float = 1e-4, integrator: str = "RK4",
         drive: dict | None = None) -> str:
    """The MJCF text of the mechanism, assembled at the home pose (its reference
    configuration, where every loop is closed); ``drive``: :data:`DRIVE_KEYS` on every
    actuated hinge and its actuator."""
    dv = _drive(drive)
    g = _geometry(params, np.asarray(HOME_POSE, float))
    m_plat = params.m_p + params.payload
    ipyy = params.i_pyy
    sr = f"{2.0 * dt!r} 1"
    si = _fmt(SOLIMP_HARD)
    arms, eqs, motors = [], [], []
    rel_C = g["C"] - g["P"]
    for i in range(4):
        w = g["C"][i] - g["B"][i]
        a1, a2, _ = _link_axes(w)
        arm_in = _rod_inertial(params.m_u, params.l2 / 2 * g["u"][i],
                               params.m_u * params.l2**2 / 12.0, g["u"][i])
        link_in = _rod_inertial(params.m_l, w / 2, params.m_l * params.l3**2 / 4.0, w)
        arms.append(f"""
    <body name="arm{i + 1}" pos="{_fmt(g['A'][i])}">
      <joint name="theta{i + 1}" type="hinge" axis="{_fmt(g['n'][i])}"
             ref="{float(g['theta'][i])!r}" armature="{dv['armature']!r}"
             damping="{dv['damping']!r}" frictionloss="{dv['frictionloss']!r}"
             solreffriction="{sr}" solimpfriction="{si}"/>
      {arm_in}
      <geom type="capsule" fromto="0 0 0 {_fmt(params.l2 * g['u'][i])}" size="0.012"
            rgba="0.2 0.4 0.8 1"/>
      <body name="link{i + 1}" pos="{_fmt(g['B'][i] - g['A'][i])}">
        <joint name="elbow{i + 1}a" type="hinge" axis="{_fmt(a1)}"/>
        <joint name="elbow{i + 1}b" type="hinge" axis="{_fmt(a2)}"/>
        {link_in}
        <geom type="capsule" fromto="0 0 0 {_fmt(w)}" size="0.006" rgba="0.8 0.5 0.2 1"/>
        <site name="c{i + 1}" pos="{_fmt(w)}" size="0.01"/>
      </body>
    </body>""")
        eqs.append(f'    <connect name="loop{i + 1}" body1="link{i + 1}" body2="platform" '
                   f'anchor="{_fmt(w)}" solref="{sr}" solimp="{si}"/>')
        if dv["time_constant"] > 0.0:
            motors.append(f'    <general name="motor{i + 1}" joint="theta{i + 1}" '
                          f'dyntype="filter" dynprm="{dv["time_constant"]!r}" '
                          f'gainprm="{dv["gain"]!r}" biastype="none"/>')
        else:
            motors.append(f'    <motor name="motor{i + 1}" joint="theta{i + 1}" '
                          f'gear="{dv["gain"]!r}"/>')
    plat_geoms = "\n".join(
        f'      <geom type="capsule" fromto="0 0 0 {_fmt(rel_C[i])}" size="0.008" '
        f'rgba="0.3 0.7 0.3 1"/>' for i in range(4))
    return f"""<mujoco model="schonflies_veloce">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{dt!r}" integrator="{integrator}" gravity="0 0 {params.g!r}"
          solver="Newton" iterations="200" tolerance="1e-14" ls_tolerance="1e-10">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" group="1"/>
  </default>
  <worldbody>
    <body name="platform" pos="{_fmt(g['P'])}">
      <joint name="x" type="slide" axis="1 0 0" ref="{float(g['P'][0])!r}"/>
      <joint name="y" type="slide" axis="0 1 0" ref="{float(g['P'][1])!r}"/>
      <joint name="z" type="slide" axis="0 0 1" ref="{float(g['P'][2])!r}"/>
      <joint name="psi" type="hinge" axis="0 1 0" ref="{float(HOME_POSE[3])!r}"/>
      <inertial pos="0 0 0" mass="{m_plat!r}" diaginertia="{ipyy!r} {ipyy!r} {ipyy!r}"/>
{plat_geoms}
    </body>{''.join(arms)}
  </worldbody>
  <equality>
{chr(10).join(eqs)}
  </equality>
  <actuator>
{chr(10).join(motors)}
  </actuator>
</mujoco>
"""


def build_model(params: RobotParams | None = None, dt: float = 1e-4,
                integrator: str = "RK4", drive: dict | None = None):
    """``mujoco.MjModel`` of the mechanism (see the module docstring), with ``drive``
    (:data:`DRIVE_KEYS`) on the actuated hinges."""
    mujoco = _mujoco()
    return mujoco.MjModel.from_xml_string(mjcf(params or RobotParams(), dt, integrator, drive))


def _addr(model, name: str) -> tuple[int, int]:
    mujoco = _mujoco()
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
    return int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j])


def platform_dofs(model) -> np.ndarray:
    """dof indices of x, y, z, psi (qpos and qvel coincide: no ball/free joints)."""
    return np.array([_addr(model, n)[1] for n in PLATFORM_JOINTS])


def shoulder_dofs(model) -> np.ndarray:
    """dof indices of the actuated joints theta_1..theta_4."""
    return np.array([_addr(model, f"theta{i + 1}")[1] for i in range(4)])


def _loop_jacobians(model, data, dot: bool = False) -> np.ndarray:
    """(12, nv) Jacobian of the four connect residuals C_link - C_platform (or its time
    derivative with ``dot``), from mj_jac / mj_jacDot at the link's end site."""
    mujoco = _mujoco()
    fn = mujoco.mj_jacDot if dot else mujoco.mj_jac
    plat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "platform")
    J = np.zeros((12, model.nv))
    jp = np.zeros((3, model.nv))
    jr = np.zeros((3, model.nv))
    for i in range(4):
        link = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"link{i + 1}")
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"c{i + 1}")
        pt = data.site_xpos[site].copy()
        fn(model, data, jp, jr, pt, link)
        J[3 * i:3 * i + 3] = jp
        fn(model, data, jp, jr, pt, plat)
        J[3 * i:3 * i + 3] -= jp
    return J


def set_state(model, data, pose, pose_dot, params: RobotParams | None = None) -> None:
    """Put the MuJoCo model in the project's task-space state [pose, pose_dot].

    Shoulder angles and rates from the project's IK and Θ̇ = J^-1 𝒳̇; the universal
    joints' angles from the geometry (the link's direction C_i - B_i), their rates from
    the loop constraints (least squares on J qvel = 0, exact at a consistent state).
    Ends with ``mj_forward``.
    """
    mujoco = _mujoco()
    params = params or RobotParams()
    pose = np.asarray(pose, float)
    pose_dot = np.asarray(pose_dot, float)
    g = _geometry(params, pose)
    gh = _geometry(params, np.asarray(HOME_POSE, float))
    thd = joint_velocity(params, pose, pose_dot)
    qpos = np.zeros(model.nq)
    qvel = np.zeros(model.nv)
    known = []
    for k, name in enumerate(PLATFORM_JOINTS):
        qa, va = _addr(model, name)
        qpos[qa], qvel[va] = pose[k], pose_dot[k]
        known.append(va)
    for i in range(4):
        qa, va = _addr(model, f"theta{i + 1}")
        qpos[qa], qvel[va] = g["theta"][i], thd[i]
        known.append(va)
        # Direction of the link in the arm's frame (which turns about n_i by theta - ref),
        # then in the universal joint's basis (a1, a2, w_home): R1(q1) R2(q2) e3 = d.
        a1, a2, wh = _link_axes(gh["C"][i] - gh["B"][i])
        ang = g["theta"][i] - gh["theta"][i]
        w = (g["C"][i] - g["B"][i]) / params.l3
        n = g["n"][i]
        # rotate w by -ang about n (Rodrigues) into the arm's reference frame
        c, s = np.cos(-ang), np.sin(-ang)
        d = w * c + np.cross(n, w) * s + n * np.dot(n, w) * (1 - c)
        dx, dy, dz = d @ a1, d @ a2, d @ wh
        qpos[_addr(model, f"elbow{i + 1}b")[0]] = np.arcsin(np.clip(dx, -1.0, 1.0))
        qpos[_addr(model, f"elbow{i + 1}a")[0]] = np.arctan2(-dy, dz)
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    J = _loop_jacobians(model, data)
    known = np.array(known)
    free = np.setdiff1d(np.arange(model.nv), known)
    qvel[free] = np.linalg.lstsq(J[:, free], -J[:, known] @ qvel[known], rcond=None)[0]
    data.qvel[:] = qvel
    mujoco.mj_forward(model, data)


def loop_residual(model, data) -> float:
    """max |C_link - C_platform| over the four loops [m] (0 at a consistent state)."""
    mujoco = _mujoco()
    plat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "platform")
    worst = 0.0
    for i in range(4):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"c{i + 1}")
        eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"loop{i + 1}")
        # the platform's anchor: body2's point, stored by the compiler in eq_data[3:6]
        p2 = data.xpos[plat] + data.xmat[plat].reshape(3, 3) @ model.eq_data[eq, 3:6]
        worst = max(worst, float(np.max(np.abs(data.site_xpos[site] - p2))))
    return worst


def kkt_qacc(model, data) -> np.ndarray:
    """Rigid-constraint qacc from MuJoCo's M, qfrc_bias, qfrc_actuator, J and Jdot qvel
    (call after mj_forward)."""
    mujoco = _mujoco()
    M = np.zeros((model.nv, model.nv))
    try:  # MuJoCo >= 3.3 (or so): mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, M)
    except TypeError:  # MuJoCo 3.1-3.2: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, M, data.qM)
    J = _loop_jacobians(model, data)
    Jd = _loop_jacobians(model, data, dot=True)
    nc = J.shape[0]
    kkt = np.zeros((model.nv + nc, model.nv + nc))
    kkt[:model.nv, :model.nv] = M
    kkt[:model.nv, model.nv:] = J.T
    kkt[model.nv:, :model.nv] = J
    rhs = np.concatenate([data.qfrc_actuator + data.qfrc_passive - data.qfrc_bias,
                          -Jd @ data.qvel])
    return np.linalg.solve(kkt, rhs)[:model.nv]


def task_acceleration(params: RobotParams, pose, pose_dot, tau, method: str = "kkt",
                      model=None, data=None) -> np.ndarray:
    """𝒳̈ = (ẍ, ÿ, z̈, ψ̈) computed by MuJoCo for the torques ``tau`` on θ_1..θ_4.

    ``method="kkt"``: rigid constraints from MuJoCo's quantities (module docstring);
    ``method="mujoco"``: MuJoCo's own soft-constraint solve (``data.qacc``).
    """
    mujoco = _mujoco()
    if method not in ("kkt", "mujoco"):
        raise ValueError(f"method must be 'kkt' or 'mujoco', got {method!r}")
    if model is None:
        model = build_model(params)
    if data is None:
        data = mujoco.MjData(model)
    data.ctrl[:] = np.asarray(tau, float)
    set_state(model, data, pose, pose_dot, params)
    qacc = kkt_qacc(model, data) if method == "kkt" else data.qacc.copy()
    return qacc[platform_dofs(model)]


def task_state(model, data) -> np.ndarray:
    """[𝒳, 𝒳̇] read back from the platform's joints."""
    mujoco = _mujoco()  # noqa: F841  (same error message when missing)
    idx = platform_dofs(model)
    return np.concatenate([data.qpos[idx], data.qvel[idx]])


def simulate(params: RobotParams, pose, pose_dot, tau, seconds: float, dt: float = 1e-4,
             integrator: str = "RK4", every: int | None = None, method: str = "mujoco",
             drive: dict | None = None):
    """Open-loop run under constant ``tau``; returns (times, [𝒳, 𝒳̇] rows), sampled every
    ``every`` steps (default: only the start and the end).

    ``method="mujoco"``: ``mj_step`` with MuJoCo's ``integrator`` (its soft constraints).
    ``method="kkt"``: classic RK4 on (qpos, qvel) with the rigid :func:`kkt_qacc` (every
    joint is a hinge or a slide, so qpos integrates like qvel); ``integrator`` unused.
    """
    mujoco = _mujoco()
    if method not in ("kkt", "mujoco"):
        raise ValueError(f"method must be 'kkt' or 'mujoco', got {method!r}")
    model = build_model(params, dt, integrator, drive)
    if method == "kkt" and (model.na or _drive(drive)["frictionloss"]):
        raise ValueError("method='kkt' integrates (qpos, qvel) only: no actuator filter or "
                         "friction loss (use method='mujoco')")
    data = mujoco.MjData(model)
    data.ctrl[:] = np.asarray(tau, float)
    set_state(model, data, pose, pose_dot, params)
    n = int(round(seconds / dt))
    every = every or n
    ts, rows = [0.0], [task_state(model, data)]

    def acc(q, v):
        data.qpos[:] = q
        data.qvel[:] = v
        mujoco.mj_forward(model, data)
        return kkt_qacc(model, data)

    def rk4(k):
        q, v = data.qpos.copy(), data.qvel.copy()
        h = dt
        for _ in range(k):
            a1 = acc(q, v)
            q2, v2 = q + h / 2 * v, v + h / 2 * a1
            a2 = acc(q2, v2)
            q3, v3 = q + h / 2 * v2, v + h / 2 * a2
            a3 = acc(q3, v3)
            q4, v4 = q + h * v3, v + h * a3
            a4 = acc(q4, v4)
            q = q + h / 6 * (v + 2 * v2 + 2 * v3 + v4)
            v = v + h / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        data.qpos[:] = q
        data.qvel[:] = v
        mujoco.mj_forward(model, data)

    done = 0
    while done < n:
        k = min(every, n - done)
        if method == "mujoco":
            mujoco.mj_step(model, data, k)
        else:
            rk4(k)
        done += k
        ts.append(done * dt)
        rows.append(task_state(model, data))
    return np.array(ts), np.array(rows)


def realtime_factor(params: RobotParams | None = None, seconds: float = 1.0,
                    dt: float = 1e-4, integrator: str = "RK4",
                    tau=None) -> float:
    """Simulated seconds per wall second of MuJoCo for an open-loop run from the home
    pose under a constant torque (default: zero), ``mj_step`` in compiled loops of
    1000 steps (no per-step Python).  Best of the run split in 5 parts."""
    mujoco = _mujoco()
    params = params or RobotParams()
    model = build_model(params, dt, integrator)
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.0 if tau is None else np.asarray(tau, float)
    set_state(model, data, HOME_POSE, np.zeros(4), params)
    n = max(1, int(round(seconds / dt)))
    chunk = min(1000, n)
    mujoco.mj_step(model, data, min(100, n))  # warm caches
    set_state(model, data, HOME_POSE, np.zeros(4), params)
    parts = max(1, min(5, n // chunk))
    per = n // parts
    best = 0.0
    for _ in range(parts):
        t0 = time.perf_counter()
        done = 0
        while done < per:
            k = min(chunk, per - done)
            mujoco.mj_step(model, data, k)
            done += k
        best = max(best, per * dt / (time.perf_counter() - t0))
    return best
