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


def new_frame_figure() -> Any:
    """An offscreen (Agg) matplotlib figure for :func:`render_frame`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.8, 4.8), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def render_frame(fig: Any, params: RobotParams, pose: np.ndarray, reference_path: np.ndarray,
                 k: int, t: float, scenario_name: str) -> np.ndarray:
    """The robot at its true ``pose``, the reference path and the reference's point k,
    drawn on ``fig``: an (H, W, 3) uint8 array."""
    fig.clear()
    ax = fig.add_subplot(projection="3d")
    draw_robot(ax, params, pose, reference_path=reference_path, labels=False)
    X = reference_path
    ax.scatter(X[k, 0], X[k, 1], -X[k, 2], color="purple", s=30, marker="x")
    ax.view_init(elev=18, azim=-60)
    ax.set_title(f"t = {t:.3f} s   scenario: {scenario_name}", fontsize=9)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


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
