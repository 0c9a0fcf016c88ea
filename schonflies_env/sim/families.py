"""Scenario families as data: what a random scenario may contain, drawn from a generator.

A :class:`ScenarioFamily` names the fault kinds, the number of faulty actuators, the
magnitude range of each kind, the onset, ramp-rate (Eq. 27) and intermittent-period ranges,
the model uncertainty (mass scale and payload of ``RobotParams.perturbed``), the external
wrench and the measurement noise.  :meth:`ScenarioFamily.draw` draws a
:class:`~schonflies_env.sim.scenario.Scenario` containing only what the family names.

The default family is today's :func:`~schonflies_env.sim.scenario.random_scenario`: same
ranges (taken from :data:`~schonflies_env.sim.scenario.RANDOM_RANGES`, not copied), same
order of draws, so ``ScenarioFamily().draw(rng, name="random")`` equals
``random_scenario(rng)`` bit for bit and leaves ``rng`` in the same state
(``tests/sim/test_families.py``).

Plain data, for ``gym.make(..., scenario={"family": "bias-only", "kinds": ["bias"], ...})``::

    {"family": "bias-small", "kinds": ["bias"], "n_faults": 1,
     "magnitude": {"bias": [-2, 2]}, "noise_theta": [0, 0], "noise_theta_dot": [0, 0]}

``magnitude`` is either a per-kind mapping (kinds it omits keep their defaults) or one
``[lo, hi]`` range applied to every named kind.  Scalars are accepted wherever a range is
(a point range ``[v, v]``).  Every drawn scenario is named ``"<family>-<hash>"``, the hash
being the first 10 hex digits of the SHA-256 of its content (faults, uncertainty, wrench,
noise, seed), so one draw is identifiable across runs and machines.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.validation import BOUNDS
from schonflies_env.sim.faults import FAULT_KINDS, MAGNITUDE_BOUND, Fault
from schonflies_env.sim.fidelity import IDEAL, Fidelity, level
from schonflies_env.sim.scenario import RANDOM_RANGES, Scenario

Range = tuple[float, float]

TAXONOMY_KINDS: tuple[str, ...] = tuple(k for k in FAULT_KINDS if k != "paper")
"""The taxonomy's kinds other than Eq. 44, in FAULT_KINDS order (the order random_scenario
indexes them by)."""

PAPER_MAGNITUDE: Range = (1.0, 1.0)
"""chosen: the ``paper`` kind's magnitude is the scale of Eq. 44's φ; 1 = Eq. 44 as printed."""

DEFAULT_PERIOD: Range = (0.05, 0.3)
"""The intermittent period range [s] random_scenario draws from (its literal, kept equal:
the default family must reproduce it; not in RANDOM_RANGES)."""

DEFAULT_DUTY = 0.5
"""The intermittent duty cycle random_scenario uses (fixed, not drawn)."""

HASH_DIGITS = 10
"""chosen: 10 hex digits (40 bits) of SHA-256 name a draw: a collision among 10^5 draws has
probability ~5e-3 · 10^-3 (birthday bound n²/2^41), far below any suite's size."""


def _default_magnitude() -> dict[str, Range]:
    out = {k: (float(RANDOM_RANGES[k][0]), float(RANDOM_RANGES[k][1])) for k in TAXONOMY_KINDS}
    out["paper"] = PAPER_MAGNITUDE
    return out


def _r(key: str) -> Range:
    lo, hi = RANDOM_RANGES[key]
    return (float(lo), float(hi))


def _number(name: str, v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"family field {name!r} must be a number, got {v!r}")
    f = float(v)
    if not math.isfinite(f):
        raise ScenarioError(f"family field {name!r} must be finite, got {v!r}")
    return f


def _range(name: str, v: Any, lo_bound: float | None = None,
           hi_bound: float | None = None) -> Range:
    """A closed range [lo, hi] from a number (a point) or a 2-sequence; checked."""
    if isinstance(v, (list, tuple)):
        if len(v) != 2:
            raise ScenarioError(f"family field {name!r} must be [lo, hi], got {v!r}")
        lo, hi = _number(name, v[0]), _number(name, v[1])
    else:
        lo = hi = _number(name, v)
    if lo > hi:
        raise ScenarioError(f"family field {name!r} is an empty range [{lo}, {hi}] (lo > hi)")
    if lo_bound is not None and lo < lo_bound:
        raise ScenarioError(f"family field {name!r} must lie >= {lo_bound}, got [{lo}, {hi}]")
    if hi_bound is not None and hi > hi_bound:
        raise ScenarioError(f"family field {name!r} must lie <= {hi_bound}, got [{lo}, {hi}]")
    return (lo, hi)


