"""Thresholds files and trace files of the FDI: every bad input a clear error naming it."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from controllers.fdi_designs import ResidualRun
from controllers.fdi_designs import design as get_design
from controllers.fdi_thresholds import (
    Detector,
    ThresholdsError,
    calibrate,
    check_match,
    read_thresholds,
    write_thresholds,
)
from controllers.fdi_traces import (
    SUFFIX,
    Trace,
    TraceError,
    read_trace,
    trace_files,
    write_trace,
)
from controllers.params import FDIDesignParams, FDIParams

L = 2e-4
ALPHA = 1.0 - math.exp(-L / FDIParams().filter_time)


def _runs(n: int) -> list[ResidualRun]:
    rng = np.random.default_rng(0)
    t = np.arange(2001) * L
    return [ResidualRun(t, 0.5 * rng.standard_normal((t.size, 4)),
                        rng.standard_normal((t.size, 4)), ALPHA) for _ in range(n)]


def _doc(n: int = 19, design: str = "eq42", **kw: object) -> dict:
    args = dict(plant="ideal", controller="anfitsm", gains="abc", source="suite",
                command="test", sample_time=L, suite_version="v1", suite_sha256="s1",
                split="train")
    args.update(kw)
    return calibrate(design, _runs(n), [{"id": f"e{i}", "sha256": "x"} for i in range(n)],
                     **args)


def test_too_few_fault_free_episodes_is_an_error() -> None:
    with pytest.raises(ThresholdsError, match="too few fault-free episodes.*18 < 19"):
        _doc(18)


def test_write_read_round_trip_and_detector(tmp_path: Path) -> None:
    doc = _doc(design="friction")
    path = write_thresholds(tmp_path / "t.json", doc)
    back = read_thresholds(path)
    assert back == json.loads(json.dumps(doc))
    det = Detector.from_file(path, plant="ideal", controller="anfitsm")
    run = _runs(1)[0]
    assert det.alarms(run).shape == (run.t.size, 4)
    assert not det.alarms(run).any()  # below the margin x the fault-free peak


@pytest.mark.parametrize(("field", "value", "expected"), [
    ("plant", "worn", "made for plant = 'ideal', but it is used with plant = 'worn'"),
    ("suite_version", "v2", "suite_version = 'v1'"),
    ("suite_sha256", "other", "suite_sha256 = 's1'"),
    ("controller", "smc", "controller = 'anfitsm'"),
    ("gains_sha256", "def", "gains_sha256 = 'abc'"),
    ("design", "cusum", "design = 'eq42'"),
])
def test_a_file_made_for_something_else_is_refused(field: str, value: str,
                                                   expected: str) -> None:
    with pytest.raises(ThresholdsError, match=expected.replace("(", r"\(")):
        check_match(_doc(), "t.json", **{field: value})


def test_other_fdi_or_design_parameters_are_refused() -> None:
    with pytest.raises(ThresholdsError, match="fdi_params"):
        check_match(_doc(), fdi_params=FDIParams(margin=2.0))
    doc = _doc(design="friction")
    with pytest.raises(ThresholdsError, match="design_params"):
        check_match(doc, design_params=FDIDesignParams(friction_width=0.05))
    # a parameter the design does not use is no mismatch
    check_match(doc, design_params=FDIDesignParams(cusum_drift=1.0))


@pytest.mark.parametrize("design", ["eq42", "friction", "cusum"])
def test_thresholds_are_the_calibration_margin_times_the_peak(design: str) -> None:
    """Z = max(FDIDesignParams.calibration_margin x peak, floor), whatever FDIParams.margin
    (the paper detector's, not a thresholds file's); the file records the margin."""
    dp = FDIDesignParams(calibration_margin=1.23)
    doc = _doc(design=design, design_params=dp, params=FDIParams(margin=3.0))
    floor = get_design(design).floor(FDIParams(), dp)
    np.testing.assert_allclose(doc["values"]["thresholds"],
                               np.maximum(1.23 * np.asarray(doc["values"]["peak"]), floor))
    assert doc["design_params"]["calibration_margin"] == 1.23
    assert "calibration_margin" in doc["rule"]
    assert Detector(doc, FDIParams(margin=3.0), dp).margin == 1.23


@pytest.mark.parametrize("design", ["eq42", "friction", "cusum"])
def test_a_file_of_another_calibration_margin_is_refused(design: str) -> None:
    """Every design reads the margin, so it is compared whatever the design's ``uses``; a
    file without it (made before the field) is refused too."""
    doc = _doc(design=design)
    m = FDIDesignParams().calibration_margin
    with pytest.raises(ThresholdsError, match="design_params.*calibration_margin"):
        check_match(doc, design_params=FDIDesignParams(calibration_margin=m + 0.5))
    with pytest.raises(ThresholdsError, match="calibration_margin"):
        Detector(doc, design_params=FDIDesignParams(calibration_margin=m + 0.5))
    old = json.loads(json.dumps(doc))
    del old["design_params"]["calibration_margin"]
    with pytest.raises(ThresholdsError, match="calibration_margin"):
        Detector(old)
    assert Detector(doc).margin == m


def test_a_users_traces_are_of_no_suite() -> None:
    check_match(_doc(source="traces", suite_version=None, suite_sha256=None),
                suite_version="v1", suite_sha256="s1")


@pytest.mark.parametrize(("edit", "expected"), [
    (lambda d: d.pop("plant"), r"missing field\(s\) \['plant'\]"),
    (lambda d: d.update(schema=2), "schema 2"),
    (lambda d: d["values"].update(thresholds=[1.0, float("nan"), 1.0, 1.0]),
     "values.thresholds must be 4 finite"),
    (lambda d: d.update(design="nope"), "unknown FDI design 'nope'"),
    (lambda d: d.update(episodes=[]), "episodes must list"),
])
def test_malformed_thresholds_files_are_refused(tmp_path: Path, edit, expected: str) -> None:
    doc = _doc()
    edit(doc)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(doc))
    with pytest.raises((ThresholdsError, ValueError), match=expected):
        read_thresholds(p)


def test_missing_thresholds_file(tmp_path: Path) -> None:
    with pytest.raises(ThresholdsError, match="does not exist"):
        read_thresholds(tmp_path / "none.json")


def _trace(k1: int = 50, **meta: object) -> Trace:
    rng = np.random.default_rng(1)
    m = {"episode": "run-1", "faults": [], "plant": "cell-3", "controller": "anfitsm",
         "gains_sha256": None, "suite_version": None, "source": "user"} | meta
    return Trace(L, rng.standard_normal((k1, 4)), rng.standard_normal((k1, 4)),
                 rng.standard_normal((k1, 4)), m)


def test_trace_round_trip(tmp_path: Path) -> None:
    tr = _trace()
    p = write_trace(tmp_path / f"a{SUFFIX}", tr)
    back = read_trace(p)
    np.testing.assert_array_equal(back.theta, tr.theta)
    np.testing.assert_array_equal(back.tau, tr.tau)
    assert back.meta == tr.meta and back.sample_time == L and back.fault_free
    assert trace_files(tmp_path) == [p]


@pytest.mark.parametrize(("arrays", "expected"), [
    ({"theta": np.zeros((5, 4))}, r"lacks the array\(s\)"),
    ({"schema": np.int64(9)}, "trace schema 9"),
    ({"theta_dot": np.zeros((49, 4))}, r"theta_dot is \(49, 4\)"),
    ({"tau": np.full((50, 4), np.nan)}, "tau is not finite at sample 0"),
    ({"sample_time": np.float64(-1.0)}, "sample_time must be a finite number > 0"),
    ({"meta": np.str_(json.dumps({"episode": "x"}))}, "meta lacks"),
])
def test_bad_trace_files_are_refused(tmp_path: Path, arrays: dict, expected: str) -> None:
    tr = _trace()
    good = {"schema": np.int64(1), "sample_time": np.float64(L), "theta": tr.theta,
            "theta_dot": tr.theta_dot, "tau": tr.tau, "meta": np.str_(json.dumps(tr.meta))}
    if "theta" in arrays:  # drop an array
        good.pop("tau")
    else:
        good.update(arrays)
    p = tmp_path / f"bad{SUFFIX}"
    np.savez(p, **good)
    with pytest.raises(TraceError, match=expected):
        read_trace(p)


def test_trace_folder_errors(tmp_path: Path) -> None:
    with pytest.raises(TraceError, match="no such trace folder"):
        trace_files(tmp_path / "none")
    with pytest.raises(TraceError, match="holds no"):
        trace_files(tmp_path)
    (tmp_path / f"x{SUFFIX}").write_text("not a zip")
    with pytest.raises(TraceError, match="not a trace file"):
        read_trace(tmp_path / f"x{SUFFIX}")
