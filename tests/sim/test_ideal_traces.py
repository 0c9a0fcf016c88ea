"""``fidelity="ideal"`` is the rigid plant bit for bit: every stepping path reproduces the
full-episode traces recorded at commit 920c800, before the drive train existed
(tests/sim/record_ideal_traces.py wrote tests/sim/data/ideal_traces.json; its cases are
re-run here with the ideal level given explicitly, and every array's SHA-256 must match)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

HERE = Path(__file__).parent
RECORDED = json.loads((HERE / "data" / "ideal_traces.json").read_text())
_spec = importlib.util.spec_from_file_location("record_ideal_traces",
                                               HERE / "record_ideal_traces.py")
REC = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(REC)  # type: ignore[union-attr]

pytestmark = pytest.mark.slow


def test_single_env_paper_anfitsm():
    assert REC.env_case("SchonfliesFTC-v0", "anfitsm", None, fidelity="ideal") == \
        RECORDED["env_paper_anfitsm"]


def test_single_env_noisy_smc():
    assert REC.env_case("SchonfliesFTC-Noisy-v0", "smc", 3, fidelity="ideal") == \
        RECORDED["env_noisy_smc"]


def test_threaded_batch_ctc():
    assert REC.batch_case(fidelity="ideal") == RECORDED["batch_threaded_ctc"]


def test_suite_runner_closed_loop():
    assert REC.rows_case(fidelity="ideal") == RECORDED["run_rows"]


def test_plant_step():
    assert REC.plant_case(fidelity="ideal") == RECORDED["plant_step"]
