"""The fair-tuning procedure: the quick (CI) mode runs every step with the same budget for
every tuned controller, reports every optimum on its box's edge, refuses a point that fails
on validation, tunes a Python controller, and every shipped gains file reproduces its own
recorded objective (and is admissible on the validation split)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from support import PD, PDParams

from baselines.engine.admissibility import EpisodeMetrics
from baselines.engine.portability import TOLERANCE
from baselines.engine.runner import run_suite
from baselines.suites.benchmark import FAULT_FREE_FAMILIES
from baselines.tuning import procedure as tuning
from baselines.tuning import report as tuning_report
from baselines.tuning.evaluation import file_episodes, procedure_params
from controllers import gains as G
from controllers import registry
from controllers.params import TuningParams
from controllers.registry import ControllerSpec, make_controller, register, split_overrides
from controllers.tdc import build_hsia, build_jin


@pytest.fixture
def narrow():
    """Jin's TDC in a box too narrow to hold its optimum (ρ ≈ 5-10): it must sit on an edge."""
    spec = register(ControllerSpec(name="jin_narrow", label="Jin (narrow box)",
                                   build=build_jin, tuning={"rho": (0.5, 0.6)},
                                   stored=lambda: {"rho": 0.55}))
    yield spec
    registry.unregister("jin_narrow")


@pytest.fixture
def fixed():
    """A law with nothing to tune (Hsia's TDC at its stored gains, no box): evaluated once."""
    spec = register(ControllerSpec(name="hsia_fixed", label="Hsia (fixed)", build=build_hsia))
    yield spec
    registry.unregister("hsia_fixed")


def test_quick_mode_runs_and_reports_every_edge_optimum(narrow, fixed, tmp_path: Path) -> None:
    rep = tuning.tune_all(["hsia_fixed", "jin", "jin_narrow"], quick=True, gains_dir=tmp_path,
                          log=lambda *_: None)
    c = rep["controllers"]
    tp = TuningParams()
    assert c["hsia_fixed"]["evaluations"] == 1 and c["hsia_fixed"]["gains"] == {}
    budget = (tp.quick_population * (tp.quick_generations + 1) + tp.quick_polish_evaluations) \
        * len(tp.quick_seeds)
    assert c["jin"]["evaluations"] == c["jin_narrow"]["evaluations"] == budget
    lo, hi = c["jin_narrow"]["box"]["rho"]
    assert lo <= c["jin_narrow"]["gains"]["rho"] <= hi
    md = tuning_report.tuning_table(rep)
    for name, r in c.items():
        assert r["validation"]["n"] > 0 and set(r["train"]["rules"]) == {"limit", "chatter"}
        row = md.split(f"| {registry.label(name)} |")[1].split("\n")[0]  # edge column
        assert row.rstrip().endswith(f"| {', '.join(r['on_bound']) or 'interior'} |")
    doc = G.read_gains_file(tmp_path / "jin.json")  # written, complete, reproducible
    assert doc["gains"] == c["jin"]["gains"] and doc["suite_sha256"] == tuning.suite_sha256()
    assert not (tmp_path / "hsia_fixed.json").exists()  # nothing to store


def test_a_point_failing_validation_is_refused(tmp_path: Path) -> None:
    """A chatter budget nobody meets: no point is admissible on train (nor on validation),
    nothing is written, and the message names the rule and its numbers."""
    tp = dataclasses.replace(TuningParams(), chatter_budget=1e-6)
    rep = tuning.tune_all(["jin"], quick=True, tp=tp, gains_dir=tmp_path, log=lambda *_: None)
    msg = rep["refused"]["jin"]
    assert "chatter" in msg and "training split" in msg and "nothing stored" in msg
    assert not (tmp_path / "jin.json").exists()
    with pytest.raises(tuning.TuningRefused, match="chatter: 90% quantile"):
        tuning.refuse_unless_valid("jin", {"rho": 1.0}, rep["controllers"]["jin"]["validation"])


def test_tuning_metrics_are_the_runners() -> None:
    """The tuning's metrics are the evaluation engine's records: on the compiled path the
    suite runner's own numbers (the Python path equals it: tests/engine/)."""
    eps = tuning.train_episodes(quick=True)[:2]
    sets = [{}, {"rho": 1.0}]
    got = tuning.evaluate_gains("jin", sets, eps)
    res = run_suite({"jin": make_controller("jin"), "jin1": make_controller("jin", rho=1.0)},
                    [e.scenario for e in eps], trajectory=eps[0].trajectory, progress=False)
    for i, m in enumerate(got):
        want = (res.itae_star[i], ~np.isnan(res.loss_time[i]),
                res.time_at_limit[i] / eps[0].trajectory.duration, res.mean_dtau[i])
        for g, w in zip((m.itae_star, m.lost, m.saturation_share, m.chatter), want,
                        strict=True):
            np.testing.assert_array_equal(g, w)


