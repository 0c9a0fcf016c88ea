"""Every ``--quick`` command of README.md and docs/*.md runs as written, to its end (not only
its ``--help``: tests/test_cli.py checks every documented command's flags), each in a
temporary directory so that nothing is written into the checkout."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_cli import DOCS

ROOT = Path(__file__).resolve().parents[1]

RUNS: dict[str, list[str]] = {
    # tool as documented -> its arguments here ("{out}": the temporary directory)
    "-m baselines.benchmark": ["--quick", "--out", "{out}", "--no-progress"],
    "-m baselines.fidelity_track": ["--quick", "--path", "paper", "--out", "{out}",
                                    "--no-progress"],
    "-m baselines.rl.datasets": ["--laws", "ctc", "--quick"],
}
"""The documented quick commands, with the output directory (and, for the robustness track,
one path of the three: the same code per path, a third of the time)."""
ELSEWHERE = {
    "benchmarks/bench_scale.py": "starts a local Ray and a process pool; the same executors "
                                 "run on a real pool and Ray in tests/baselines/test_executors.py"
                                 " and on a two-node cluster in .ci/scale_out.sh",
}
"""Documented quick commands run by another test, and where."""
TIMEOUT_S = 170
"""chosen: one command's limit on the 2-core reference machine (all of them: ~3 min warm)."""


QUICK = re.compile(r"(?:^|(?<=[\s($;&|`]))python3? (-m baselines[\w.]*|benchmarks/[\w./-]+)"
                   r"([^`\n]*)")
"""A documented command (group 1: the tool) and the rest of its code (group 2)."""


def quick_tools() -> list[str]:
    """The tools that a document shows with ``--quick`` on the command's line (in a code
    span, a fenced or an indented block alike)."""
    found = set()
    for doc in DOCS:
        for line in doc.read_text(encoding="utf-8").splitlines():
            found |= {m.group(1) for m in QUICK.finditer(line) if "--quick" in m.group(2)}
    return sorted(found)


def test_every_documented_quick_command_is_run_here_or_elsewhere() -> None:
    missing = [t for t in quick_tools() if t not in RUNS and t not in ELSEWHERE]
    assert not missing, f"give these documented --quick commands a run in RUNS: {missing}"
    stale = [t for t in (*RUNS, *ELSEWHERE) if t not in quick_tools()]
    assert not stale, f"no document shows these with --quick any more: {stale}"


@pytest.mark.slow
@pytest.mark.parametrize("tool", sorted(RUNS))
def test_documented_quick_command_runs_to_its_end(tool: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    args = [a.replace("{out}", str(out)) for a in RUNS[tool]]
    cmd = [sys.executable, *tool.split(), *args]
    env = {**os.environ, "MINARI_DATASETS_PATH": str(tmp_path / "minari"),
           "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH"))
                                         if p)}
    if tool == "-m baselines.rl.datasets":
        pytest.importorskip("minari")
    p = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=TIMEOUT_S)
    assert p.returncode == 0, f"{' '.join(cmd)} exited {p.returncode}:\n{p.stderr[-2000:]}"
    written = [f for f in tmp_path.rglob("*") if f.is_file()]
    assert written, f"{tool} wrote nothing under {tmp_path}"
