"""The paper job shows a lost run as "lost at t s", never its partial integral as a number
(baselines/paper.py tables, plots.criteria_bars for Fig. 12)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from baselines import paper, plots


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The paper job on ANFITSM-TDE and PID-CTC (PID-CTC is lost under Eq. 44; CTC, at its
    whole-vector gains, is not)."""
    out = tmp_path_factory.mktemp("paper")
    return out, paper.run(out, names=("anfitsm", "pidctc"), progress=False)


def test_tables_show_lost_at(report) -> None:
    out, summary = report
    lost = {(n, s): r["lost_at"] for n, rs in summary["results"].items()
            for s, r in rs.items() if r["lost_at"] is not None}
    assert ("pidctc", "paper") in lost  # PID-CTC is lost under Eq. 44 (CTC, re-tuned, is not)
    md = (out / "results.md").read_text()
    n_checked = 0
    for section in md.split("\n## ")[1:]:
        title = section.splitlines()[0]
        scen = {"Paper scenario (Eq. 44 at T_f = 1.5 s, uncertainty)": "paper",
                "Same plant without the fault": "paper_nofault",
                "Paper scenario with sensor noise (FDI run)": "paper_noisy",
                "Per joint, paper scenario (ITAE / ITASE / IASE)": "paper"}.get(title)
        if scen is None:
            continue
        for line in section.splitlines():
            cells = [c.strip() for c in line.strip("|").split("|")]
            if cells[0] not in ("PID-CTC", "ANFITSM-TDE"):
                continue
            name = "pidctc" if cells[0] == "PID-CTC" else "anfitsm"
            la = lost.get((name, scen))
            crit_cells = cells[1:5] if title.startswith("Per joint") else cells[1:8]
            for c in crit_cells:
                if la is None:
                    assert "lost" not in c
                else:
                    assert c == f"lost at {la:.3f} s", (title, line)
                    n_checked += 1
    assert n_checked >= 7
    # the JSON keeps the partial integral for whoever needs it, flagged by lost_at
    doc = json.loads((out / "results.json").read_text())
    assert doc["results"]["pidctc"]["paper"]["lost_at"] == lost[("pidctc", "paper")]


def test_fig12_draws_no_bar_for_a_lost_run(tmp_path: Path) -> None:
    vals = {c: {"anfitsm": [0.05, 0.02], "ctc": [0.11, 0.4]} for c in ("ITAE", "IASE")}
    drawn = plots.criteria_bars(tmp_path / "f.png", vals, {"anfitsm": "A", "ctc": "C"},
                                {"anfitsm": [None, None], "ctc": [2.345, None]},
                                ["with fault", "without fault"], "t")
    assert drawn == [("ITAE", "ctc", 0, "lost at 2.35 s"), ("IASE", "ctc", 0, "lost at 2.35 s")]
    assert (tmp_path / "f.png").stat().st_size > 0


def test_lost_cell_format() -> None:
    assert paper.lost_cell(1.9172) == "lost at 1.917 s"
    assert re.fullmatch(r"lost at \d\.\d{3} s", paper._crit(0.11, 1.5))
    assert paper._crit(0.11, None) == "0.11"
