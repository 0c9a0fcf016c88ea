"""A results folder in the evaluation engine's record contract, made from the current code.

Until ``baselines.engine`` (issue 20) writes ``records.jsonl`` / ``meta.json`` itself, the
report's tests need a folder in that schema: :func:`write_results` runs a handful of suite v1
test episodes through :func:`baselines.runner.run_suite` (the benchmark's own path) for a few
registered controllers, optionally one shipped SB3 residual agent through
:func:`baselines.rl.leaderboard.run_batch`, and writes one record per (policy, episode) with
the contract's field names.  The FDI part is the real ``fdi.json`` of
``python -m baselines.benchmark --quick`` (kept in ``tests/data/fdi_quick.json``).

Swap this for the engine's output once it lands: the report reads only the folder.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
from collections.abc import Sequence
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

FDI_QUICK = Path(__file__).with_name("data") / "fdi_quick.json"
"""The real fdi.json of ``python -m baselines.benchmark --quick`` (suite v1)."""
CONTROLLERS = ("anfitsm", "ctc", "smc")
"""chosen: the baseline, a controller that loses runs and one that does not."""
AGENT = "ppo_ctc_s0"
"""chosen: a shipped residual agent on CTC (its base is among CONTROLLERS)."""


def pick_episodes(per_kind: int = 1) -> list[Any]:
    """A few test episodes covering every family, fault kind, both tracks and two paths."""
    from baselines.benchmark.suite import load_suite

    test = load_suite(check=False).select(split="test")
    out, seen = [], {}
    for e in test:
        key = (e.track, e.family, e.kind if e.family == "single" else "")
        if e.path not in ("paper", "high-psi") or seen.get(key, 0) >= per_kind:
            continue
        if e.track == "unrecoverable" and e.kind not in ("stuck", "bias"):
            continue
        seen[key] = seen.get(key, 0) + 1
        out.append(e)
    # one more on the other path for a path filter with two values
    out += [e for e in test if e.path == "high-psi" and e.family == "single"
            and e.track == "recoverable" and e not in out][:1]
    return out


def _actuators(e: Any) -> list[int]:
    return sorted({f.actuator + 1 for f in e.scenario.faults})


def _base(e: Any, policy: str, spec: str, kind: str, seed: int) -> dict[str, Any]:
    return {"policy": policy, "policy_spec": spec, "policy_kind": kind, "scenario": e.id,
            "split": e.split, "track": e.track, "family": e.family, "kind": e.kind,
            "level": e.level, "path": e.path, "actuators": _actuators(e), "fidelity": "ideal",
            "itae_task": None, "itase_task": None, "iase_task": None, "failed": False,
            "failure": None, "fdi": None, "seed": seed}


def _finite(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def fdi_fields(residual: np.ndarray, t: np.ndarray, e: Any) -> dict[str, Any]:
    """The record's ``fdi``: the TDE residual (K+1, 4) of one run against the quick
    benchmark's operating-point thresholds from the warm-up on (first alarm, the actuators
    with any alarm, an alarm at or after the first fault's onset)."""
    from controllers.params import FDIParams

    z = np.asarray(json.loads(FDI_QUICK.read_text())["operating_point"]["thresholds"])
    flags = (np.nan_to_num(np.abs(residual)) > z) & (t >= FDIParams().warmup)[:, None]
    hit = np.flatnonzero(flags.any(axis=1))
    onset = min((f.onset for f in e.scenario.faults), default=math.inf)
    return {"alarm_time": float(t[hit[0]]) if hit.size else None,
            "isolated": [int(a) + 1 for a in np.flatnonzero(flags.any(axis=0))],
            "detected": bool(hit.size and t[hit[-1]] >= onset)}


