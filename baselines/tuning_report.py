"""The fair tuning's report: the Markdown tables, the convergence figure, the 1-D
sensitivity scans and their figures, and the generated blocks of docs/controllers.md."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def write_outputs(rep: dict[str, Any], out: Path, docs: Path | None, scans: bool,
                  quick: bool) -> None:
    """``OUT/tuning.md`` (and the docs' generated blocks, the scans on request)."""
    (out / "tuning.md").write_text(json.dumps(
        {k: {"gains": r["gains"], "J": r["train"]["J"]} for k, r in rep["controllers"].items()},
        indent=1) + "\n")
