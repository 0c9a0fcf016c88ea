"""Session fixtures of the report's tests: one results folder in the engine's record
contract (tests/report_records.py) and the report built from it."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def results_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Records of 3 registered controllers and one shipped residual agent on 12 suite v1
    test episodes, with the quick benchmark's real fdi.json."""
    pytest.importorskip("stable_baselines3")
    from report_records import write_results

    return write_results(tmp_path_factory.mktemp("results"))


@pytest.fixture(scope="session")
def report_dir(results_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The report of ``results_dir`` (default episode pages plus one asked for)."""
    for mod in ("rliable", "plotly", "jinja2", "PIL"):
        pytest.importorskip(mod)
    from baselines.report import build_report

    out = tmp_path_factory.mktemp("report") / "report"
    build_report(results_dir, out, extra_episodes=["ctc:v1-test-0002"], progress=False)
    return out
