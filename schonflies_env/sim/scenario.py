"""Scenarios: faults + uncertainty + noise + seed, as plain data that round-trips through JSON.

Named scenarios:

* ``"paper"`` — Eq. 44 on all actuators at T_f = 1.5 s, with the model uncertainty below.
* ``"paper_nofault"`` — the same plant without the fault (the paper shows no such run).
* ``"nominal"`` — plant equal to the nominal model, no fault, no noise.

:func:`random_scenario` draws faults of the taxonomy, uncertainty and noise from a
generator (the environment passes its ``np_random``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import RobotParams
from schonflies_env.sim.faults import FAULT_KINDS, Fault, paper_faults

PAPER_UNCERTAINTY = {"mass_scale": 1.05, "payload": 0.1}
"""chosen: the paper has uncertainty (CTC "is unable to deal with uncertainties") but gives
no sigma; +5 % on every mass and a 0.1 kg payload (+20 % of m_e) make the plant differ from
the nominal model by a realistic identification error."""


@dataclass(frozen=True)
class Scenario:
    """Everything that makes one episode's plant differ from the nominal model.

    :param faults: at most one :class:`Fault` per actuator.
    :param mass_scale: factor on every mass and inertia of the plant (uncertainty sigma).
    :param payload: extra mass on the platform [kg].
    :param wrench: constant external wrench [F_x, F_y, F_z, M_y] on the platform [N, N m].
    :param noise_theta: standard deviation of the joint-angle measurement noise [rad].
    :param noise_theta_dot: standard deviation of the joint-rate measurement noise [rad/s].
    :param seed: seed of the noise stream, or None (the environment's seed then decides).
    """

    name: str = "custom"
    faults: tuple[Fault, ...] = ()
    mass_scale: float = 1.0
    payload: float = 0.0
    wrench: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    noise_theta: float = 0.0
    noise_theta_dot: float = 0.0
    seed: int | None = None
    meta: dict = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "faults", tuple(self.faults))
        object.__setattr__(self, "wrench", tuple(float(v) for v in self.wrench))
        if len(self.wrench) != 4 or not all(math.isfinite(v) for v in self.wrench):
            raise ScenarioError(f"wrench must be 4 finite numbers, got {self.wrench}")
        for f in self.faults:
            if not isinstance(f, Fault):
                raise ScenarioError(f"faults must be Fault objects, got {type(f).__name__}")
        acts = [f.actuator for f in self.faults]
        if len(set(acts)) != len(acts):
            raise ScenarioError(f"at most one fault per actuator, got actuators {acts}")
        for name in ("mass_scale", "payload", "noise_theta", "noise_theta_dot"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ScenarioError(f"{name} must be a finite number, got {v!r}")
            if v < 0.0:
                raise ScenarioError(f"{name} must be >= 0, got {v}")
        if self.mass_scale <= 0.0:
            raise ScenarioError(f"mass_scale must be > 0, got {self.mass_scale}")
        if self.seed is not None and (isinstance(self.seed, bool) or int(self.seed) != self.seed):
            raise ScenarioError(f"seed must be an integer or None, got {self.seed!r}")

    def plant_params(self, nominal: RobotParams) -> RobotParams:
        """The true robot of this scenario."""
        return nominal.perturbed(self.mass_scale, self.payload)

    @property
    def has_noise(self) -> bool:
        return self.noise_theta > 0.0 or self.noise_theta_dot > 0.0

    # Plain data.
    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "faults": [f.to_dict() for f in self.faults],
            "mass_scale": self.mass_scale,
            "payload": self.payload,
            "wrench": list(self.wrench),
            "noise_theta": self.noise_theta,
            "noise_theta_dot": self.noise_theta_dot,
            "seed": self.seed,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Scenario:
        if not isinstance(d, dict):
            raise ScenarioError(f"a scenario must be a JSON object, got {type(d).__name__}")
        known = {"name", "faults", "mass_scale", "payload", "wrench", "noise_theta",
                 "noise_theta_dot", "seed"}
        extra = set(d) - known
        if extra:
            raise ScenarioError(f"unknown scenario keys {sorted(extra)}; known: {sorted(known)}")
        faults = []
        for fd in d.get("faults", []):
            if not isinstance(fd, dict):
                raise ScenarioError(f"a fault must be an object, got {fd!r}")
            try:
                faults.append(Fault(**fd))
            except TypeError as exc:
                raise ScenarioError(f"bad fault {fd}: {exc}") from exc
        kw = {k: v for k, v in d.items() if k != "faults"}
        return cls(faults=tuple(faults), **kw)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> Scenario:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"scenario is not valid JSON: {exc}") from exc
        return cls.from_dict(d)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        p = Path(path)
        if not p.is_file():
            raise ScenarioError(f"scenario file {p} does not exist")
        return cls.from_json(p.read_text())


def named_scenario(name: str) -> Scenario:
    """``"paper"``, ``"paper_nofault"`` or ``"nominal"``."""
    if name == "paper":
        return Scenario(name="paper", faults=paper_faults(), **PAPER_UNCERTAINTY)
    if name == "paper_nofault":
        return Scenario(name="paper_nofault", **PAPER_UNCERTAINTY)
    if name == "nominal":
        return Scenario(name="nominal")
    raise ScenarioError(
        f"unknown scenario {name!r}; named scenarios: paper, paper_nofault, nominal, random "
        "(random needs a generator: random_scenario), or a path to a JSON scenario file"
    )


NAMED_SCENARIOS = ("paper", "paper_nofault", "nominal")


def resolve_scenario(spec: str | Path | dict | Scenario) -> Scenario:
    """A Scenario from a name, a JSON file path, a dict, or a Scenario."""
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, dict):
        return Scenario.from_dict(spec)
    if isinstance(spec, Path) or (isinstance(spec, str) and spec.endswith(".json")):
        return Scenario.load(spec)
    if isinstance(spec, str):
        return named_scenario(spec)
    raise ScenarioError(f"cannot make a scenario from {type(spec).__name__}")


# Ranges of random scenarios (chosen: each with a reason, docs/model.md).
RANDOM_RANGES = {
    "n_faults": (0, 2),  # healthy episodes included, up to two faulty actuators
    "onset": (0.5, 2.5),  # s: inside the 3.5 s motion
    "bias": (-8.0, 8.0),  # N m: up to ~5x the gravity torques
    "loss_of_effectiveness": (0.1, 0.6),
    "stuck": (-3.0, 3.0),  # N m: near the gravity torques
    "drift": (-6.0, 6.0),  # N m / s
    "intermittent": (-8.0, 8.0),  # N m
    "rate": (0.0, 30.0),  # 1/s (0 = abrupt)
    "mass_scale": (0.9, 1.1),
    "payload": (0.0, 0.2),  # kg
    "wrench_force": 1.0,  # N, std
    "noise_theta": (0.0, 2e-5),  # rad: ~16-bit encoder
    "noise_theta_dot": (0.0, 2e-3),  # rad/s
}


def random_scenario(rng: np.random.Generator, name: str = "random") -> Scenario:
    """Faults of the taxonomy (not the paper's), uncertainty and noise drawn from ``rng``."""
    r = RANDOM_RANGES
    n_faults = int(rng.integers(r["n_faults"][0], r["n_faults"][1] + 1))
    acts = rng.permutation(4)[:n_faults]
    kinds = [k for k in FAULT_KINDS if k != "paper"]
    faults = []
    for a in sorted(int(x) for x in acts):
        kind = kinds[int(rng.integers(len(kinds)))]
        onset = float(rng.uniform(*r["onset"]))
        mag = float(rng.uniform(*r[kind]))
        rate = float(rng.uniform(*r["rate"]))
        period = float(rng.uniform(0.05, 0.3))
        faults.append(Fault(a, kind, onset=onset, magnitude=mag, rate=rate, period=period,
                            duty=0.5))
    force = rng.normal(0.0, r["wrench_force"], size=3)
    return Scenario(
        name=name,
        faults=tuple(faults),
        mass_scale=float(rng.uniform(*r["mass_scale"])),
        payload=float(rng.uniform(*r["payload"])),
        wrench=(float(force[0]), float(force[1]), float(force[2]), 0.0),
        noise_theta=float(rng.uniform(*r["noise_theta"])),
        noise_theta_dot=float(rng.uniform(*r["noise_theta_dot"])),
        seed=int(rng.integers(2**31)),
    )
