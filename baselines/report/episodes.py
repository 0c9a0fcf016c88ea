"""Episode pages: which (policy, scenario) pairs, re-simulated deterministically.

A registered controller (``policy_kind`` "compiled", ``policy_spec`` a registry name) is
re-run on its suite episode with its record's noise seed through the compiled runner
(:func:`baselines.engine.runner.run_rows`, the benchmark's path) with the TDE residual (Eq. 42)
logged; the re-simulated ITAE* must equal the record's.  Any other policy is re-run on the
engine's vector-env path in the batch of episodes the engine ran its record in
(:func:`evaluation_batch`: a torch policy's float32 inference depends on the batch), one run
per batch whatever the number of its pages.  Another kind needs a re-simulation hook:
register one in :data:`RESIMULATORS` (kind -> function of (records, the suite episodes of
their batch) -> their :class:`Trace`); until then its pages say so.

The animation is drawn by the environment's own renderer
(:class:`schonflies_env.envs.render.FrameRenderer`, what ``schonflies_env.envs.animate``
records) from the logged poses, one frame per 1/``gif_fps`` s of simulated time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from baselines.report.params import ReportParams


@dataclass
class Trace:
    """The logged signals of one re-simulated episode on t_k = k L (NaN after a loss)."""

    t: np.ndarray  # (K+1,)
    joint_error: np.ndarray  # (K+1, 4) measured Θ - Θ_d [rad]
    torque: np.ndarray  # (K+1, 4) saturated command [N m]
    pose: np.ndarray  # (K+1, 4) true task-space pose
    residual: np.ndarray | None  # (K+1, 4) filtered TDE residual [N m]
    reference_path: np.ndarray  # (K+1, 4) X_d
    tau_max: float
    error_bound: float
    itae_star: float
    warmup: float
    extra: dict[str, Any] = field(default_factory=dict)


def select(records: Sequence[dict[str, Any]], policies: Sequence[str],
           extra: Sequence[str] = ()) -> list[tuple[str, str]]:
    """(policy, scenario) pairs: every policy on the paper episode (Eq. 44 on the paper's
    path) and on its worst recoverable episode (highest ITAE*), then each ``POLICY:SCENARIO``
    of ``extra`` (policy by name or spec).

    :raises ValueError: an ``extra`` entry that names no record.
    """
    out: list[tuple[str, str]] = []
    ideal = [r for r in records if r["fidelity"] == "ideal" and not r["failed"]]
    for p in policies:
        mine = [r for r in ideal if r["policy"] == p]
        paper = sorted(r["scenario"] for r in mine if r["family"] == "paper"
                       and r["path"] == "paper")
        if paper:
            out.append((p, paper[0]))
        rec = [r for r in mine if r["track"] == "recoverable"]
        if rec:
            worst = max(rec, key=lambda r: (r["itae_star"], r["scenario"]))
            out.append((p, worst["scenario"]))
    for item in extra:
        pol, _, sc = item.rpartition(":")
        hit = [r for r in records if r["scenario"] == sc
               and pol in (r["policy"], r.get("policy_spec"))]
        if not pol or not hit:
            raise ValueError(f"--episode {item!r}: no record of policy {pol!r} on scenario "
                             f"{sc!r} (POLICY:SCENARIO, the policy's name or spec)")
        out.append((hit[0]["policy"], sc))
    return list(dict.fromkeys(out))


@dataclass(frozen=True)
class _Row:
    """A record's stand-in for :func:`baselines.engine.evaluate.chunks` (what it groups by)."""

    id: str
    path: str
    track: str


def evaluation_batch(rec: dict[str, Any], records: Sequence[dict[str, Any]]) -> list[str]:
    """The scenario ids of the episodes the evaluation engine ran ``rec``'s episode with, in
    their order in the vector environment.

    A compiled law's episodes share no arithmetic (the compiled loop's numbers of an episode
    are its own): its batch is its episode.  Any other policy's batch is rebuilt with the
    engine's own chunking (:func:`baselines.engine.evaluate.chunks`) from the policy's
    records of the same fidelity in the order of the records file: the engine returns (and
    :func:`baselines.engine.write_records` writes) a policy's records chunk after chunk,
    each chunk in its batch's order, the chunks of a (path, track) in input order, so
    chunking them again forms the same batches.  Records of one policy and fidelity from
    several ``evaluate`` calls put together give other batches (the page's ITAE* check then
    says so)."""
    from baselines.engine.evaluate import chunks
    from baselines.engine.policies import Policy

    if rec["policy_kind"] == "compiled":
        return [rec["scenario"]]
    mine = [_Row(r["scenario"], r["path"], r["track"]) for r in records
            if r["policy"] == rec["policy"] and r["fidelity"] == rec["fidelity"]]
    pol = Policy(name=rec["policy"], spec=str(rec.get("policy_spec")),
                 kind=rec["policy_kind"], obj=None)
    for part in chunks([pol], mine, task=False):
        ids = [e.id for e in part["episodes"]]
        if rec["scenario"] in ids:
            return ids
    raise ValueError(f"record of {rec['policy']!r} on {rec['scenario']!r} is not among the "
                     "records given")


