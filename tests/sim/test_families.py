"""Scenario families (schonflies_env/sim/families.py): the default is random_scenario bit for
bit, a family draws only what it names, malformed data is refused naming the field."""

from __future__ import annotations

import copy
import json
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.families import (
    DEFAULT_FAMILY,
    TAXONOMY_KINDS,
    ScenarioFamily,
    content_hash,
    resolve_family,
)
from schonflies_env.sim.faults import FAULT_FIELDS
from schonflies_env.sim.scenario import RANDOM_RANGES, random_scenario


def test_default_family_is_random_scenario_bit_for_bit() -> None:
    """Same scenario (every float identical) and the same generator state afterwards,
    over 2,000 seeds and over several draws of one stream."""
    for seed in range(2000):
        r1, r2 = np.random.default_rng(seed), np.random.default_rng(seed)
        a = random_scenario(r1)
        b = DEFAULT_FAMILY.draw(r2, name="random")
        assert a == b, seed
        assert a.to_json() == b.to_json()
        assert r1.bit_generator.state == r2.bit_generator.state
    r1, r2 = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(50):
        assert random_scenario(r1, name="x") == DEFAULT_FAMILY.draw(r2, name="x")


def test_default_ranges_come_from_random_ranges() -> None:
    f = ScenarioFamily()
    for k in TAXONOMY_KINDS:
        assert f.magnitude[k] == tuple(RANDOM_RANGES[k])
    assert f.onset == RANDOM_RANGES["onset"] and f.rate == RANDOM_RANGES["rate"]
    assert f.n_faults == RANDOM_RANGES["n_faults"]
    assert f.wrench_force == RANDOM_RANGES["wrench_force"]
    assert "paper" not in f.kinds


def test_stable_names() -> None:
    a = DEFAULT_FAMILY.draw(np.random.default_rng(3))
    b = DEFAULT_FAMILY.draw(np.random.default_rng(3))
    c = DEFAULT_FAMILY.draw(np.random.default_rng(4))
    assert a.name == b.name and a.name != c.name
    assert a.name == f"random-{content_hash(a)}"
    assert a.meta["family"] == "random"
    g = ScenarioFamily(name="bias-only", kinds=("bias",))
    assert g.draw(np.random.default_rng(3)).name.startswith("bias-only-")


def test_round_trip_pickle_copy_hash() -> None:
    f = ScenarioFamily.from_dict({"family": "x", "kinds": ["bias", "drift"], "n_faults": [1, 2],
                                  "magnitude": {"bias": [1, 2]}, "noise_theta": 0})
    g = ScenarioFamily.from_dict(json.loads(json.dumps(f.to_dict())))
    assert f == g and hash(f) == hash(g)
    assert pickle.loads(pickle.dumps(f)) == f and copy.deepcopy(f) == f
    assert f.magnitude["bias"] == (1.0, 2.0)
    assert f.magnitude["drift"] == tuple(RANDOM_RANGES["drift"])
    assert f.noise_theta == (0.0, 0.0)
    assert resolve_family("random") == DEFAULT_FAMILY and resolve_family(f.to_dict()) == f


def test_magnitude_as_one_range_applies_to_named_kinds() -> None:
    f = ScenarioFamily.from_dict({"kinds": ["bias", "intermittent"], "magnitude": [-2, 2]})
    assert f.magnitude["bias"] == (-2.0, 2.0) and f.magnitude["intermittent"] == (-2.0, 2.0)
    assert f.magnitude["drift"] == tuple(RANDOM_RANGES["drift"])


@pytest.mark.parametrize("d, field", [
    ({"colour": 1}, "colour"),
    ({"kinds": ["bias", "warp"]}, "warp"),
    ({"kinds": "bias"}, "kinds"),
    ({"kinds": []}, "kinds"),
    ({"n_faults": 5}, "n_faults"),
    ({"n_faults": [-1, 2]}, "n_faults"),
    ({"n_faults": [3, 1]}, "n_faults"),
    ({"n_faults": True}, "n_faults"),
    ({"n_faults": 1.5}, "n_faults"),
    ({"onset": [2.0, 1.0]}, "onset"),
    ({"onset": [0.0, float("nan")]}, "onset"),
    ({"rate": [0.0, float("inf")]}, "rate"),
    ({"rate": [-1.0, 1.0]}, "rate"),
    ({"payload": [0.0, True]}, "payload"),
    ({"payload": "heavy"}, "payload"),
    ({"mass_scale": [0.0, 1.0]}, "mass_scale"),
    ({"magnitude": {"loss_of_effectiveness": [0.5, 1.5]}}, "magnitude.loss_of_effectiveness"),
    ({"magnitude": {"bias": [1, 2, 3]}}, "magnitude.bias"),
    ({"magnitude": {"warp": [1, 2]}}, "warp"),
    ({"magnitude": "big"}, "magnitude"),
    ({"period": [0.0, 0.1]}, "period"),
    ({"duty": 2.0}, "duty"),
    ({"wrench_force": -1.0}, "wrench_force"),
    ({"noise_theta": [0, float("nan")]}, "noise_theta"),
    ({"name": ""}, "name"),
    ({"family": "a", "name": "b"}, "once"),
])
def test_malformed_family_is_refused_naming_the_field(d: dict, field: str) -> None:
    with pytest.raises(ScenarioError, match=field):
        ScenarioFamily.from_dict(d)