def _int(name: str, v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer, float)) or (
            isinstance(v, float) and (not math.isfinite(v) or v != int(v))):
        raise ScenarioError(f"family field {name!r} must be an integer, got {v!r}")
    return int(v)


FIDELITY_INTS = ("command_delay", "measurement_delay", "encoder_counts")
"""The drive-train parameters a family draws as integers (uniformly in [lo, hi])."""


def _fidelity_spec(v: Any) -> Any:
    """A family's ``fidelity``: None (ideal, nothing drawn), a level name, or a dict of the
    effects' parameters (``Fidelity`` fields, optional ``"level"`` to start from) whose values
    are numbers or [lo, hi] ranges drawn per scenario; checked at both ends of every range."""
    if v is None:
        return None
    if isinstance(v, str):
        level(v)
        return v
    if not isinstance(v, dict):
        raise ScenarioError(f"family field 'fidelity' must be a level name or a dict of the "
                            f"drive train's parameters, got {v!r:.80}")
    known = {f.name for f in fields(Fidelity)} - {"name"}
    out: dict[str, Any] = {}
    for k, x in v.items():
        if k == "level":
            level(x)
            out[k] = x
            continue
        if k not in known:
            raise ScenarioError(f"family field 'fidelity': unknown key {k!r}; known: "
                                f"{sorted(known | {'level'})}")
        lo, hi = _range(f"fidelity.{k}", x)
        if k in FIDELITY_INTS:
            lo, hi = _int(f"fidelity.{k}", lo), _int(f"fidelity.{k}", hi)
        out[k] = [lo, hi]
    base = level(out.get("level", "ideal"))
    co = out.get("coulomb", [base.coulomb] * 2)
    st = out.get("static", [base.static] * 2)
    if st[0] < co[1]:
        raise ScenarioError(f"family field 'fidelity': the static range {st} must lie above "
                            f"the coulomb range {co} (every draw needs static >= coulomb)")
    for end in (0, 1):  # both ends build a valid Fidelity (the bounds are Fidelity's)
        Fidelity.from_dict({k: (x if k == "level" else x[end]) for k, x in out.items()})
    return out


def draw_fidelity(spec: Any, rng: np.random.Generator) -> Fidelity:
    """The drive train of one draw of a checked spec (:func:`_fidelity_spec`): no draw for
    None (ideal) or a level name; one uniform draw per range of a dict, in its key order."""
    if spec is None:
        return IDEAL
    if isinstance(spec, str):
        return level(spec)
    kw: dict[str, Any] = {}
    for k, r in spec.items():
        if k == "level":
            kw[k] = r
        elif k in FIDELITY_INTS:
            kw[k] = int(rng.integers(r[0], r[1] + 1))
        else:
            kw[k] = float(rng.uniform(r[0], r[1]))
    return Fidelity.from_dict(kw)


def content_hash(scenario: Scenario) -> str:
    """First :data:`HASH_DIGITS` hex digits of SHA-256 of the scenario's content (its
    ``to_dict`` without the name, keys sorted, floats as ``repr``: platform-independent)."""
    d = scenario.to_dict()
    d.pop("name")
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:HASH_DIGITS]