def resimulate_compiled(recs: Sequence[dict[str, Any]], batch: Sequence[Any]) -> list[Trace]:
    """Registered controllers' records, each on its own suite episode (``batch``: the
    records' episodes, :func:`evaluation_batch`), with the TDE residual logged."""
    by_id = {e.id: e for e in batch}
    return [_compiled(rec, by_id[rec["scenario"]]) for rec in recs]


def _compiled(rec: dict[str, Any], episode: Any) -> Trace:
    from baselines.engine.runner import run_rows
    from controllers.fdi import TDEResidual
    from controllers.registry import make_controller
    from schonflies_env.task import observation as O

    residual = TDEResidual()
    # the scenario's own noise seed, as the engine runs it (the record's seed is the suite
    # generator's)
    res = run_rows([make_controller(rec["policy_spec"])], [episode.scenario], None,
                   trajectory=episode.trajectory, residual=residual,
                   logs=("obs", "torque", "task_error", "residual"))
    obs = res.logs["obs"][:, 0]
    X = np.asarray(res.reference["X"])
    return Trace(t=np.asarray(res.t), joint_error=obs[:, O.THETA] - obs[:, O.THETA_D],
                 torque=res.logs["torque"][:, 0], pose=X + res.logs["task_error"][:, 0],
                 residual=res.logs["residual"][:, 0], reference_path=X,
                 tau_max=float(res.sim.tau_max), error_bound=float(episode_bound()),
                 itae_star=float(res.itae_star[0]), warmup=float(residual.params.warmup))


def episode_bound() -> float:
    from schonflies_env.robot.params import ERROR_BOUND

    return ERROR_BOUND


_RENDERERS: dict[tuple[str, float, float], Any] = {}

def resimulate_engine(recs: Sequence[dict[str, Any]], batch: Sequence[Any]) -> list[Trace]:
    """Records of one other policy (a Python controller, an SB3 model or a residual agent),
    resolved from its spec and re-run together with their batch mates (``batch``: the
    evaluation batch of :func:`evaluation_batch`, in its order) on the engine's vector-env
    path, their signals logged: one run for all of them."""
    from baselines.engine.loop import trace_vector
    from baselines.engine.policies import resolve_policy
    from baselines.suites.benchmark import PATHS
    from schonflies_env.robot.params import SimConfig

    rec = recs[0]
    if any(r["policy"] != rec["policy"] for r in recs):
        raise ValueError("resimulate_engine re-runs the records of one policy at a time")
    pol = resolve_policy(rec["policy_spec"], name=rec["policy"])
    rows = [[e.id for e in batch].index(r["scenario"]) for r in recs]
    out = []
    for i, (again, tr) in zip(rows, trace_vector(pol, batch, PATHS[batch[0].path], rows),
                              strict=True):
        X = np.asarray(episode_reference(batch[i])["X"])
        out.append(Trace(t=tr["t"], joint_error=tr["joint_error"], torque=tr["torque"],
                         pose=X + tr["task_error"], residual=None, reference_path=X,
                         tau_max=float(SimConfig().tau_max),
                         error_bound=float(episode_bound()),
                         itae_star=float(again.itae_star), warmup=0.0))
    return out


def episode_reference(episode: Any) -> dict[str, Any]:
    from schonflies_env.robot.params import RobotParams, SimConfig
    from schonflies_env.task.trajectory import reference_table

    return reference_table(RobotParams(), episode.trajectory, SimConfig().sample_time)


RESIMULATORS: dict[str, Callable[[Sequence[dict[str, Any]], Sequence[Any]], list[Trace]]] = {
    "compiled": resimulate_compiled, "python": resimulate_engine, "sb3": resimulate_engine,
    "residual": resimulate_engine}
"""policy_kind -> re-simulation of records of one policy with the suite episodes of their
evaluation batch (:func:`evaluation_batch`) -> their traces (compiled: the runner with the
residual logged, episode by episode; the other kinds: the engine's vector loop on the whole
batch, :func:`baselines.engine.loop.trace_vector`)."""


def can_resimulate(rec: dict[str, Any]) -> str | None:
    """None if the record can be re-simulated, else why not (shown on its page)."""
    from controllers import registry

    if rec["fidelity"] != "ideal":
        return f"fidelity {rec['fidelity']!r}: only the ideal plant is re-simulated here"
    kind = rec["policy_kind"]
    if kind not in RESIMULATORS:
        return (f"a {kind!r} policy is re-simulated through the evaluation engine's hook "
                "(baselines.report.episodes.RESIMULATORS), not registered yet")
    if kind == "compiled" and rec.get("policy_spec") not in registry.names():
        return f"policy_spec {rec.get('policy_spec')!r} is not a registered controller"
    if kind != "compiled" and str(rec.get("policy_spec", "")).startswith("<"):
        return (f"policy_spec {rec.get('policy_spec')!r} is an object given in Python: "
                "give a registered name, module:Object or a path to re-simulate it")
    return None


