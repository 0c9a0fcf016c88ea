"""What a results folder says about where its records came from (meta.json)."""

from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata as md
import os
import platform
import subprocess
import sys
from pathlib import Path
from typing import Any

PACKAGES = ("schonflies-ftc", "numpy", "scipy", "numba", "gymnasium", "stable-baselines3",
            "torch", "mujoco")


def git_revision() -> dict[str, Any]:
    """HEAD of the checkout holding this package and whether it has uncommitted changes
    (None for an installed wheel)."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                              text=True, check=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, check=True,
                               timeout=10).stdout
        return {"commit": head, "dirty": bool(dirty.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def packages() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = None
    return out


def cpu() -> dict[str, str]:
    """The CPU model and a digest of what the math libraries dispatch on (its feature flags,
    the C library, the numeric packages): two runs with the same ``fingerprint`` took the
    same code paths, so their floats may be compared exactly (docs/reproducibility.md)."""
    model, flags = platform.processor() or platform.machine(), ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, val = line.partition(":")
            if key.strip() == "model name" and model in ("", platform.machine()):
                model = val.strip()
            elif key.strip() == "flags" and not flags:
                flags = " ".join(sorted(val.split()))
    except OSError:
        pass
    libc = " ".join(platform.libc_ver())
    pk = packages()
    from baselines.engine.portability import PERTURBATION_VARS

    # the math libraries' dispatch overrides count too: a perturbed run is another machine
    env = [f"{v}={os.environ.get(v, '')}" for v in PERTURBATION_VARS]
    text = "|".join([model, flags, libc, platform.machine(), *env,
                     *(f"{k}={pk[k]}" for k in ("numpy", "scipy", "numba"))])
    return {"model": model, "libc": libc,
            "fingerprint": hashlib.sha256(text.encode()).hexdigest()[:16]}


def provenance(executor: str = "local") -> dict[str, Any]:
    """git revision, package versions, machine, date, executor and command line."""
    return {"git_revision": git_revision(), "packages": packages(),
            "machine": {"platform": platform.platform(), "python": platform.python_version(),
                        "cpus": os.cpu_count(), "node": platform.node(), "cpu": cpu()},
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "executor": executor, "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])}


__all__ = ["cpu", "git_revision", "packages", "provenance"]