def test_not_a_dict() -> None:
    with pytest.raises(ScenarioError, match="JSON object"):
        ScenarioFamily.from_dict([1, 2])  # type: ignore[arg-type]
    with pytest.raises(ScenarioError):
        resolve_family("banana")


def test_a_family_refuses_magnitudes_a_fault_refuses() -> None:
    for kind, rng in (("paper", [0.0, 11.0]), ("bias", [-400.0, 0.0]),
                      ("loss_of_effectiveness", [0.5, 1.5])):
        with pytest.raises(ScenarioError, match=f"magnitude.{kind}"):
            ScenarioFamily.from_dict({"family": "x", "kinds": [kind], "magnitude": {kind: rng}})


_kinds = st.lists(st.sampled_from(TAXONOMY_KINDS + ("paper",)), min_size=1, max_size=6,
                  unique=True)


@st.composite
def families(draw: st.DrawFn) -> ScenarioFamily:
    kinds = draw(_kinds)
    lo = draw(st.integers(0, 4))
    hi = draw(st.integers(lo, 4))
    mags = {}
    for k in kinds:
        if k == "loss_of_effectiveness":
            a, b = sorted(draw(st.floats(0.0, 1.0)) for _ in range(2))
        elif k == "paper":  # the scale of Eq. 44's phi, plausible in [0, 10]
            a, b = sorted(draw(st.floats(0.0, 10.0)) for _ in range(2))
        else:
            a, b = sorted(draw(st.floats(-20.0, 20.0)) for _ in range(2))
        mags[k] = [a, b]
    on = sorted(draw(st.floats(0.0, 3.0)) for _ in range(2))
    rate = sorted(draw(st.floats(0.0, 50.0)) for _ in range(2))
    ms = sorted(draw(st.floats(0.5, 1.5)) for _ in range(2))
    pl = sorted(draw(st.floats(0.0, 0.5)) for _ in range(2))
    nt = sorted(draw(st.floats(0.0, 1e-4)) for _ in range(2))
    return ScenarioFamily.from_dict({
        "family": "h", "kinds": kinds, "n_faults": [lo, hi], "magnitude": mags,
        "onset": on, "rate": rate, "mass_scale": ms, "payload": pl, "noise_theta": nt,
        "noise_theta_dot": [0.0, 0.0], "wrench_force": draw(st.sampled_from([0.0, 1.0])),
    })


def _inside(v: float, r: tuple[float, float]) -> bool:
    return r[0] <= v <= r[1]


@settings(max_examples=60, deadline=None)
@given(fam=families(), seed=st.integers(0, 2**32 - 1))
def test_a_family_draws_only_what_it_names(fam: ScenarioFamily, seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(20):
        sc = fam.draw(rng)
        assert fam.n_faults[0] <= len(sc.faults) <= fam.n_faults[1]
        assert len({f.actuator for f in sc.faults}) == len(sc.faults)
        for f in sc.faults:
            assert f.kind in fam.kinds
            assert _inside(f.magnitude, fam.magnitude[f.kind])
            assert _inside(f.onset, fam.onset)
            own = FAULT_FIELDS[f.kind]  # a kind's unused parameters are its defaults
            assert _inside(f.rate, fam.rate) if "rate" in own else f.rate == 0.0
            if "period" in own:
                assert _inside(f.period, fam.period) and f.duty == fam.duty
        assert _inside(sc.mass_scale, fam.mass_scale) and _inside(sc.payload, fam.payload)
        assert _inside(sc.noise_theta, fam.noise_theta)
        assert sc.noise_theta_dot == 0.0
        if fam.wrench_force == 0.0:
            assert sc.wrench == (0.0, 0.0, 0.0, 0.0)
        assert sc.wrench[3] == 0.0
        assert sc.name == f"h-{content_hash(sc)}"


def test_every_kind_and_count_is_reached() -> None:
    """Over many seeds the family reaches each kind it names and each count in its range."""
    fam = ScenarioFamily(kinds=("bias", "stuck"), n_faults=(1, 3))
    rng = np.random.default_rng(0)
    kinds, counts = set(), set()
    for _ in range(400):
        sc = fam.draw(rng)
        counts.add(len(sc.faults))
        kinds |= {f.kind for f in sc.faults}
    assert kinds == {"bias", "stuck"} and counts == {1, 2, 3}
