"""The perturbed-math lane is not hollow: ``baselines.engine.portability.perturbed_env`` moves the
last bits of a full-episode trace on this machine (run in both lanes: here against a
perturbed subprocess, under the perturbation against an unperturbed one)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.engine.portability import is_perturbed, perturbed_env, without_perturbation

RECORDER = Path(__file__).parent / "sim" / "record_ideal_traces.py"


def _digests(env: dict[str, str], out: Path) -> dict:
    run = subprocess.run([sys.executable, str(RECORDER), "--out", str(out), "--case",
                          "env_paper_anfitsm", "--fidelity", "ideal"], env=env,
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(out.read_text())["cases"]["env_paper_anfitsm"]


@pytest.mark.stored
def test_the_perturbation_moves_a_trace(tmp_path: Path) -> None:
    here = dict(os.environ)
    other = without_perturbation(here) if is_perturbed() else {**here, **perturbed_env()}
    a, b = _digests(here, tmp_path / "a.json"), _digests(other, tmp_path / "b.json")
    assert a["steps"] == b["steps"]
    assert a["info"] != b["info"], (
        f"the perturbation {perturbed_env()} changed no bit of the paper episode "
        f"(ITAE {a['itae']}): the perturbed lane would test nothing on this machine")
