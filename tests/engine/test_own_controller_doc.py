"""docs/own-controller.md's code blocks, run as written from a directory outside the
repository against the installed package: each prints the table the document shows (its
words and counts exactly, its figures within the cross-CPU tolerance of one episode's ITAE*,
baselines.engine.portability.TOLERANCE: the document was generated on another machine, and a mean
or a quantile of 12 episodes each within that tolerance is within it)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from baselines.engine.portability import TOLERANCE

DOC = Path(__file__).resolve().parents[2] / "docs" / "own-controller.md"
pytestmark = pytest.mark.stored
"""Reads stored files: also run in the perturbed-math lane (baselines.engine.portability)."""


def _blocks() -> list[tuple[str, str]]:
    """(python block, the expected-output block after it) pairs of the document."""
    text = DOC.read_text()
    code = re.findall(r"```python\n(.*?)```", text, re.S)
    shown = re.findall(r"Expected output[^\n]*\n\n```\n(.*?)```", text, re.S)
    assert len(code) == len(shown) == 2
    return list(zip(code, shown, strict=True))


def _rows(text: str) -> list[str]:
    return [ln.strip() for ln in text.splitlines() if ln.startswith("| ") and "---" not in ln]


NUMBER = re.compile(r"-?\d+(?:\.\d*)?(?:e[-+]?\d+)?")


def _agree(got: str, want: str, rtol: float) -> bool:
    """Two printed rows agree: the same words and integers, and every printed figure (a
    number with a point or an exponent) within ``rtol`` plus half its last printed digit."""
    g, w = NUMBER.split(got), NUMBER.split(want)
    gn, wn = NUMBER.findall(got), NUMBER.findall(want)
    if g != w or len(gn) != len(wn):
        return False
    for a, b in zip(gn, wn, strict=True):
        if "." not in b and "e" not in b:
            if a != b:
                return False
            continue
        mant = b.split("e")[0]
        digits = len(mant.split(".")[1]) if "." in mant else 0
        exp = int(b.split("e")[1]) if "e" in b else 0
        if abs(float(a) - float(b)) > rtol * abs(float(b)) + 0.5 * 10.0 ** (exp - digits):
            return False
    return True


def test_rows_agree_within_a_tolerance_and_no_further() -> None:
    row = "| X | 12 | 0 | 0.00542 [0.00214, 0.0140] | 4.9e-04 | 8 % [1, 35] (1/0/11) |"
    assert _agree(row, row, 0.0)
    assert _agree(row.replace("0.00542", "0.00545"), row, 0.01)
    assert not _agree(row.replace("0.00542", "0.00560"), row, 0.01)
    assert not _agree(row.replace("(1/0/11)", "(2/0/10)"), row, 0.5)  # counts exactly
    assert not _agree(row.replace("| X |", "| Y |"), row, 0.5)
    assert _agree(row.replace("4.9e-04", "4.94e-04"), row, 0.0)  # within the printed digit


def test_document_lengths() -> None:
    (ctrl, _), (agent, _) = _blocks()
    assert len([ln for ln in ctrl.splitlines() if ln.strip()]) <= 25
    assert len([ln for ln in agent.splitlines() if ln.strip()]) <= 10


@pytest.mark.slow
@pytest.mark.parametrize("i", [0, 1])
def test_document_code_runs_as_written(i: int, tmp_path: Path) -> None:
    code, shown = _blocks()[i]
    (tmp_path / "snippet.py").write_text(code)
    out = subprocess.run([sys.executable, "snippet.py"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=1200)
    assert out.returncode == 0, out.stderr[-2000:]
    got, want = _rows(out.stdout), _rows(shown)
    tol = TOLERANCE["episode_itae_star"]
    assert len(got) == len(want) and all(
        _agree(g, w, tol) for g, w in zip(got, want, strict=True)), (out.stdout, tol)


def rewrite_outputs() -> None:
    """Regenerate the document's expected outputs from its code blocks (after a change of
    the shipped gains or laws): ``python tests/engine/test_own_controller_doc.py``."""
    import tempfile

    text = DOC.read_text()
    for code, shown in _blocks():
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "snippet.py").write_text(code)
            out = subprocess.run([sys.executable, "snippet.py"], cwd=d, capture_output=True,
                                 text=True, check=True).stdout
        text = text.replace(shown, out.strip() + "\n", 1)
    DOC.write_text(text)


if __name__ == "__main__":
    rewrite_outputs()