@dataclass(frozen=True)
class ScenarioFamily:
    """A distribution over scenarios, as data (defaults: today's ``random_scenario``).

    :param name: the family's name; drawn scenarios are named ``name-<hash>``.
    :param kinds: fault kinds a faulty actuator draws from (uniformly); default every kind
        of the taxonomy except Eq. 44's ``paper``.
    :param n_faults: number of faulty actuators, drawn uniformly in [lo, hi] ⊂ [0, 4].
    :param magnitude: per-kind magnitude range (see :mod:`schonflies_env.sim.faults`' table:
        offset [N m], lost fraction, stuck torque [N m], slope [N m/s], scale of φ).
    :param onset: fault onset range [s]; ``rate``: ν's rate range [1/s] (Eq. 27, 0 = step);
        ``period``: intermittent period range [s]; ``duty``: its duty cycle.
    :param mass_scale, payload: uncertainty ranges (``RobotParams.perturbed``).
    :param wrench_force: standard deviation [N] of each external force component
        (normal, zero mean; the moment M_y is 0).
    :param noise_theta, noise_theta_dot: ranges of the measurement-noise standard
        deviations [rad], [rad/s].
    :param fidelity: the plant's drive train (docs/fidelity.md): None (ideal; nothing is
        drawn, so the draws are those of a family without it), a level name, or a dict of
        the effects' parameters with numbers or [lo, hi] ranges (drawn after the noise seed,
        in the dict's order; delays and encoder counts as integers), e.g.
        ``{"level": "industrial", "coulomb": [0.2, 1.5], "static": [1.5, 1.8]}``.
    """

    name: str = "random"
    kinds: tuple[str, ...] = TAXONOMY_KINDS
    n_faults: tuple[int, int] = (int(RANDOM_RANGES["n_faults"][0]),
                                 int(RANDOM_RANGES["n_faults"][1]))
    magnitude: MappingProxyType = field(
        default_factory=lambda: MappingProxyType(_default_magnitude()))
    onset: Range = field(default_factory=lambda: _r("onset"))
    rate: Range = field(default_factory=lambda: _r("rate"))
    period: Range = DEFAULT_PERIOD
    duty: float = DEFAULT_DUTY
    mass_scale: Range = field(default_factory=lambda: _r("mass_scale"))
    payload: Range = field(default_factory=lambda: _r("payload"))
    wrench_force: float = float(RANDOM_RANGES["wrench_force"])
    noise_theta: Range = field(default_factory=lambda: _r("noise_theta"))
    noise_theta_dot: Range = field(default_factory=lambda: _r("noise_theta_dot"))
    fidelity: Any = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"family field 'name' must be a non-empty string, "
                                f"got {self.name!r}")
        kinds = self.kinds
        if isinstance(kinds, str) or not isinstance(kinds, (list, tuple)):
            raise ScenarioError(f"family field 'kinds' must be a list of fault kinds, "
                                f"got {kinds!r}")
        for k in kinds:
            if k not in FAULT_KINDS:
                raise ScenarioError(f"family field 'kinds': unknown fault kind {k!r}; known: "
                                    f"{', '.join(FAULT_KINDS)}")
        if len(set(kinds)) != len(kinds):
            raise ScenarioError(f"family field 'kinds' lists a kind twice: {list(kinds)}")
        object.__setattr__(self, "kinds", tuple(kinds))
        nf = self.n_faults
        if isinstance(nf, (list, tuple)):
            if len(nf) != 2:
                raise ScenarioError(f"family field 'n_faults' must be an integer or [lo, hi], "
                                    f"got {nf!r}")
            lo, hi = _int("n_faults", nf[0]), _int("n_faults", nf[1])
        else:
            lo = hi = _int("n_faults", nf)
        if not 0 <= lo <= hi <= 4:
            raise ScenarioError(f"family field 'n_faults' must satisfy 0 <= lo <= hi <= 4 "
                                f"(four actuators), got [{lo}, {hi}]")
        if hi > 0 and not self.kinds:
            raise ScenarioError("family field 'kinds' is empty but n_faults allows faults")
        object.__setattr__(self, "n_faults", (lo, hi))
        mag = self.magnitude
        if not isinstance(mag, (dict, MappingProxyType)):
            raise ScenarioError(f"family field 'magnitude' must map kinds to [lo, hi], "
                                f"got {mag!r}")
        full = _default_magnitude()
        for k, v in mag.items():
            if k not in FAULT_KINDS:
                raise ScenarioError(f"family field 'magnitude': unknown fault kind {k!r}")
            # the ranges a Fault accepts: a family never draws a fault it cannot build
            b = MAGNITUDE_BOUND[k]
            bounds = (0.0, 1.0) if b is None else (BOUNDS[b].lo, BOUNDS[b].hi)
            full[k] = _range(f"magnitude.{k}", v, *bounds)
        object.__setattr__(self, "magnitude", MappingProxyType(full))
        for nm, lo_b in (("onset", 0.0), ("rate", 0.0), ("period", 0.0), ("mass_scale", 0.0),
                         ("payload", 0.0), ("noise_theta", 0.0), ("noise_theta_dot", 0.0)):
            r = _range(nm, getattr(self, nm), lo_b)
            object.__setattr__(self, nm, r)
        if self.period[0] <= 0.0:
            raise ScenarioError(f"family field 'period' must be > 0, got {list(self.period)}")
        if self.mass_scale[0] <= 0.0:
            raise ScenarioError(f"family field 'mass_scale' must be > 0, got "
                                f"{list(self.mass_scale)}")
        duty = _number("duty", self.duty)
        if not 0.0 <= duty <= 1.0:
            raise ScenarioError(f"family field 'duty' must lie in [0, 1], got {duty}")
        object.__setattr__(self, "duty", duty)
        wf = _number("wrench_force", self.wrench_force)
        if wf < 0.0:
            raise ScenarioError(f"family field 'wrench_force' must be >= 0, got {wf}")
        object.__setattr__(self, "wrench_force", wf)
        object.__setattr__(self, "fidelity", _fidelity_spec(self.fidelity))

    def draw_fidelity(self, rng: np.random.Generator) -> Fidelity:
        """The drive train of one draw (:func:`draw_fidelity` of the family's spec)."""
        return draw_fidelity(self.fidelity, rng)

    # ------------------------------------------------------------------ drawing
    def draw(self, rng: np.random.Generator, name: str | None = None) -> Scenario:
        """One scenario of the family from ``rng``.

        The order of draws is ``random_scenario``'s: the number of faults, a permutation
        of the actuators, per faulty actuator (ascending) its kind, onset, magnitude, rate
        and period; the three force components; mass scale, payload, the two noise levels
        and the noise seed.  Every range is drawn even when it is a point, so the number of
        draws depends only on the number of faults.

        :param name: the scenario's name; default ``"<family>-<content hash>"``.
        """
        lo, hi = self.n_faults
        n_faults = int(rng.integers(lo, hi + 1))
        acts = rng.permutation(4)[:n_faults]
        faults = []
        for a in sorted(int(x) for x in acts):
            kind = self.kinds[int(rng.integers(len(self.kinds)))]
            onset = float(rng.uniform(*self.onset))
            mag = float(rng.uniform(*self.magnitude[kind]))
            rate = float(rng.uniform(*self.rate))
            period = float(rng.uniform(*self.period))
            faults.append(Fault(a, kind, onset=onset, magnitude=mag, rate=rate, period=period,
                                duty=self.duty))
        force = rng.normal(0.0, self.wrench_force, size=3)
        sc = Scenario(
            name="draw",
            faults=tuple(faults),
            mass_scale=float(rng.uniform(*self.mass_scale)),
            payload=float(rng.uniform(*self.payload)),
            wrench=(float(force[0]), float(force[1]), float(force[2]), 0.0),
            noise_theta=float(rng.uniform(*self.noise_theta)),
            noise_theta_dot=float(rng.uniform(*self.noise_theta_dot)),
            seed=int(rng.integers(2**31)),
            meta={"family": self.name},
        )
        if self.fidelity is not None:
            sc = dataclasses.replace(sc, fidelity=self.draw_fidelity(rng))
        label = f"{self.name}-{content_hash(sc)}" if name is None else name
        return Scenario(name=label, faults=sc.faults, mass_scale=sc.mass_scale,
                        payload=sc.payload, wrench=sc.wrench, noise_theta=sc.noise_theta,
                        noise_theta_dot=sc.noise_theta_dot, seed=sc.seed,
                        fidelity=sc.fidelity, meta={"family": self.name})

    # ------------------------------------------------------------------ plain data
    def to_dict(self) -> dict[str, Any]:
        """Plain JSON data; ``ScenarioFamily.from_dict(f.to_dict()) == f``."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "fidelity" and v is None:
                continue  # ideal: the plain data of a family without a drive train
            if f.name == "magnitude":
                v = {k: list(r) for k, r in v.items()}
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ScenarioFamily:
        """A family from plain data; ``"family"`` is accepted as the name's key.

        :raises ScenarioError: naming the field, for unknown keys, wrong types, booleans,
            non-finite numbers, empty ranges, unknown kinds, n_faults outside 0..4.
        """
        if not isinstance(d, dict):
            raise ScenarioError(f"a scenario family must be a JSON object, got "
                                f"{type(d).__name__}")
        d = dict(d)
        if "family" in d:
            if "name" in d:
                raise ScenarioError("give the family's name once: 'family' or 'name'")
            d["name"] = d.pop("family")
        known = {f.name for f in fields(cls)}
        extra = set(d) - known
        if extra:
            raise ScenarioError(f"unknown scenario-family keys {sorted(extra)}; known: "
                                f"{sorted(known | {'family'})}")
        if "kinds" in d:
            k = d["kinds"]
            if isinstance(k, str) or not isinstance(k, (list, tuple)):
                raise ScenarioError(f"family field 'kinds' must be a list of fault kinds, "
                                    f"got {k!r}")
            d["kinds"] = tuple(k)
        if "magnitude" in d:
            m = d["magnitude"]
            if isinstance(m, (list, tuple, int, float)) and not isinstance(m, bool):
                kinds = d.get("kinds", TAXONOMY_KINDS)
                d["magnitude"] = {str(k): m for k in kinds if k in FAULT_KINDS}
            elif not isinstance(m, dict):
                raise ScenarioError(f"family field 'magnitude' must be [lo, hi] or map kinds "
                                    f"to [lo, hi], got {m!r}")
        return cls(**d)

    def __reduce__(self) -> tuple:
        """Pickle as plain data (a mapping proxy does not pickle)."""
        return (ScenarioFamily.from_dict, (self.to_dict(),))

    def __hash__(self) -> int:
        return hash(json.dumps(self.to_dict(), sort_keys=True))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ScenarioFamily) and self.to_dict() == other.to_dict()


DEFAULT_FAMILY = ScenarioFamily()
"""Today's random scenarios (``random_scenario``)."""


