"""What a results folder says about where its records came from (meta.json)."""

from __future__ import annotations

import datetime as _dt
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


def provenance(executor: str = "local") -> dict[str, Any]:
    """git revision, package versions, machine, date, executor and command line."""
    return {"git_revision": git_revision(), "packages": packages(),
            "machine": {"platform": platform.platform(), "python": platform.python_version(),
                        "cpus": os.cpu_count(), "node": platform.node()},
            "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "executor": executor, "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])}


__all__ = ["git_revision", "packages", "provenance"]
