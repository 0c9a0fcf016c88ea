"""``fidelity="ideal"`` is the rigid plant bit for bit: every stepping path reproduces the
full-episode traces of the reference revision (commit 920c800, before the drive train
existed), both built and run on this machine.

The reference is exported from the history into a temporary tree and run in a subprocess
that imports the tree's files (checked) with a numba cache of its own; the code under test
runs the same cases (tests/sim/record_ideal_traces.py) with ``fidelity="ideal"`` in this
process.  Every array's SHA-256 must match.  Digests are never stored: the last bits of a
trace depend on the CPU's math kernels (docs/reproducibility.md)."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from support import export_revision

HERE = Path(__file__).parent
RECORDER = HERE / "record_ideal_traces.py"
_spec = importlib.util.spec_from_file_location("record_ideal_traces", RECORDER)
REC = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(REC)  # type: ignore[union-attr]

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict:
    """The reference revision's digests, recorded on this machine."""
    tmp = tmp_path_factory.mktemp("reference")
    tree = export_revision(REC.REFERENCE, tmp / "tree")
    out = tmp / "reference.json"
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CACHE")}
    env.update(PYTHONPATH=str(tree), NUMBA_CACHE_DIR=str(tmp / "numba-cache"))
    run = subprocess.run([sys.executable, str(RECORDER), "--out", str(out)], cwd=tree,
                         env=env, capture_output=True, text=True, timeout=1800)
    assert run.returncode == 0, run.stderr[-3000:]
    doc = json.loads(out.read_text())
    for pkg, path in doc["modules"].items():  # the reference ran the tree's code
        assert Path(path).is_relative_to(tree.resolve()), f"{pkg} imported from {path}"
    return doc["cases"]


def test_the_recorder_pins_every_parameter_of_every_law_it_builds() -> None:
    for name in REC.GAINS_AT_RECORDING:
        REC.controller(name)  # raises where a parameter is not pinned


@pytest.mark.parametrize("case", list(REC.CASES))
def test_ideal_is_the_reference_plant_bit_for_bit(case: str, reference: dict) -> None:
    assert REC.CASES[case](fidelity="ideal") == reference[case]