def alarms(trace: Trace, thresholds: Sequence[float] | None) -> tuple[np.ndarray, np.ndarray]:
    """(K+1, 4) FDI flags |r_f| > Z from the warm-up on, and each actuator's first alarm
    time (NaN: none); no flags without thresholds."""
    n = len(trace.t)
    if thresholds is None or trace.residual is None:
        return np.zeros((n, 4), bool), np.full(4, np.nan)
    r = np.nan_to_num(np.abs(trace.residual), nan=0.0)
    flags = (r > np.asarray(thresholds, float)) & (trace.t >= trace.warmup)[:, None]
    first = np.array([trace.t[np.argmax(flags[:, a])] if flags[:, a].any() else np.nan
                      for a in range(4)])
    return flags, first


def write_gif(trace: Trace, episode: Any, flags: np.ndarray, first: np.ndarray, path: Path,
              params: ReportParams) -> Path:
    """The animation of the episode (the environment's FrameRenderer), up to a loss; an
    actuator's FDI mark from its first alarm (``first``, exact, not rounded to a frame)."""
    from schonflies_env.envs.render import FrameRenderer
    from schonflies_env.robot.params import RobotParams

    t = trace.t
    finite = np.flatnonzero(np.isfinite(trace.pose).all(axis=1))
    last = int(finite[-1]) if finite.size else 0
    dt = float(t[1] - t[0])
    every = max(1, round(1.0 / (params.gif_fps * dt)))
    ks = list(range(0, last + 1, every)) + ([last] if last % every else [])
    onset = np.full(4, np.inf)
    for f in episode.scenario.faults:
        onset[f.actuator] = min(onset[f.actuator], f.onset)
    # one renderer per path: its figure and static background cost ~0.8 s to make, and it
    # starts a new history when the time goes back (FrameRenderer.frame)
    key = (episode.path, float(t[-1]), trace.error_bound)
    if key not in _RENDERERS:
        _RENDERERS[key] = FrameRenderer(RobotParams(), trace.reference_path, key[1], key[2])
    r = _RENDERERS[key]
    frames = []
    for k in ks:
        since = np.where(first <= t[k], first, np.nan)
        frames.append(r.frame(trace.pose[k], k, float(t[k]), episode.scenario, t[k] >= onset,
                              trace.joint_error[k], flags[k], since))
    return save_gif(frames, path, params)


def save_gif(frames: Sequence[np.ndarray], path: Path, params: ReportParams) -> Path:
    """Frames as a looping GIF: one palette (of the first and the last frame: the scene
    before the faults and with every fault and alarm mark drawn), no dithering, and each
    frame after the first stores only the pixels that changed (the rest transparent over
    the kept previous frame): pillow's own optimisation does the same pixel by pixel in
    Python, 3x slower here.  ``tests/baselines/test_report.py`` decodes a file back to its
    frames exactly."""
    from PIL import Image

    n = int(params.gif_colours)
    ims = [Image.fromarray(np.ascontiguousarray(f, dtype=np.uint8)) for f in frames]
    both = Image.fromarray(np.concatenate([frames[0], frames[-1]]).astype(np.uint8))
    pal = both.quantize(colors=n, method=Image.Quantize.MEDIANCUT)
    idx = [np.asarray(im.quantize(palette=pal, dither=Image.Dither.NONE)) for im in ims]
    palette = (pal.getpalette() or [])[:3 * n]
    palette += [0] * (3 * 256 - len(palette))
    clear = 255  # an index the n-colour palette leaves free: "unchanged" (transparent)
    out = []
    for k, a in enumerate(idx):
        b = a if k == 0 else np.where(a == idx[k - 1], clear, a).astype(np.uint8)
        im = Image.frombytes("P", (b.shape[1], b.shape[0]), b.tobytes())
        im.putpalette(palette)
        out.append(im)
    out[0].save(path, save_all=True, append_images=out[1:], duration=1000.0 / params.gif_fps,
                loop=0, optimize=False, transparency=clear, disposal=1)
    return path


def itae_matches(trace: Trace, rec: dict[str, Any], params: ReportParams) -> bool:
    """Whether the re-simulated ITAE* equals the record's (relative ``itae_rtol``)."""
    a, b = trace.itae_star, rec["itae_star"]
    return math.isclose(a, b, rel_tol=params.itae_rtol, abs_tol=0.0)


__all__ = ["RESIMULATORS", "Trace", "alarms", "can_resimulate", "evaluation_batch",
           "itae_matches", "resimulate_compiled", "resimulate_engine", "select", "write_gif"]