def build_pd(nominal=None, sim=None, **overrides) -> PD:
    f, _ = split_overrides(PDParams, overrides)
    return PD(params=dataclasses.replace(PDParams(), **f), nominal=nominal, sim=sim)


@pytest.mark.slow
def test_a_python_controller_is_tuned_and_its_gains_file_loaded(tmp_path: Path) -> None:
    """A Controller subclass with a Python torque(), registered with tunable
    gains (one log, one linear), tuned by the one procedure at the quick budget; the file
    it writes becomes its stored gains and make_controller's defaults."""
    path = tmp_path / "pdt.json"
    register(ControllerSpec(name="pdt", label="PD (Python)", build=build_pd,
                            tuning={"kp": (100.0, 3000.0), "kd": (1.0, 40.0, "linear")},
                            gains_file=path))
    try:
        assert registry.spec("pdt").stored is not dict
        rep = tuning.tune_all(["pdt"], quick=True, seeds=[1], gains_dir=tmp_path,
                              log=lambda *_: None)
        if "pdt" in rep["refused"]:
            pytest.fail(rep["refused"]["pdt"])
        doc = G.read_gains_file(path)
        assert doc["objective"]["train"] == rep["controllers"]["pdt"]["train"]["J"]
        assert registry.spec("pdt").stored() == doc["gains"]
        assert make_controller("pdt").params.kp == doc["gains"]["kp"]
    finally:
        registry.unregister("pdt")


def shipped_files() -> list[Path]:
    return sorted(G.GAINS_DIR.glob("*.json"))


@pytest.mark.stored
def test_every_tuned_controller_ships_a_gains_file_and_loads_it() -> None:
    tuned = [n for n in registry.names() if registry.spec(n).tuning]
    assert sorted(p.stem for p in shipped_files()) == sorted(tuned)
    for name in tuned:
        doc = G.read_gains_file(G.gains_path(name))
        assert registry.spec(name).stored() == pytest.approx(doc["gains"], rel=0, abs=0)
        assert doc["suite_sha256"] == tuning.suite_sha256()  # tuned on the shipped suite


def _holds_within_spread(r: dict, where: str) -> None:
    """Every rule of an evaluation holds with its bound widened by the rule statistic's
    measured cross-CPU spread (baselines.engine.portability.TOLERANCE): a test cannot be stricter
    than the machine is reproducible; the tuning itself judges at the bound."""
    for rule, j in r["rules"].items():
        widened = j["threshold"] * (1.0 + TOLERANCE[f"{rule}_statistic"])
        assert j["statistic"] <= widened, (
            f"{where}: the {rule} rule's statistic {j['statistic']:.5g} exceeds its bound "
            f"{j['threshold']:.5g} widened by the measured cross-CPU spread "
            f"{TOLERANCE[f'{rule}_statistic']:.3g} ({widened:.5g}): {json.dumps(j)}")


@pytest.mark.slow
@pytest.mark.stored
@pytest.mark.parametrize("path", shipped_files(), ids=lambda p: p.stem)
def test_shipped_gains_file_reproduces_its_objective_and_holds_on_validation(path) -> None:
    """The file's train objective and validation median, recomputed here, agree with the
    recorded ones within the cross-CPU tolerance of an aggregate of ITAE*; the rules hold on
    train (with the procedure's margins) and validation within their measured spread."""
    doc = G.read_gains_file(path)
    name, tp = doc["controller"], procedure_params(doc)
    train, chat = file_episodes(doc)
    tol = TOLERANCE["aggregate_itae_star"]
    r = tuning.evaluate(name, [doc["gains"]], train, tp, chat, train=True)[0]
    _holds_within_spread(r, f"{name} on train")
    assert math.isclose(r["gmean_ITAE"], doc["objective"]["train"], rel_tol=tol), \
        (r["gmean_ITAE"], doc["objective"]["train"], tol)
    val = tuning.evaluate(name, [doc["gains"]], tuning.split_episodes("validation"), tp)[0]
    _holds_within_spread(val, f"{name} on validation")
    assert math.isclose(val["median_ITAE"], doc["validation"]["median_ITAE"], rel_tol=tol), \
        (val["median_ITAE"], doc["validation"]["median_ITAE"], tol)


def test_the_chatter_rule_reads_every_fault_free_train_episode() -> None:
    """The training subset's 9 fault-free episodes and the 18 chatter-only ones are the train
    split's 27 fault-free recoverable episodes, one per (path, cell), none twice."""
    sub, extra = tuning.train_episodes(), tuning.chatter_episodes()
    ff = [e for e in tuning.load_suite(check=False).select(split="train",
                                                           track="recoverable")
          if e.family in FAULT_FREE_FAMILIES]
    judged = [e for e in sub if e.family in FAULT_FREE_FAMILIES] + extra
    assert len(extra) == 18 and len(judged) == len(ff) == 27
    assert sorted(e.id for e in judged) == sorted(e.id for e in ff)
    assert not {e.id for e in extra} & {e.id for e in sub}
    assert len({(e.path, e.family, e.level) for e in judged}) == 27
    assert tuning.chatter_episodes(quick=True) == []


