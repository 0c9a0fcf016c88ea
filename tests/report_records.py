"""A results folder in the evaluation engine's record contract, made from the current code.

The report's tests read a folder the evaluation engine writes: :func:`write_results` scores
a handful of suite v1 test episodes with :func:`baselines.engine.evaluate` for a few
registered controllers, a user's Python controller and a shipped SB3 residual agent, and
writes them with :func:`baselines.engine.write_records`.  The FDI part is the real
``fdi.json`` of ``python -m baselines.benchmark --quick`` (``tests/data/fdi_quick.json``).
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
AGENT = "ppo_anfitsm_s0"
"""chosen: a shipped residual agent (baselines/rl/trained holds only agents that beat their
base and are admissible); its base's law is among CONTROLLERS, at the gains it pins."""


def pick_episodes(per_kind: int = 1) -> list[Any]:
    """A few test episodes covering every family, fault kind, both tracks and two paths."""
    from baselines.suites.benchmark import load_suite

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


def fdi_of(episodes: Sequence[Any], names: Sequence[str]) -> dict[tuple[str, str], Any]:
    """(policy label, episode id) -> the ``fdi`` field: the TDE residual (Eq. 42) of every
    registered controller's run against the quick benchmark's thresholds (the engine does
    not fill ``fdi`` yet; the report's FDI pages read it)."""
    from baselines.engine.runner import run_suite
    from controllers import registry
    from controllers.fdi import TDEResidual
    from controllers.registry import make_controller

    ctrls = {n: make_controller(n) for n in names}
    out = {}
    for path in dict.fromkeys(e.path for e in episodes):
        eps = [e for e in episodes if e.path == path]
        res = run_suite(ctrls, [e.scenario for e in eps], trajectory=eps[0].trajectory,
                        progress=False, residual=TDEResidual(), logs=("residual",))
        r_log = res.logs["residual"]
        t = np.linspace(0.0, eps[0].trajectory.duration,
                        next(iter(r_log.values())).shape[0])
        for n in res.controllers:
            for j, e in enumerate(eps):
                out[registry.label(n), e.id] = fdi_fields(r_log[n][:, j], t, e)
    return out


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

    from baselines.suites.benchmark import SUITE_FILE, SUITE_VERSION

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
    """A results folder written by the evaluation engine (records.jsonl + meta.json, +
    fdi.json): ``names`` registered controllers, a user's Python controller (``python``: the
    tests' ``support:PD400``) and the shipped ``agents`` (``agent``) on ``episodes``
    (default :func:`pick_episodes`); the registered controllers' records get the TDE
    residual's ``fdi`` (:func:`fdi_of`)."""
    import dataclasses

    from baselines.engine import evaluate, resolve_policy, write_records
    from baselines.engine.provenance import provenance

    episodes = list(episodes) if episodes is not None else pick_episodes()
    specs: list[Any] = list(names)
    if python:
        specs.append(resolve_policy("support:PD400", name="PD (user, Python)"))
    root = Path(__file__).resolve().parents[1] / "baselines/rl/trained"
    specs += [str(root / a) for a in (agents if agent else ())]
    records = evaluate(episodes, specs, progress=False)
    fdis = fdi_of(episodes, names)
    records = [dataclasses.replace(r, fdi=fdis.get((r.policy, r.scenario))) for r in records]
    pols = []
    for s in specs:
        p = s if not isinstance(s, str) else resolve_policy(s)
        pols.append(p.describe())
    meta = make_meta([r.to_dict() for r in records], pols, "tests/report_records.py")
    meta.update({k: v for k, v in provenance().items() if k not in meta})
    write_records(out, records, meta)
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
    (out / "meta.json").write_text(json.dumps({**meta, "policies": policies,
                                               "n_records": len(out_recs)}, indent=1))
    if (src / "fdi.json").is_file():
        shutil.copy(src / "fdi.json", out / "fdi.json")
    return out


__all__ = ["FDI_QUICK", "make_meta", "pick_episodes", "resample_full", "write_results"]
