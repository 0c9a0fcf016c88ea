"""The FDI per plant's table (baselines/benchmark/fdi_plants.py): one rendering of the rows,
written into the docs' generated blocks (idempotently, from a run's fdi_plants.json with
--from), appended to a benchmark run's robustness.md, shown on the report's FDI page."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from baselines.benchmark import fdi_plants, published
from baselines.benchmark import run as bench_run


def _rate(k: int, n: int) -> dict[str, Any]:
    return {"estimate": k / n, "low": max(0.0, k / n - 0.05), "high": min(1.0, k / n + 0.05),
            "k": k, "n": n}


def _row(fa: int, det: int, delay: float | None, auc: float) -> dict[str, Any]:
    return {"false_alarm_runs": _rate(fa, 10), "detection_pairs": _rate(det, 20),
            "detection_delay_median_ms": None if delay is None else
            {"estimate": delay, "low": delay - 1, "high": delay + 1},
            "isolation_exact": _rate(det // 2, 20),
            "auc": {"estimate": auc, "low": auc - 0.01, "high": auc + 0.01},
            "detection_at_matched_fa": _rate(det, 20)}


def synthetic(quick: bool = False) -> dict[str, Any]:
    """A small document of :func:`fdi_plants.measure`'s shape: two levels."""
    rows = {"ideal": {"own": _row(1, 15, 54.8, 0.918), "thresholds_own": [1.0] * 4},
            "worn": {"own": _row(0, 10, None, 0.852), "ideal": _row(10, 19, 10.8, 0.801),
                     "thresholds_own": [2.0] * 4}}
    doc = {"design": "eq42", "quick": quick, "levels": ["ideal", "worn"], "n_clean": 10,
           "n_faulty": 7, "rows": rows,
           "meta": {"date": "2026-12-25T00:00:00+00:00", "command": "fdi_plants.py --x",
                    "git_revision": {"commit": "abcdef1234", "dirty": False},
                    "machine": {"cpu": {"model": "Test CPU"}}, "calibration_margin": 1.37}}
    return {**doc, "table": fdi_plants.table_rows(doc)}


def test_the_table_has_a_row_per_level_and_calibration() -> None:
    md = fdi_plants.markdown_table(synthetic())
    lines = md.splitlines()
    assert lines[0].startswith("| level | calibration | false alarms")
    body = [ln.split(" | ") for ln in lines[2:]]
    assert [(c[0].lstrip("| "), c[1]) for c in body] == [("ideal", "own"), ("worn", "own"),
                                                         ("worn", "ideal")]
    assert "10.0 % [5.0, 15.0] (1/10)" in lines[2] and "54.8 [53.8, 55.8]" in lines[2]
    assert "0.918 [0.908, 0.928]" in lines[2]
    assert "| — |" in lines[3]  # no delay: a dash, not a number
    assert "100.0 % [95.0, 100.0] (10/10)" in lines[4]
    full = fdi_plants.markdown(synthetic())
    assert full.startswith("# FDI per plant") and md in full and "margin 1.37" in full
    assert fdi_plants.markdown(synthetic(), "##").startswith("## FDI per plant")


def test_docs_blocks_are_written_between_markers_and_idempotent(tmp_path: Path) -> None:
    run_dir, docs = tmp_path / "run", tmp_path / "out_docs"
    run_dir.mkdir()
    docs.mkdir()
    (run_dir / "fdi_plants.json").write_text(json.dumps(synthetic()))
    begin = f"<!-- BEGIN {fdi_plants.TAG} ({fdi_plants.SOURCE}) -->"
    end = f"<!-- END {fdi_plants.TAG} -->"
    for name in fdi_plants.DOCS_FILES:
        (docs / name).write_text(f"# {name}\n\nbefore\n\n{begin}\nold table\n{end}\n\nafter\n")
    assert fdi_plants.main(["--from", str(run_dir), "--docs", str(docs)]) == 0
    first = {}
    for name in fdi_plants.DOCS_FILES:
        text = (docs / name).read_text()
        assert "old table" not in text and text.count(begin) == 1 and text.count(end) == 1
        inside = text.split(begin)[1].split(end)[0]
        assert fdi_plants.markdown_table(synthetic()).rstrip() in inside
        assert "commit abcdef1" in inside and "2026-12-25" in inside and "Test CPU" in inside
        assert text.startswith(f"# {name}\n\nbefore\n") and text.endswith("\n\nafter\n")
        first[name] = text
    assert fdi_plants.publish(synthetic(), docs) == []  # idempotent: nothing changes
    assert {n: (docs / n).read_text() for n in fdi_plants.DOCS_FILES} == first