def controller_records(episodes: Sequence[Any], names: Sequence[str]) -> list[dict[str, Any]]:
    """Records of registered controllers, one :func:`run_suite` per path, with the TDE
    residual's FDI (Eq. 42) on every run."""
    from baselines.runner import run_suite
    from baselines.tuning import chatter_budget
    from controllers import registry
    from controllers.fdi import TDEResidual
    from controllers.params import TuningParams
    from controllers.registry import make_controller

    ctrls = {n: make_controller(n) for n in names}
    out = []
    for path in dict.fromkeys(e.path for e in episodes):
        eps = [e for e in episodes if e.path == path]
        seeds = [0 if e.scenario.seed is None else int(e.scenario.seed) for e in eps]
        res = run_suite(ctrls, [e.scenario for e in eps], trajectory=eps[0].trajectory,
                        seeds=seeds, progress=False, residual=TDEResidual(), logs=("residual",))
        dur = eps[0].trajectory.duration
        r_log = res.logs["residual"]
        t = np.linspace(0.0, dur, next(iter(r_log.values())).shape[0])
        for i, n in enumerate(res.controllers):
            for j, e in enumerate(eps):
                lt = float(res.loss_time[i, j])
                rec = _base(e, registry.label(n), n, "compiled", seeds[j])
                rec.update(itae_star=float(res.itae_star[i, j]), itae=float(res.itae[i, j]),
                           itase=float(res.itase[i, j]), iase=float(res.iase[i, j]),
                           lost=not math.isnan(lt), lost_at=_finite(lt),
                           chatter=float(res.mean_dtau[i, j]),
                           chatter_budget=_finite(chatter_budget(e.scenario, TuningParams())),
                           saturation_share=float(res.time_at_limit[i, j]) / dur,
                           wall_time=res.wall_time / res.itae.size,
                           fdi=fdi_fields(r_log[n][:, j], t, e))
                out.append(rec)
    return out


def python_records(episodes: Sequence[Any], policy: Any, name: str,
                   spec: str) -> list[dict[str, Any]]:
    """Records of a user's own Python controller (SB3's predict contract, stateless), through
    the native vector environment as :func:`baselines.rl.leaderboard.run_batch` runs it."""
    from baselines.rl.leaderboard import run_batch

    out = []
    for path in dict.fromkeys(e.path for e in episodes):
        eps = [e for e in episodes if e.path == path]
        for e, r in zip(eps, run_batch(policy, "none", {}, eps), strict=True):
            rec = _base(e, name, spec, "python", int(e.seed))
            rec.update(itae_star=r["itae_charged"], itae=r["ITAE"], itase=r["ITASE"],
                       iase=r["IASE"], lost=r["lost"],
                       lost_at=r["t_end"] if r["lost"] else None, chatter=None,
                       chatter_budget=None, saturation_share=None, wall_time=None)
            out.append(rec)
    return out


def agent_records(episodes: Sequence[Any], run_dir: Path) -> tuple[str, list[dict[str, Any]]]:
    """Records of one trained residual agent (``train.py`` run directory)."""
    from baselines.rl.agents import ALGOS
    from baselines.rl.leaderboard import run_batch

    meta = json.loads((run_dir / "run.json").read_text())
    kw = {k: v for k, v in (meta["config"].get("env_kwargs") or {}).items()
          if k not in ("scenario", "trajectory")}
    model = ALGOS[meta["algo"]].load(run_dir / "model.zip", device="cpu")
    name = f"{meta['algo'].upper()} residual on {meta['base']} (seed {meta['seed']})"
    out = []
    for path in dict.fromkeys(e.path for e in episodes):
        eps = [e for e in episodes if e.path == path]
        for e, r in zip(eps, run_batch(model, meta["base"], kw, eps), strict=True):
            rec = _base(e, name, str(run_dir), "residual", int(e.seed))
            rec.update(itae_star=r["itae_charged"], itae=r["ITAE"], itase=r["ITASE"],
                       iase=r["IASE"], lost=r["lost"],
                       lost_at=r["t_end"] if r["lost"] else None, chatter=None,
                       chatter_budget=None, saturation_share=None, wall_time=None)
            out.append(rec)
    return name, out


def _git_revision(root: Path) -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def make_meta(records: list[dict[str, Any]], policies: list[dict[str, Any]],
              command: str) -> dict[str, Any]:
    """meta.json of the contract for these records."""
    from importlib.metadata import PackageNotFoundError, version

    from baselines.benchmark.suite import SUITE_FILE, SUITE_VERSION

    packages = {}
    for p in ("numpy", "scipy", "numba", "gymnasium", "stable-baselines3", "torch"):
        try:
            packages[p] = version(p)
        except PackageNotFoundError:
            pass
    root = Path(__file__).resolve().parents[1]
    return {"schema": 1, "suite_version": SUITE_VERSION,
            "suite_sha256": hashlib.sha256(SUITE_FILE.read_bytes()).hexdigest(),
            "git_revision": _git_revision(root), "packages": packages,
            "machine": {"node": platform.node(), "platform": platform.platform(),
                        "python": platform.python_version(), "cpus": os.cpu_count()},
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "executor": "local", "baseline": "ANFITSM-TDE", "policies": policies,
            "fidelity": sorted({r["fidelity"] for r in records}), "command": command}