def test_roundings_are_the_3_digit_neighbours_nearest_first() -> None:
    rs = tuning.roundings({"lam": 12.3456, "k": 28.71})
    assert rs[0] == {"lam": 12.3, "k": 28.7} and len(rs) == 4
    assert {(g["lam"], g["k"]) for g in rs} == {(12.3, 28.7), (12.3, 28.8), (12.4, 28.7),
                                                (12.4, 28.8)}
    assert tuning.roundings({"omega_n": 19.7}) == [{"omega_n": 19.7}]  # exact: one point
    assert tuning.round_sig_dir(0.0012345, True) == 0.00124
    assert tuning.round_sig_dir(2.53e5, False) == 2.53e5


def test_an_optimum_on_a_rule_is_stored_by_a_rounding_that_keeps_it(monkeypatch) -> None:
    """CTC: the rule holds for omega_n <= 28.765 and J falls with omega_n: the seed's
    optimum 28.76 rounds to 28.8, which breaks it; the stored point is 28.7, admissible."""
    def fake(name, sets, episodes, tp, chatter_only=(), train=False):
        return [{"gains": dict(g), "J": 1.0 / g["omega_n"] if g["omega_n"] <= 28.765 else 10.0,
                 "admissible": g["omega_n"] <= 28.765, "median_ITAE": 1.0 / g["omega_n"], "n": 1,
                 "n_lost": 0, "rules": {}} for g in sets]

    monkeypatch.setattr(tuning, "evaluate", fake)
    runs = [{"seed": 1, "J": 1 / 28.76, "gains": {"omega_n": 28.76, "zeta": 1.0},
             "evaluations": 1}]
    r = tuning.choose("ctc", runs, {"omega_n": 20.0, "zeta": 1.0}, [], [], TuningParams())
    assert r["gains"] == {"omega_n": 28.7, "zeta": 1.0} and r["train"]["admissible"]
    assert r["roundings_evaluated"] == 3  # 28.8 (nearest), 28.7, and the previous 20


def test_edge_gains() -> None:
    box = {"a": (1.0, 100.0), "b": (1.0, 100.0)}
    assert tuning.edge_gains({"a": 100.0, "b": 10.0}, box) == ["a"]
    assert tuning.edge_gains({"a": 1.04, "b": 99.0}, box) == ["a", "b"]
    assert tuning.edge_gains({"a": 1.1, "b": 50.0}, box) == []
    assert tuning.edge_gains({"a": 1.5}, {"a": (1.0, 100.0)}, {"a": "linear"}) == ["a"]


def test_the_local_stage_spends_its_budget_exactly_and_descends() -> None:
    """Nelder-Mead on a bowl whose centre is inside the box (found to 1e-3) and on one whose
    centre is outside (the best point on the box's face): the budget is exact (x0's known
    value counts as its first evaluation), the best-so-far never rises, no point leaves the
    box."""
    seen: list[np.ndarray] = []

    def bowl(c: np.ndarray):
        def f(x: np.ndarray) -> float:
            seen.append(np.array(x))
            return float(np.sum((x - c) ** 2))
        return f

    bounds = [(0.0, 1.0), (0.0, 2.0), (-1.0, 1.0)]
    x0 = np.array([0.9, 0.2, 0.5])
    for c, n in ((np.array([0.3, 1.1, -0.2]), 200), (np.array([1.5, 1.0, 0.0]), 120)):
        seen.clear()
        f = bowl(c)
        x, fx, hist = tuning.polish(f, bounds, x0, f(x0), n)
        assert len(hist) == n and len(seen) == n  # x0's value passed in, not re-run
        assert np.all(np.diff(hist) <= 0) and fx == hist[-1] <= float(np.sum((x0 - c) ** 2))
        lo, hi = np.array(bounds).T
        assert all(np.all((lo <= p) & (p <= hi)) for p in seen)
        want = np.clip(c, lo, hi)
        np.testing.assert_allclose(x, want, atol=1e-3)
    assert tuning.polish(f, bounds, x0, 7.0, 0)[1:] == (7.0, [])