def test_a_quick_run_is_not_published(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="--quick"):
        fdi_plants.publish(synthetic(quick=True), tmp_path)
    with pytest.raises(SystemExit):
        fdi_plants.main(["--quick", "--docs", str(tmp_path)])
    with pytest.raises(SystemExit):  # no fdi_plants.json there
        fdi_plants.main(["--from", str(tmp_path), "--docs", str(tmp_path)])


def test_the_benchmark_appends_the_table_to_robustness_md(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    """run() over two levels with FDI on: fdi_plants.measure on the run's levels and
    --quick (quick: the first and the last level), its json in the folder, its table in
    robustness.md (the measurement itself is stubbed; one level or --no-fdi: not run)."""
    calls: list[tuple[list[str], bool]] = []

    def measure(levels: list[str], quick: bool = False, **_: Any) -> dict[str, Any]:
        calls.append((list(levels), quick))
        return synthetic(quick)

    monkeypatch.setattr(fdi_plants, "measure", measure)
    monkeypatch.setattr(bench_run.fdi_bench, "run", lambda *a, **k: {})
    monkeypatch.setattr(bench_run, "evaluate", lambda *a, **k: [])
    monkeypatch.setattr(bench_run, "write_records", lambda *a, **k: None)
    monkeypatch.setattr(bench_run, "write_report", lambda *a, **k: {"meta": {}})

    def robustness(records: Any, levels: Any, out: Path, n: int) -> dict[str, Any]:
        (out / "robustness.md").write_text("# Robustness track\n\n| r |\n")
        return {}

    monkeypatch.setattr(bench_run, "robustness", robustness)
    out = tmp_path / "two"
    out.mkdir()
    bench_run.run(out, quick=True, names=["ctc"], progress=False, fidelity=["worn", "ideal"])
    assert calls == [(["ideal", "worn"], True)]
    assert json.loads((out / "fdi_plants.json").read_text())["levels"] == ["ideal", "worn"]
    rob = (out / "robustness.md").read_text()
    assert "| r |" in rob and "## FDI per plant" in rob
    assert fdi_plants.markdown_table(synthetic(True)) in rob
    # the published robustness block stays the policies' table: the FDI has its own block
    assert published.FDI_PLANTS in rob
    three = tmp_path / "three"
    three.mkdir()
    bench_run.run(three, quick=True, names=["ctc"], progress=False,
                  fidelity=["ideal", "industrial", "worn"])
    assert calls[-1] == (["ideal", "worn"], True)  # --quick: the first and the last level
    bench_run.run(three, quick=False, names=["ctc"], progress=False,
                  fidelity=["ideal", "industrial", "worn"])
    assert calls[-1] == (["ideal", "industrial", "worn"], False)
    del calls[1:]
    one = tmp_path / "one"
    one.mkdir()
    bench_run.run(one, quick=True, names=["ctc"], progress=False, fidelity=["ideal"])
    bench_run.run(out, quick=True, names=["ctc"], progress=False, fdi=False,
                  fidelity=["ideal", "worn"])
    assert len(calls) == 1 and not (one / "fdi_plants.json").exists()


def test_published_keeps_the_fdi_section_out_of_the_robustness_block(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    meta = {"quick": False, "date": "2026-12-25", "git_revision": {"commit": "abc"}}
    (run_dir / "leaderboard.json").write_text(json.dumps({"meta": meta}))
    (run_dir / "leaderboard.md").write_text("# B\n\n## Recoverable track\n\n| a |\n\n"
                                            "## Effort\n\n| e |\n")
    (run_dir / "robustness.md").write_text("# R\n\n| r |\n\n"
                                           + fdi_plants.markdown(synthetic(), "##"))
    rob = published.blocks(run_dir)["fidelity.md"]["robustness"]
    assert "| r |" in rob and "FDI per plant" not in rob
