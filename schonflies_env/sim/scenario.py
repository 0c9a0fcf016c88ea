"""Scenarios: faults + uncertainty + noise + seed, as plain data that round-trips through JSON.

Named scenarios:

* ``"paper"`` — Eq. 44 on all actuators at T_f = 1.5 s, with the model uncertainty below.
* ``"paper_nofault"`` — the same plant without the fault (the paper shows no such run).
* ``"paper_noisy"`` — the paper scenario with encoder-level sensor noise (:data:`PAPER_NOISE`).
* ``"nominal"`` — plant equal to the nominal model, no fault, no noise.

:func:`random_scenario` draws faults of the taxonomy, uncertainty and noise from a
generator (the environment passes its ``np_random``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from schonflies_env.robot import validation as V
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import RobotParams
from schonflies_env.sim.faults import FAULT_KINDS, Fault, paper_faults
from schonflies_env.sim.fidelity import IDEAL, Fidelity, resolve_fidelity

MAX_NAME = 200
"""chosen: a scenario name is a label, at most 200 characters."""
MAX_FILE_BYTES = 1_000_000
"""chosen: a scenario file is a few hundred bytes; 1 MB is surely not one."""

PAPER_UNCERTAINTY = {"mass_scale": 1.05, "payload": 0.1}
"""chosen: the paper has uncertainty (CTC "is unable to deal with uncertainties") but gives
no sigma; +5 % on every mass and a 0.1 kg payload (+20 % of m_e) make the plant differ from
the nominal model by a realistic identification error."""

PAPER_NOISE = {"noise_theta": 1e-5, "noise_theta_dot": 1e-3}
"""chosen: the sensor noise of the paper comparison's noisy FDI runs and of the fair tuning
(controllers.params.TuningParams: half the top of RANDOM_RANGES), rad and rad/s; the noise
stream is seeded from the environment's np_random."""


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
    :param fidelity: the drive train (:mod:`schonflies_env.sim.fidelity`): a level name
        ("ideal", "industrial", "worn"), a dict of the effects' parameters or a Fidelity;
        default ideal (the rigid plant).
    """

    name: str = "custom"
    faults: tuple[Fault, ...] = ()
    mass_scale: float = 1.0
    payload: float = 0.0
    wrench: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    noise_theta: float = 0.0
    noise_theta_dot: float = 0.0
    seed: int | None = None
    fidelity: Fidelity = IDEAL
    meta: dict = field(default_factory=dict, compare=False, hash=False)

    def __post_init__(self) -> None:
        err, set_ = ScenarioError, object.__setattr__
        set_(self, "name", V.text(self.name, "scenario name", MAX_NAME, err))
        if not isinstance(self.faults, (tuple, list)):
            raise ScenarioError(f"faults must be a list of Fault objects, got "
                                f"{type(self.faults).__name__}")
        set_(self, "faults", tuple(self.faults))
        if len(self.faults) > 4:
            raise ScenarioError(f"at most one fault per actuator (4), got {len(self.faults)}")
        for f in self.faults:
            if not isinstance(f, Fault):
                raise ScenarioError(f"faults must be Fault objects, got {type(f).__name__}")
        acts = [f.actuator for f in self.faults]
        if len(set(acts)) != len(acts):
            raise ScenarioError(f"at most one fault per actuator, got actuators "
                                f"{[f.label for f in self.faults]}")
        w = self.wrench
        if isinstance(w, np.ndarray):
            w = w.tolist()
        if not isinstance(w, (tuple, list)) or len(w) != 4:
            raise ScenarioError(f"wrench must be a list of 4 numbers [F_x, F_y, F_z, M_y], "
                                f"got {w!r:.80}")
        set_(self, "wrench", tuple(V.bounded(v, f"wrench[{i}]", "force" if i < 3 else "moment",
                                             err) for i, v in enumerate(w)))
        for name in ("mass_scale", "payload", "noise_theta", "noise_theta_dot"):
            set_(self, name, V.bounded(getattr(self, name), name, name, err))
        set_(self, "seed", V.seed(self.seed, "scenario seed", err))
        set_(self, "fidelity", resolve_fidelity(self.fidelity))

    def plant_params(self, nominal: RobotParams) -> RobotParams:
        """The true robot of this scenario."""
        return nominal.perturbed(self.mass_scale, self.payload)

    @property
    def has_noise(self) -> bool:
        return self.noise_theta > 0.0 or self.noise_theta_dot > 0.0

    # Plain data.
    def to_dict(self) -> dict:
        """Plain data; ``fidelity`` only when it is not ideal (so an ideal scenario's dict,
        and every name and hash made from it, is what it was before the drive train)."""
        out = {
            "name": self.name,
            "faults": [f.to_dict() for f in self.faults],
            "mass_scale": self.mass_scale,
            "payload": self.payload,
            "wrench": list(self.wrench),
            "noise_theta": self.noise_theta,
            "noise_theta_dot": self.noise_theta_dot,
            "seed": self.seed,
        }
        if not self.fidelity.is_ideal:
            out["fidelity"] = self.fidelity.to_dict()
        return out

    @classmethod
    def from_dict(cls, d: object) -> Scenario:
        """A scenario from a JSON object; every malformed input is a ScenarioError that
        names the field and the rule."""
        if not isinstance(d, dict):
            raise ScenarioError(f"a scenario must be a JSON object, got {type(d).__name__}")
        known = ("name", "faults", "mass_scale", "payload", "wrench", "noise_theta",
                 "noise_theta_dot", "seed", "fidelity")
        extra = [k for k in d if k not in known]
        if extra:
            raise ScenarioError(f"unknown scenario keys {sorted(map(str, extra))}; "
                                f"known: {sorted(known)}")
        fl = d.get("faults", [])
        if not isinstance(fl, list):
            raise ScenarioError(f"faults must be a list of fault objects, got "
                                f"{type(fl).__name__}")
        faults = tuple(Fault.from_dict(fd, f"faults[{i}]") for i, fd in enumerate(fl))
        kw = {k: v for k, v in d.items() if k != "faults"}
        return cls(faults=faults, **kw)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)

    @classmethod
    def from_json(cls, text: str | bytes) -> Scenario:
        """A scenario from JSON text (bytes are decoded as UTF-8)."""
        if isinstance(text, (bytes, bytearray)):
            try:
                text = bytes(text).decode("utf-8")
            except UnicodeDecodeError as exc:
                raise ScenarioError(f"scenario is not valid UTF-8: {exc}") from None
        if not isinstance(text, str):
            raise ScenarioError(f"scenario JSON must be text, got {type(text).__name__}")
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"scenario is not valid JSON: {exc}") from None
        except RecursionError:
            raise ScenarioError("scenario JSON is nested too deeply") from None
        except ValueError as exc:  # e.g. an integer literal beyond Python's digit limit
            raise ScenarioError(f"scenario JSON holds an unreadable value: {exc}") from None
        return cls.from_dict(d)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(self.to_json() + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path: str | Path) -> Scenario:
        """A scenario from a UTF-8 JSON file (at most MAX_FILE_BYTES)."""
        shown = str(path) if len(str(path)) <= 120 else str(path)[:60] + "..." + str(path)[-40:]
        try:
            p = Path(path)
            if p.stat().st_size > MAX_FILE_BYTES:
                raise ScenarioError(f"scenario file {shown} is larger than "
                                    f"{MAX_FILE_BYTES} bytes")
            data = p.read_bytes()
        except FileNotFoundError:
            raise ScenarioError(f"scenario file {shown} does not exist") from None
        except (OSError, ValueError) as exc:  # a directory, too long a name, a NUL byte
            msg = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise ScenarioError(f"cannot read scenario file {shown}: {msg}") from None
        try:
            return cls.from_json(data)
        except ScenarioError as exc:
            raise ScenarioError(f"scenario file {shown}: {exc}") from None


def named_scenario(name: str) -> Scenario:
    """``"paper"``, ``"paper_nofault"``, ``"paper_noisy"`` or ``"nominal"``."""
    if name == "paper":
        return Scenario(name="paper", faults=paper_faults(), **PAPER_UNCERTAINTY)
    if name == "paper_noisy":
        return Scenario(name="paper_noisy", faults=paper_faults(), **PAPER_UNCERTAINTY,
                        **PAPER_NOISE)
    if name == "paper_nofault":
        return Scenario(name="paper_nofault", **PAPER_UNCERTAINTY)
    if name == "nominal":
        return Scenario(name="nominal")
    raise ScenarioError(
        f"unknown scenario {name!r:.80}; named scenarios: paper, paper_nofault, paper_noisy, "
        "nominal, random "
        "(random needs a generator: random_scenario), or a path to a JSON scenario file"
    )


NAMED_SCENARIOS = ("paper", "paper_nofault", "paper_noisy", "nominal", "random")
"""The names a scenario spec may give ("random" draws from a generator)."""

ScenarioSpec = str | Path | dict | Scenario


def resolve_scenario(spec: ScenarioSpec, rng: np.random.Generator | None = None) -> Scenario:
    """The one scenario resolution: a Scenario from a name (``"random"`` draws from
    ``rng``, a fixed generator when None), a JSON file path, a dict, or a Scenario.

    :raises ScenarioError: unknown name, missing or malformed file or dict, another type.
    """
    if isinstance(spec, Scenario):
        return spec
    if isinstance(spec, dict):
        return Scenario.from_dict(spec)
    if isinstance(spec, str) and spec == "random":
        return random_scenario(np.random.default_rng(0) if rng is None else rng)
    if isinstance(spec, Path) or (isinstance(spec, str) and spec.endswith(".json")):
        return Scenario.load(spec)
    if isinstance(spec, str):
        return named_scenario(spec)
    raise ScenarioError(f"a scenario is a name ({', '.join(NAMED_SCENARIOS)}), a JSON file "
                        f"path, a dict or a Scenario, got {type(spec).__name__}")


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