def test_the_objective_charges_losses_the_median_does_not_see() -> None:
    """A gain set that tracks 20 of 33 episodes well and loses 13 has the lower
    median; the objective (geometric mean) prefers the one that loses none."""
    def metrics(itae: np.ndarray, lost: np.ndarray):
        n = itae.size
        return EpisodeMetrics(("e",) * n, itae, lost, np.zeros(n), np.zeros(n),
                                     np.ones(n))

    tp = TuningParams()
    losing = metrics(np.r_[np.full(20, 0.004), np.full(13, 1.0)], np.arange(33) >= 20)
    steady = metrics(np.full(33, 0.005), np.zeros(33, bool))
    a, b = tuning.summary(losing, tp), tuning.summary(steady, tp)
    assert a["median_ITAE"] < b["median_ITAE"] and a["J"] > b["J"]
    assert a["n_lost"] == 13 and math.isclose(b["J"], 0.005, rel_tol=1e-12)
    assert math.isclose(a["J"], math.exp((20 * math.log(0.004) + 13 * math.log(1.0)) / 33),
                        rel_tol=1e-12)


def test_convergence_is_judged_on_the_seeds_objectives() -> None:
    tp = TuningParams()
    assert tuning.converged([{"J": 1.0}, {"J": 1.01}, {"J": 1.015}], tp)["converged"]
    assert not tuning.converged([{"J": 1.0}, {"J": 1.2}], tp)["converged"]
    c = tuning.converged([{"J": j} for j in (1.3, 1.0, 1.01, 1.5, 1.015)], tp)  # 3 of 5
    assert c["converged"] and c["agreeing"] == 3
    assert not tuning.converged([{"J": 1.0}, {"J": 1.01}, {"J": 1.3}], tp)["converged"]


def test_further_seeds_run_until_three_agree_and_a_resumed_run_reuses_its_seeds(
        monkeypatch) -> None:
    """Seeds 1-3 disagree (one stuck at J 2): seed 4 is run, and then three agree; a resumed
    run with seeds 1-3 done runs only seed 4; at max_seeds it stops unconverged."""
    calls: list[int] = []
    js = {1: 1.0, 2: 2.0, 3: 1.01, 4: 1.005, 5: 1.0}

    def fake(name, train, tp, pop, gens, seed, workers, polish, chatter_only=()):
        calls.append(seed)
        return {"seed": seed, "J": js[seed], "gains": {"rho": float(seed)}, "evaluations": 1}

    monkeypatch.setattr(tuning, "tune_one", fake)
    monkeypatch.setattr(tuning, "choose", lambda name, runs, *a: {"runs": runs})
    tp = TuningParams()
    r = tuning.tune_controller("jin", [], [], tp, 5, 1, [1, 2, 3], max_seeds=6)
    assert calls == [1, 2, 3, 4] and len(r["runs"]) == 4
    calls.clear()
    r = tuning.tune_controller("jin", [], [], tp, 5, 1, [1, 2, 3], max_seeds=6,
                               done=r["runs"][:3])
    assert calls == [4]
    calls.clear()
    js[4] = 3.0
    tuning.tune_controller("jin", [], [], tp, 5, 1, [1, 2, 3], max_seeds=4)
    assert calls == [1, 2, 3, 4]


def test_bad_gains_file_names_the_field(tmp_path: Path) -> None:
    p = tmp_path / "x.json"
    p.write_text(json.dumps({"schema": 1, "controller": "x"}))
    with pytest.raises(Exception, match="missing field"):
        G.read_gains_file(p)


def test_the_held_out_tables_show_what_the_verdicts_measured() -> None:
    """The docs' generated scans and verdicts tables (quick splits, Jin): every reference gain
    set is a column, and each cell is the statistic recomputed here from fresh evaluations."""
    from baselines.stats import format_interval, paired_median_ratio_ci, win_counts
    from baselines.tuning import scans as S

    tp = TuningParams()
    ver = S.verdicts(["jin"], tp, quick=True)
    test = tuning.split_episodes("test", quick=True)
    stored = registry.spec("jin").stored()
    refs = {k: g["jin"] for k, g in S.REFERENCES.items()}
    ms = tuning.evaluate_gains("jin", [stored, *refs.values()], test, tp)
    row = tuning_report.verdicts_table(ver).split("| Jin TDC |")[1].split("\n")[0]
    for (k, _), m in zip(refs.items(), ms[1:], strict=True):
        iv = paired_median_ratio_ci(ms[0].itae_star, m.itae_star)
        cell = f"{format_interval(iv)} | " + "/".join(
            map(str, win_counts(ms[0].itae_star, m.itae_star))) + f" | {int(m.lost.sum())}"
        assert cell in row, (k, cell, row)
    gm = tuning.summary(ms[0], tp)["gmean_ITAE"]
    assert row.split(" | ")[1].startswith(f"{gm:.4g} / ")
    scans = {"jin": S.scan_law("jin", tp, quick=True)}
    table = tuning_report.scans_table(scans)
    first = next(iter(registry.spec("jin").box()))  # the scanned gain: the first declared
    assert table.count(f"| Jin TDC | {first} |") == len(S.scan_values("jin", stored[first]))
    assert "(stored)" in table