def write_results(out: Path, names: Sequence[str] = CONTROLLERS, agent: bool = True,
                  fdi: bool = True, episodes: Sequence[Any] | None = None,
                  python: bool = True, agents: Sequence[str] = (AGENT,)) -> Path:
    """A results folder: records.jsonl + meta.json (+ fdi.json) in the contract's schema
    (``episodes``: suite episodes, default :func:`pick_episodes`; ``python``: add a user's
    Python controller, the tests' PD; ``agent``: add the shipped ``agents``)."""
    from support import PD

    from controllers import registry

    episodes = list(episodes) if episodes is not None else pick_episodes()
    records = controller_records(episodes, names)
    policies = [{"name": registry.label(n), "spec": n, "kind": "compiled"} for n in names]
    if python:
        name, spec = "PD (user, Python)", "support:PD"
        records += python_records(episodes, PD(kp=400.0, kd=20.0), name, spec)
        policies.append({"name": name, "spec": spec, "kind": "python"})
    for a in agents if agent else ():
        run_dir = Path(__file__).resolve().parents[1] / "baselines/rl/trained" / a
        name, recs = agent_records(episodes, run_dir)
        records += recs
        policies.append({"name": name, "spec": str(run_dir), "kind": "residual",
                         "run_dir": str(run_dir)})
    out.mkdir(parents=True, exist_ok=True)
    with (out / "records.jsonl").open("w") as fh:
        for r in records:
            fh.write(json.dumps(r) + "\n")
    meta = make_meta(records, policies, "tests/report_records.py")
    (out / "meta.json").write_text(json.dumps(meta, indent=1))
    if fdi:
        shutil.copy(FDI_QUICK, out / "fdi.json")
    return out


def resample_full(src: Path, out: Path, n_episodes: int = 927, n_policies: int = 9,
                  seed: int = 0) -> Path:
    """Full-suite-sized records synthesised from a real folder (for the speed benchmark).

    Every real record is kept as it is; further episodes are copies of a random real
    episode (all its policies' records together, so the pairs stay real) under a new id,
    their ITAE* scaled by one factor exp(-|N(0, 0.1)|) <= 1 per copy, so a policy's worst
    episode stays a real one (the default episode pages re-simulate real suite episodes).
    Policies beyond the real ones are renamed clones of them (same spec, same records).
    """
    recs = [json.loads(line) for line in (src / "records.jsonl").read_text().splitlines()]
    meta = json.loads((src / "meta.json").read_text())
    by_scenario: dict[str, list[dict[str, Any]]] = {}
    for r in recs:
        by_scenario.setdefault(r["scenario"], []).append(r)
    ids = sorted(by_scenario)
    rng = np.random.default_rng(seed)
    real = list(meta["policies"])
    clones = [(real[k % len(real)]["name"], f"{real[k % len(real)]['name']} (clone {k})")
              for k in range(len(real), n_policies)]
    out_recs = list(recs)
    for i in range(max(0, n_episodes - len(ids))):
        src_id = ids[rng.integers(len(ids))]
        factor = float(np.exp(-abs(rng.normal(0.0, 0.1))))
        for r in by_scenario[src_id]:
            out_recs.append({**r, "scenario": f"{src_id}-copy{i:04d}",
                             "itae_star": r["itae_star"] * factor})
    for a, b in clones:
        out_recs += [{**r, "policy": b} for r in out_recs if r["policy"] == a]
    # a clone is a policy of its own, not a second copy of a training run
    policies = real + [{k: v for k, v in next(p for p in real if p["name"] == a).items()
                        if k != "run_dir"} | {"name": b} for a, b in clones]
    out.mkdir(parents=True, exist_ok=True)
    with (out / "records.jsonl").open("w") as fh:
        for r in out_recs:
            fh.write(json.dumps(r) + "\n")
    (out / "meta.json").write_text(json.dumps({**meta, "policies": policies}, indent=1))
    if (src / "fdi.json").is_file():
        shutil.copy(src / "fdi.json", out / "fdi.json")
    return out


__all__ = ["FDI_QUICK", "make_meta", "pick_episodes", "resample_full", "write_results"]
