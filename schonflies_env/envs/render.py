"""Pictures of the robot, drawn from the model's own kinematics (matplotlib, offscreen)."""

from __future__ import annotations

from typing import Any

import numpy as np

from schonflies_env.robot.kinematics import arm_points
from schonflies_env.robot.params import RobotParams

ARM_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red")


def draw_robot(
    ax: Any,
    params: RobotParams,
    pose: np.ndarray,
    reference_path: np.ndarray | None = None,
    actual_path: np.ndarray | None = None,
    labels: bool = True,
) -> None:
    """Draw the manipulator at ``pose`` on a 3-D matplotlib axis.

    The base frame's Z points down (gravity), so the plot's vertical axis is -Z: the
    base is at the top, as on the real robot.

    :param reference_path: optional (K, 4) or (K, 3) poses drawn as a dashed line.
    :param actual_path: optional (K, 4) or (K, 3) poses drawn as a solid line.
    """
    pts = arm_points(params, np.asarray(pose, float))
    A, B, C, P = pts["A"], pts["B"], pts["C"], pts["P"]

    def up(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        v = np.asarray(v)
        return v[..., 0], v[..., 1], -v[..., 2]

    base = np.vstack([A, A[:1]])
    ax.plot(*up(base), color="0.3", lw=2)
    for i in range(4):
        c = ARM_COLOURS[i]
        ax.plot(*up(np.stack([A[i], B[i]])), color=c, lw=4, solid_capstyle="round")
        ax.plot(*up(np.stack([B[i], C[i]])), color=c, lw=1.5)
        ax.scatter(*up(A[i]), color=c, s=20)
        if labels:
            ax.text(*up(A[i] * 1.25), f"A{i + 1}", color=c, fontsize=8)
    plat = np.vstack([C[0], C[1], C[2], C[3], C[0]])
    ax.plot(*up(plat), color="k", lw=2)
    ax.scatter(*up(P), color="k", s=25)
    for path, style, name in ((reference_path, "--", "reference"), (actual_path, "-", "actual")):
        if path is not None:
            q = np.asarray(path, float)
            ax.plot(q[:, 0], q[:, 1], -q[:, 2], style, color="purple", lw=1, label=name)
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_zlabel("-Z [m] (up)")
    span = params.l1 + params.l2
    ax.set_xlim(-span, span)
    ax.set_ylim(-span, span)
    ax.set_zlim(-(params.l2 + params.l3) * 1.05, 0.1)
    try:
        ax.set_box_aspect((2 * span, 2 * span, (params.l2 + params.l3) * 1.05 + 0.1))
    except AttributeError:  # old matplotlib
        pass


ERROR_GAIN = 50.0
"""chosen: the 3-D error vector is drawn 50x its length (ANFITSM-TDE's task errors are
~0.1-1 mm: 5-50 mm on the picture, the robot spans ~1 m)."""
FAULT_COLOUR = "crimson"
ALARM_COLOUR = "gold"


def _up(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    v = np.asarray(v)
    return v[..., 0], v[..., 1], -v[..., 2]


class FrameRenderer:
    """Episode frames drawn fast: the figure, its axes and every artist are made once;
    a frame only sets the artists' data and blits them over the saved static background
    (axes, panes, the reference path), so a frame costs a few milliseconds, not a full 3-D
    redraw (``benchmarks/bench_render.py``).

    A frame (640 x 480): left, the robot at its true pose, the reference path (dashed) and
    point (x), the task-space position error as a vector from the reference point drawn
    :data:`ERROR_GAIN` times its length; faulty arms (ground truth, from the fault's onset
    on) get a crimson halo and their actuator's status line turns crimson; an actuator the
    FDI flags gets a gold star at its elbow.  Right: one status line per actuator a1..a4
    and the measured joint errors |Θ_i − Θ_d,i| [mrad] over the episode so far (log
    scale, dotted lines at the fault onsets, stars at the first FDI flags).
    """

    def __init__(self, params: RobotParams, reference_path: np.ndarray, duration: float,
                 error_bound: float) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.params = params
        self.fig = fig = Figure(figsize=(6.4, 4.8), dpi=100)
        self.canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 0.62, 0.93), projection="3d")
        self.ax = ax
        self.reference_path = X = np.asarray(reference_path, float)
        ax.plot(X[:, 0], X[:, 1], -X[:, 2], "--", color="purple", lw=1)
        span = params.l1 + params.l2
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax.set_zlim(-(params.l2 + params.l3) * 1.05, 0.1)
        ax.set_box_aspect((2 * span, 2 * span, (params.l2 + params.l3) * 1.05 + 0.1))
        ax.view_init(elev=18, azim=-60)
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        self.dynamic: list[Any] = []

        def line(axes: Any, *args: Any, **kw: Any) -> Any:
            (art,) = axes.plot(*args, animated=True, **kw)
            self.dynamic.append(art)
            return art

        z3 = ([0.0], [0.0], [0.0])
        self.base = line(ax, *z3, color="0.3", lw=2)
        self.halo = [line(ax, *z3, color=FAULT_COLOUR, lw=11, alpha=0.45,
                          solid_capstyle="round") for _ in range(4)]
        self.upper = [line(ax, *z3, color=c, lw=4, solid_capstyle="round")
                      for c in ARM_COLOURS]
        self.fore = [line(ax, *z3, color=c, lw=1.5) for c in ARM_COLOURS]
        self.star = [line(ax, *z3, ls="", marker="*", ms=16, color=ALARM_COLOUR, mec="k")
                     for _ in range(4)]
        self.platform = line(ax, *z3, color="k", lw=2)
        self.ref_point = line(ax, *z3, ls="", marker="x", ms=7, color="purple")
        self.error_vec = line(ax, *z3, color=FAULT_COLOUR, lw=2)
        self.title = fig.text(0.02, 0.96, "", fontsize=9, animated=True)
        self.dynamic.append(self.title)
        self.status = []
        for i in range(4):
            t = fig.text(0.6, 0.88 - 0.055 * i, "", fontsize=7, color=ARM_COLOURS[i],
                         family="monospace", animated=True)
            self.status.append(t)
            self.dynamic.append(t)
        fig.text(0.6, 0.93, f"error vector x{ERROR_GAIN:g} (crimson)", fontsize=7,
                 color="0.3")
        ex = fig.add_axes((0.70, 0.1, 0.28, 0.5))
        self.err_ax = ex
        ex.set_yscale("log")
        ex.set_xlim(0.0, duration)
        ex.set_ylim(1e-3, 2e3 * error_bound)
        ex.axhline(1e3 * error_bound, color="k", lw=0.8, ls="--")
        ex.set_xlabel("t [s]", fontsize=8)
        ex.set_ylabel("|joint error| [mrad]", fontsize=8)
        ex.tick_params(labelsize=7)
        self.err_lines = [line(ex, [0.0], [1e-3], color=c, lw=1) for c in ARM_COLOURS]
        self.onset_lines = [line(ex, [0.0, 0.0], [1e-3, 1e-3], color=c, lw=0.8, ls=":")
                            for c in ARM_COLOURS]
        self.alarm_marks = [line(ex, [0.0], [1e-3], ls="", marker="*", ms=9, color=c, mec="k")
                            for c in ARM_COLOURS]
        self._bg: Any = None
        self._hist_t: list[float] = []
        self._hist_e: list[np.ndarray] = []
        self._alarm_t = np.full(4, np.nan)

    def __getstate__(self) -> dict[str, Any]:
        raise TypeError("a FrameRenderer holds a matplotlib figure: make a new one")

    def _background(self) -> None:
        self.canvas.draw()  # static parts only: the dynamic artists are animated
        self._bg = self.canvas.copy_from_bbox(self.fig.bbox)

    def frame(self, pose: np.ndarray, k: int, t: float, scenario: Any,
              fault_active: np.ndarray, joint_error: np.ndarray,
              alarm: np.ndarray | None = None,
              alarm_since: np.ndarray | None = None) -> np.ndarray:
        """One (480, 640, 3) uint8 frame.

        :param pose: the true pose (x, y, z, ψ); ``k``: the reference's sample; ``t`` [s].
        :param scenario: the episode's Scenario (name, faults: labels of the status lines).
        :param fault_active: (4,) ground truth, actuator i's fault has begun.
        :param joint_error: (4,) measured Θ − Θ_d [rad] (history kept until t goes back).
        :param alarm: (4,) FDI flags now, or None (no FDI shown).
        :param alarm_since: (4,) time [s] of each actuator's first alarm (NaN: none yet), as
            the caller saw it step by step; None: the first frame that shows the flag (a
            time rounded to the frames, and an alarm between two frames is missed).
        """
        if self._hist_t and t < self._hist_t[-1]:  # a new episode
            self._hist_t, self._hist_e = [], []
            self._alarm_t[:] = np.nan
        self._hist_t.append(float(t))
        self._hist_e.append(np.abs(np.asarray(joint_error, float)) * 1e3)
        p = self.params
        pts = arm_points(p, np.asarray(pose, float))
        A, B, C, P = pts["A"], pts["B"], pts["C"], pts["P"]
        self.base.set_data_3d(*_up(np.vstack([A, A[:1]])))
        self.platform.set_data_3d(*_up(np.vstack([C, C[:1]])))
        active = np.asarray(fault_active, bool)
        flags = np.zeros(4, bool) if alarm is None else np.asarray(alarm, bool)
        if alarm_since is not None:
            self._alarm_t[:] = np.asarray(alarm_since, float)
        else:
            new = flags & np.isnan(self._alarm_t)
            self._alarm_t[new] = t
        faults = {f.actuator: f for f in scenario.faults}
        hist_t = np.asarray(self._hist_t)
        hist_e = np.maximum(np.asarray(self._hist_e), 1e-3)
        for i in range(4):
            ab = _up(np.stack([A[i], B[i]]))
            self.upper[i].set_data_3d(*ab)
            self.fore[i].set_data_3d(*_up(np.stack([B[i], C[i]])))
            self.halo[i].set_data_3d(*ab)
            self.halo[i].set_visible(bool(active[i]))
            self.star[i].set_data_3d(*_up(B[i][None]))
            self.star[i].set_visible(bool(flags[i]))
            self.err_lines[i].set_data(hist_t, hist_e[:, i])
            f = faults.get(i)
            on = f is not None and bool(active[i])
            self.onset_lines[i].set_data([f.onset, f.onset] if f else [0, 0], [1e-3, 1e6])
            self.onset_lines[i].set_visible(f is not None)
            ta = self._alarm_t[i]
            self.alarm_marks[i].set_data([ta], [hist_e[np.searchsorted(hist_t, ta), i]]
                                         if np.isfinite(ta) else [1e-3])
            self.alarm_marks[i].set_visible(bool(np.isfinite(ta)))
            text = f"a{i + 1} ok"
            if f is not None:
                text = (f"a{i + 1} {f.kind} {f.magnitude:+.3g} @{f.onset:.2f}s"
                        + (" FAULT" if on else ""))
            if np.isfinite(ta):
                text += f", FDI {ta:.3f}s"
            self.status[i].set_text(text)
            self.status[i].set_color(FAULT_COLOUR if on else ARM_COLOURS[i])
            self.status[i].set_fontweight("bold" if on else "normal")
        xr = self.reference_path[k, :3]
        self.ref_point.set_data_3d(*_up(xr[None]))
        tip = xr + ERROR_GAIN * (np.asarray(P) - xr)
        self.error_vec.set_data_3d(*_up(np.stack([xr, tip])))
        err_mm = 1e3 * float(np.linalg.norm(np.asarray(P) - xr))
        self.title.set_text(f"t = {t:.3f} s   {scenario.name}   "
                            f"|position error| = {err_mm:.2f} mm")
        if self._bg is None:
            self._background()
        self.canvas.restore_region(self._bg)
        for art in self.dynamic:
            if art.get_visible():
                (art.axes or self.fig).draw_artist(art)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def robot_figure(params: RobotParams, pose: np.ndarray, path: str | None = None,
                 reference_path: np.ndarray | None = None, title: str | None = None):
    """A stand-alone figure of the robot (saved to ``path`` when given)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    draw_robot(ax, params, pose, reference_path=reference_path)
    ax.view_init(elev=18, azim=-60)
    if title:
        ax.set_title(title)
    if path is not None:
        fig.savefig(path, dpi=120, bbox_inches="tight")
        plt.close(fig)
    return fig


def _main() -> None:
    import argparse

    from schonflies_env.robot.params import HOME_POSE
    from schonflies_env.task.trajectory import TrajectoryConfig, task_reference

    ap = argparse.ArgumentParser(description="Draw the robot at its home pose with the "
                                 "default reference path.")
    ap.add_argument("out", help="PNG file to write")
    args = ap.parse_args()
    cfg = TrajectoryConfig()
    X, _, _ = task_reference(cfg, np.linspace(0.0, cfg.duration, 400))
    robot_figure(RobotParams(), HOME_POSE, args.out, reference_path=X,
                 title="Schönflies robot at HOME_POSE (x=y=0, z=0.75 m, ψ=0.9 rad)")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    _main()
