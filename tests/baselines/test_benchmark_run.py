"""The benchmark run (baselines/benchmark/run.py, fdi.py): ITAE* is the
environment's return, a lost run reads "lost at t s" in every cell, the leaderboard has
medians with CIs and win rates for every registered controller, and no FDI threshold is
calibrated on a scored run."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from support import SHORT, env_return

from baselines import stats
from baselines.benchmark import fdi as fdi_bench
from baselines.benchmark.run import BASELINE, run_policies, write_report
from baselines.suites.benchmark import load_suite
from controllers import registry
from controllers.registry import make_controller
from schonflies_env.sim.faults import Fault
from schonflies_env.sim.scenario import named_scenario


@pytest.mark.parametrize("lose", [True, False])
def test_itae_star_is_the_environment_return(lose: bool) -> None:
    paper = named_scenario("paper")
    sc = dataclasses.replace(paper, name="stuck", faults=(
        Fault(0, "stuck", onset=0.08, magnitude=-1.0),
        Fault(2, "loss_of_effectiveness", onset=0.08, magnitude=0.9))) if lose \
        else named_scenario("paper_nofault")
    ret, info, term = env_return("ctc", sc)
    assert term == lose
    from baselines.engine.runner import run_suite
    res = run_suite({"ctc": make_controller("ctc")}, [sc], trajectory=SHORT, progress=False)
    got = float(res.itae_star[0, 0])
    assert got == -ret  # the same kernel's rewards: equal, not close
    assert math.isnan(float(res.loss_time[0, 0])) != lose
    if lose:
        assert got > float(res.itae[0, 0])


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list, list]:
    """A small real report: every registered controller on 3 recoverable episodes (CTC is
    lost on two of them) and 2 unrecoverable ones of the paper path."""
    suite = load_suite(check=False)
    by_id = {e.id: e for e in suite.episodes}
    eps = [by_id[i] for i in ("v1-test-0000", "v1-test-0012", "v1-test-0018")]
    eps += suite.select(split="test", track="unrecoverable", path="paper")[:2]
    names = registry.names()
    records = run_policies(eps, list(names), progress=False)
    out = tmp_path_factory.mktemp("bench")
    write_report(records, eps, out, 199, {"suite": "v1", "quick": True,
                                          "controllers": [registry.label(n) for n in names],
                                          "baseline": registry.label(BASELINE)})
    return out, records, eps


def _tables(md: str) -> list[list[list[str]]]:
    """Every Markdown table of ``md`` as rows of cells (header first, the rule dropped)."""
    tables, cur = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                cur.append(cells)
        elif cur:
            tables.append(cur)
            cur = []
    return tables


def test_every_lost_cell_reads_lost_at(report) -> None:
    out, records, _ = report
    lost = [r for r in records if r.lost]
    assert any(r.track == "recoverable" for r in lost)  # CTC on v1-test-0012/0018
    cells = {}
    for table in _tables((out / "episodes.md").read_text()):
        head = table[0]
        for row in table[1:]:
            for col, cell in zip(head[1:], row[1:], strict=True):
                cells[(col, row[0])] = cell
    for r in records:
        cell = cells[(r.policy, r.scenario)]
        if r.lost:
            assert cell == f"lost at {r.lost_at:.3f} s", (r, cell)
        else:
            assert not cell.startswith("lost")
            assert float(cell) == pytest.approx(r.itae_star, rel=1e-3)
    # no figure shows a lost run as a value: the boxes hold finished runs only
    for _, finished, lost_t in stats.box_data(records, "recoverable"):
        assert all(np.isfinite(finished)) and all(np.isfinite(lost_t))
    n_fin = sum(len(f) for _, f, _ in stats.box_data(records, "recoverable"))
    assert n_fin == sum(not r.lost for r in records if r.track == "recoverable")
    for name in ("box_recoverable.png", "unrecoverable.png"):
        assert (out / name).stat().st_size > 0


def test_leaderboard_has_every_registered_controller(report) -> None:
    out, _, _ = report
    md = (out / "leaderboard.md").read_text()
    main_table = _tables(md.split("## Recoverable track")[1])[0]
    rows = {r[0].replace(" (baseline)", ""): r for r in main_table[1:]}
    interval = re.compile(r"^-?[\d.e+-]+ \[-?[\d.e+-]+, -?[\d.e+-]+\]$")
    base = registry.label(BASELINE)
    for n in registry.names():
        row = rows[registry.label(n)]
        assert interval.match(row[3]) and interval.match(row[4]), row  # median, mean [CI]
        if registry.label(n) != base:
            assert interval.match(row[5]), row  # paired Δmedian [CI]
            assert re.match(r"^\d+ % \[\d+, \d+\] \(\d+/\d+/\d+\)$", row[6]), row
    import json
    doc = json.loads((out / "leaderboard.json").read_text())
    assert {r["policy"] for r in doc["recoverable"]["rows"]} == \
        {registry.label(n) for n in registry.names()}
    assert doc["unrecoverable"]["time_to_loss"]["policies"]


def test_fdi_calibration_never_scored() -> None:
    suite = load_suite(check=False)
    for quick in (False, True):
        calib, clean, faulty = fdi_bench.fdi_episodes(suite, quick)
        assert calib and clean and faulty
        scored = {e.id for e in clean + faulty}
        assert not {e.id for e in calib} & scored
        assert {e.split for e in calib} == {"train"}
        assert {e.split for e in clean + faulty} == {"test"}
        assert not {e.seed for e in calib} & {e.seed for e in clean + faulty}
        assert all(not e.scenario.faults for e in calib + clean)
        assert all(e.scenario.faults for e in faulty)


def _peak(whole, post=None, faulty=(False,) * 4):
    return {"whole": np.array(whole, float), "pre": np.zeros(4), "faulty": np.array(faulty),
            "post": np.array(post if post is not None else [math.nan] * 4, float),
            "delay": np.full(4, math.nan), "lost_at": None}


def test_fdi_thresholds_come_from_calibration_only() -> None:
    calib = [_peak([1, 1, 1, 1]), _peak([2, 1, 1, 1])]
    faulty = [_peak([5, 0, 0, 0], [5, math.nan, math.nan, math.nan], (True, False, False,
                                                                      False))]
    ep = dataclasses.make_dataclass("E", ["family", "kind", "level"])("combo", "bias+drift",
                                                                     None)
    a = fdi_bench.analyse(calib, [_peak([0.5] * 4)], faulty, [ep])
    b = fdi_bench.analyse(calib, [_peak([9.0] * 4)], faulty, [ep])
    assert a["operating_point"]["thresholds"] == b["operating_point"]["thresholds"] == \
        [3.0, 1.5, 1.5, 1.5]
    assert a["operating_point"]["false_alarm_runs"]["k"] == 0
    assert b["operating_point"]["false_alarm_runs"]["k"] == 1
    assert a["isolation"]["exact_match"]["k"] == 1 and a["isolation"]["f1"] == 1.0


def test_a_thresholds_files_margin_is_the_operating_point() -> None:
    """With a file's peak, floor and calibration margin the operating point is that margin
    (its thresholds); without, FDIParams.margin (the paper detector's 1.5)."""
    calib = [_peak([1, 1, 1, 1]), _peak([2, 1, 1, 1])]
    ep = dataclasses.make_dataclass("E", ["family", "kind", "level"])("single", "bias", 1.0)
    faulty = [_peak([5, 0, 0, 0], [2.3, math.nan, math.nan, math.nan],
                    (True, False, False, False))]
    paper = fdi_bench.analyse(calib, [_peak([0.5] * 4)], faulty, [ep])
    assert paper["operating_point"]["factor"] == 1.5
    assert paper["operating_point"]["detection_pairs"]["k"] == 0  # 2.3 < 3.0
    op = fdi_bench.analyse([], [_peak([0.5] * 4)], faulty, [ep], peak=np.array([2.0, 1, 1, 1]),
                           floor=0.2, margin=1.1)["operating_point"]
    assert op["factor"] == 1.1 and op["thresholds"] == pytest.approx([2.2, 1.1, 1.1, 1.1])
    assert op["detection_pairs"]["k"] == 1


def test_smallest_detectable_level_needs_every_larger_level() -> None:
    def c(k: int, n: int) -> list[dict]:
        return [{"n": n, "detected": k, "p": k / n if n else None}] * 4
    lv = {"1.0": c(3, 3), "2.0": c(2, 3), "4.0": c(3, 3), "8.0": c(4, 4)}
    assert fdi_bench._smallest(lv, 0) == 4.0
    assert fdi_bench._smallest({"1.0": c(1, 1)}, 0) is None  # too few runs


def test_label_names_a_policys_rows_and_bad_labels_are_named() -> None:
    from baselines.benchmark.run import parse_labels, relabel
    from baselines.engine import resolve_policies

    labels = parse_labels(["support:SOFT_PD=PD soft", "pid=PID (ours)"])
    pols = relabel(resolve_policies(["support:SOFT_PD", "pid", "ctc"]), labels)
    assert [p.name for p in pols] == ["PD soft", "PID (ours)", "CTC"]
    with pytest.raises(ValueError, match="POLICY=LABEL"):
        parse_labels(["no-equals-sign"])
    with pytest.raises(ValueError, match="do not run"):
        relabel(resolve_policies(["pid"]), {"smc": "x"})
    with pytest.raises(ValueError, match="share a name"):
        relabel(resolve_policies(["pid", "ctc"]), {"pid": "CTC"})
