"""The versioned benchmark suite (baselines/suites/benchmark.py): the shipped file is the
generator's output, the splits are disjoint, the tracks follow the feasibility rule."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baselines.suites.benchmark import (
    PATHS,
    SPLIT_SEED0,
    SPLITS,
    SUITE_FILE,
    SUITE_VERSION,
    check_suite,
    fresh_draw,
    load_suite,
)
from baselines.suites.heldout import HELDOUT_SEED0, TRAIN_SEED_END, VALIDATION_SEED0
from schonflies_env.robot import kinematics as kin
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import WORKSPACE, RobotParams, SimConfig
from schonflies_env.task.feasibility import feasibility
from schonflies_env.task.trajectory import reference_table


@pytest.fixture(scope="module")
def suite():
    return load_suite()  # checks the file against the generator


def test_file_is_the_generator_output_and_small() -> None:
    """The file equals a fresh build (made in another process when it was written), and
    the check catches a changed number or a changed track."""
    assert SUITE_FILE.stat().st_size < 2_000_000
    data = json.loads(SUITE_FILE.read_text())
    check_suite(data)
    assert data["version"] == SUITE_VERSION
    tampered = json.loads(SUITE_FILE.read_text())
    tampered["episodes"][5]["scenario"]["mass_scale"] += 1e-9
    with pytest.raises(ScenarioError, match="differs"):
        check_suite(tampered)
    tampered = json.loads(SUITE_FILE.read_text())
    tampered["episodes"][7]["track"] = "recoverable" if \
        tampered["episodes"][7]["track"] == "unrecoverable" else "unrecoverable"
    with pytest.raises(ScenarioError, match="differs"):
        check_suite(tampered)


def test_splits_disjoint(suite) -> None:
    seeds = {s: {e.seed for e in suite.select(split=s)} for s in SPLITS}
    names = {s: {e.scenario.name for e in suite.select(split=s)} for s in SPLITS}
    content = {s: {json.dumps({**e.scenario.to_dict(), "name": "", "seed": 0}, sort_keys=True)
                   for e in suite.select(split=s) if e.scenario.faults}
               for s in SPLITS}
    for i, a in enumerate(SPLITS):
        for b in SPLITS[i + 1:]:
            assert not seeds[a] & seeds[b]
            assert not names[a] & names[b]
            assert not content[a] & content[b]
    ids = [e.id for e in suite.episodes]
    assert len(set(ids)) == len(ids)
    every = {e.seed for e in suite.episodes}
    assert all(s >= TRAIN_SEED_END for s in every)  # never a training stream's seed
    assert not every & set(range(VALIDATION_SEED0, VALIDATION_SEED0 + 100_000))
    assert not every & set(range(HELDOUT_SEED0, HELDOUT_SEED0 + 1_000_000))


def test_counts(suite) -> None:
    test_rec = suite.select(split="test", track="recoverable")
    assert len(test_rec) >= 300
    assert suite.select(split="test", track="unrecoverable")
    c = suite.counts()
    for s in SPLITS:
        assert set(c[s]["recoverable"]) >= {"fault-free", "single", "combo", "uncertainty",
                                            "noise"}
    assert c["test"]["recoverable"]["paper"] == len(PATHS)
    for path in PATHS:
        for kind in ("bias", "loss_of_effectiveness", "drift", "intermittent"):
            eps = [e for e in test_rec if e.path == path and e.kind == kind]
            assert {e.level for e in eps} >= {1, 2, 3}, (path, kind)
    assert not suite.select(split="train", family="paper")  # Eq. 44 stays held out


def test_every_recoverable_episode_passes_the_rule(suite) -> None:
    nominal, sim = RobotParams(), SimConfig()
    for e in suite.episodes:
        res = feasibility(e.scenario, nominal, PATHS[e.path], sim)
        assert res.recoverable == (e.track == "recoverable"), e.id
        assert res.reason == e.feasibility["reason"]


def test_stuck_is_unrecoverable(suite) -> None:
    stuck = [e for e in suite.episodes if any(f.kind == "stuck" for f in e.scenario.faults)]
    assert len(stuck) > 50
    assert all(e.track == "unrecoverable" for e in stuck)


def test_single_fault_tags_match_the_scenario(suite) -> None:
    for e in suite.select(family="single"):
        (f,) = e.scenario.faults
        assert f.kind == e.kind
        assert abs(abs(f.magnitude) - e.magnitude) <= 0.1 * e.magnitude + 1e-12
        assert abs(f.onset - e.onset) <= 0.1 + 1e-12


def test_paths_inside_workspace_and_well_conditioned() -> None:
    nominal = RobotParams()
    for name, cfg in PATHS.items():
        X = reference_table(nominal, cfg, SimConfig().sample_time)["X"]
        for j, k in enumerate(("x", "y", "z", "psi")):
            lo, hi = WORKSPACE[k]
            assert lo <= X[:, j].min() and X[:, j].max() <= hi, (name, k)
        assert kin.conditioning(nominal, X[::10]).max() < 10.0, name
    psis = np.array([[c.psi_start, c.psi_end] for c in PATHS.values()])
    assert psis.min() < 0.75 and psis.max() > 1.1  # the psi range is a factor


def test_a_fresh_draw_is_the_splits_cells_with_new_seeds(suite) -> None:
    """fresh_draw: the same cells (family, level, path) as the split it imitates, other
    scenarios, the same draw twice for the same seeds, and no seed of a split's range."""
    fams = ("fault-free", "uncertainty", "noise")
    a, b = fresh_draw("train", 9_000_000, fams), fresh_draw("train", 9_000_000, fams)
    cells = [(e.family, e.level, e.path) for e in suite.select(split="train")
             if e.family in fams]
    assert [(e.family, e.level, e.path) for e in a] == cells
    assert a == b
    drawn = {e.scenario for e in a if e.family == "fault-free"}
    assert not drawn & {e.scenario for e in suite.episodes}
    with pytest.raises(ValueError, match="seed range"):
        fresh_draw("train", SPLIT_SEED0["test"] + 5, fams)
    with pytest.raises(ValueError, match="unknown split"):
        fresh_draw("holdout", 9_000_000, fams)
