"""docs/own-controller.md's code blocks, run as written from a directory outside the
repository against the installed package: each prints the table the document shows."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "own-controller.md"


def _blocks() -> list[tuple[str, str]]:
    """(python block, the expected-output block after it) pairs of the document."""
    text = DOC.read_text()
    code = re.findall(r"```python\n(.*?)```", text, re.S)
    shown = re.findall(r"Expected output[^\n]*\n\n```\n(.*?)```", text, re.S)
    assert len(code) == len(shown) == 2
    return list(zip(code, shown, strict=True))


def _rows(text: str) -> list[str]:
    return [ln.strip() for ln in text.splitlines() if ln.startswith("| ") and "---" not in ln]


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
    assert _rows(out.stdout) == _rows(shown), out.stdout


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