def resolve_family(spec: str | dict[str, Any] | ScenarioFamily) -> ScenarioFamily:
    """A family from ``"random"`` (the default family), a dict or a ScenarioFamily."""
    if isinstance(spec, ScenarioFamily):
        return spec
    if isinstance(spec, dict):
        return ScenarioFamily.from_dict(spec)
    if spec == "random":
        return DEFAULT_FAMILY
    raise ScenarioError(f"cannot make a scenario family from {spec!r}; give 'random' or a dict")


@dataclass(frozen=True)
class ScenarioPool:
    """A finite list of fixed scenarios, one drawn uniformly at every reset.

    What a training run on a fixed set of episodes needs (e.g. the benchmark suite's train
    split, built by the caller: the environment layer imports no benchmark code)::

        pool = ScenarioPool(tuple(e.scenario for e in suite.select(split="train")))
        gym.make("SchonfliesFTC-v0", scenario=pool)

    A draw consumes one ``rng.integers(len(scenarios))`` and returns the scenario as it is
    (its own name, noise seed and ``meta``), so a reward wrapper can key on its name.

    Domain randomisation of the drive train (docs/fidelity.md): with ``fidelity`` each draw
    then replaces the scenario's plant by one drawn from it, after the scenario's own draw
    (so ``fidelity=None`` draws exactly as before).

    :param scenarios: the scenarios (at least one).
    :param name: the pool's name (for ``repr`` and logs; the drawn scenarios keep theirs).
    :param fidelity: None (each scenario's own plant), a family-style fidelity spec (a level
        name, or a dict of the effects' parameters with numbers or [lo, hi] ranges, see
        :class:`ScenarioFamily`), or a list of them: a mixture, one component chosen
        uniformly per draw (``rng.integers``) and then drawn.
    """

    scenarios: tuple[Scenario, ...]
    name: str = "pool"
    fidelity: Any = None

    def __post_init__(self) -> None:
        sc = tuple(self.scenarios) if isinstance(self.scenarios, (list, tuple)) else None
        if not sc:
            raise ScenarioError("a ScenarioPool needs a non-empty list of Scenarios")
        bad = [type(s).__name__ for s in sc if not isinstance(s, Scenario)]
        if bad:
            raise ScenarioError(f"a ScenarioPool holds Scenario objects, got {bad[0]}")
        object.__setattr__(self, "scenarios", sc)
        fid = self.fidelity
        if isinstance(fid, (list, tuple)):
            if not fid:
                raise ScenarioError("ScenarioPool fidelity: a mixture needs at least one spec")
            fid = tuple(_fidelity_spec(f) for f in fid)
        elif fid is not None:
            fid = (_fidelity_spec(fid),)
        object.__setattr__(self, "fidelity", fid)

    def __len__(self) -> int:
        return len(self.scenarios)

    def draw(self, rng: np.random.Generator) -> Scenario:
        """One of the scenarios, uniformly from ``rng`` (then its plant, with ``fidelity``)."""
        return self.on_drawn_plant(self.scenarios[int(rng.integers(len(self.scenarios)))], rng)

    def on_drawn_plant(self, scenario: Scenario, rng: np.random.Generator) -> Scenario:
        """``scenario`` on a plant drawn from ``fidelity`` (the mixture's component, then
        its ranges); as it is without ``fidelity``.  What :meth:`draw` does after choosing
        the scenario, e.g. for validation episodes on the training plants' distribution."""
        if self.fidelity is None:
            return scenario
        mix = self.fidelity
        spec = mix[int(rng.integers(len(mix)))] if len(mix) > 1 else mix[0]
        return dataclasses.replace(scenario, fidelity=draw_fidelity(spec, rng))


__all__ = ["DEFAULT_FAMILY", "TAXONOMY_KINDS", "ScenarioFamily", "ScenarioPool",
           "content_hash", "draw_fidelity", "resolve_family"]
