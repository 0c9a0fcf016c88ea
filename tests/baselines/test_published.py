"""The published numbers come from the code: a benchmark run's tables land in the docs'
generated blocks, and the shipped code and gains reproduce the published leaderboard rows
(the quick subset here against its committed reference; the full one with ``-m full``)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from baselines.benchmark import published
from baselines.benchmark.run import run
from baselines.engine.portability import TOLERANCE
from baselines.engine.provenance import cpu

ROOT = Path(__file__).resolve().parents[2]
QUICK_REFERENCE = Path(__file__).parent / "data" / "leaderboard_quick.json"
FULL_REFERENCE = ROOT / "docs" / published.REFERENCE


def _same(got: dict, want: dict, exact: bool) -> list[str]:
    """The differences of two reference rows tables (exact, or within the portable
    tolerance of one episode's ITAE*: a median is one or two episodes' values)."""
    bad = []
    if set(got) != set(want):
        return [f"policies {sorted(got)} != {sorted(want)}"]
    for pol, w in want.items():
        g = got[pol]
        for k in ("episodes", "lost", "admissible"):
            if g[k] != w[k]:
                bad.append(f"{pol} {k}: {g[k]} != {w[k]}")
        for k in ("median", "mean"):
            a, b = g[k]["estimate"], w[k]["estimate"]
            ok = a == b if exact else math.isclose(a, b, rel_tol=TOLERANCE["episode_itae_star"])
            if not ok:
                bad.append(f"{pol} {k}: {a!r} != {b!r}")
    return bad


def _check(out: Path, ref_path: Path) -> None:
    ref = json.loads(ref_path.read_text())
    got = published.reference(out)
    exact = ref["fingerprint"] == cpu()["fingerprint"]
    bad = _same(got["rows"], ref["rows"], exact)
    assert not bad, (f"the shipped code and gains do not reproduce {ref_path.name} "
                     f"({'same CPU: exactly' if exact else 'another CPU: within tolerance'}; "
                     f"regenerate with the command in baselines/benchmark/published.py "
                     f"if the change is meant): {bad}")


@pytest.mark.slow
@pytest.mark.stored
def test_the_quick_leaderboard_reproduces_its_committed_reference(tmp_path: Path) -> None:
    run(tmp_path, quick=True, progress=False, fdi=False)
    _check(tmp_path, QUICK_REFERENCE)


@pytest.mark.full
@pytest.mark.stored
def test_the_full_leaderboard_reproduces_the_published_one(tmp_path: Path) -> None:
    """The docs' published leaderboard (docs/data/leaderboard.json, written with its
    tables by ``python -m baselines.benchmark --docs docs``): minutes of CPU, run with
    ``pytest -m full``."""
    run(tmp_path, quick=False, progress=False, fdi=False, fidelity=["ideal"])
    _check(tmp_path, FULL_REFERENCE)


def _fake_run(folder: Path, quick: bool = False) -> Path:
    folder.mkdir()
    meta = {"quick": quick, "date": "2026-12-25T00:00:00+00:00", "suite_version": "v1",
            "split": "test", "episodes": 3, "git_revision": {"commit": "abcdef1234"},
            "machine": {"cpu": {"model": "Test CPU", "fingerprint": "f"}}}
    rows = [{"policy": "A", "episodes": 3, "lost": 0, "admissible": True,
             "median": {"estimate": 0.1}, "mean": {"estimate": 0.2}}]
    (folder / "leaderboard.json").write_text(json.dumps({"meta": meta,
                                                         "recoverable": {"rows": rows}}))
    (folder / "leaderboard.md").write_text(
        "# Benchmark\n\nintro\n\n## Recoverable track (the main score)\n\n| A | 0.1 |\n\n"
        "## Per fault kind\n\nx\n\n## Effort on the recoverable track\n\n| e |\n")
    (folder / "robustness.md").write_text("# Robustness\n\n| r |\n")
    (folder / "fdi.md").write_text("# FDI\n\n## Operating point\n\n| f |\n\n"
                                   "## Detection delay at the operating point\n\n| d |\n")
    return folder


@pytest.mark.stored  # names the docs' reference file (the marker check reads names)
def test_a_runs_tables_replace_the_docs_blocks_and_nothing_else(tmp_path: Path) -> None:
    run_dir = _fake_run(tmp_path / "run")
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "benchmark.md").write_text(
        "# B\n\nprose\n\n<!-- BEGIN leaderboard (baselines.benchmark) -->\nold\n"
        "<!-- END leaderboard -->\n\nmore prose\n")
    (docs / "fidelity.md").write_text("# F\n")
    published.publish(run_dir, docs)
    text = (docs / "benchmark.md").read_text()
    assert "old" not in text and "| A | 0.1 |" in text and "more prose" in text
    assert "Per fault kind" not in text and "| e |" in text and "| f |" in text
    assert "commit abcdef1" in text and "Test CPU" in text
    assert "| r |" in (docs / "fidelity.md").read_text()
    ref = json.loads((docs / published.REFERENCE).read_text())
    assert ref["rows"]["A"]["median"]["estimate"] == 0.1 and ref["fingerprint"] == "f"
    again = (docs / "benchmark.md").read_text()
    published.publish(run_dir, docs)  # idempotent
    assert (docs / "benchmark.md").read_text() == again


def test_a_quick_run_or_a_folder_without_a_run_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="--quick"):
        published.blocks(_fake_run(tmp_path / "q", quick=True))
    with pytest.raises(ValueError, match="leaderboard.json"):
        published.blocks(tmp_path)
    with pytest.raises(SystemExit):
        published.main([str(tmp_path), "--docs", str(tmp_path)])


def test_a_reference_row_differs_by_name() -> None:
    row = {"episodes": 3, "lost": 0, "admissible": True, "median": {"estimate": 0.1},
           "mean": {"estimate": 0.2}}
    moved = {**row, "median": {"estimate": 0.1 * (1 + 2 * TOLERANCE["episode_itae_star"])}}
    assert _same({"A": row}, {"A": row}, exact=True) == []
    assert _same({"A": {**row, "median": {"estimate": 0.1000001}}}, {"A": row}, True)
    assert _same({"A": {**row, "median": {"estimate": 0.1000001}}}, {"A": row}, False) == []
    assert "A median" in _same({"A": moved}, {"A": row}, False)[0]
    assert "lost" in _same({"A": {**row, "lost": 1}}, {"A": row}, False)[0]
