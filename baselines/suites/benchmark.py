"""The versioned benchmark suite: scenario families × paths, seeded, split, tracked, as data.

``build_suite()`` generates the suite deterministically from integer seeds; the shipped
``suite_v1.json`` is its output, and :func:`load_suite` checks the file against the generator
(``tests/baselines/test_benchmark_suite.py`` regenerates it), so the suite cannot drift silently.

Factors (each episode is tagged with all of them):

* **family** — ``fault-free``; ``single`` (one fault kind alone, at 4 graded magnitude levels
  and 3 onsets); ``combo`` (two faults of the taxonomy, random ranges); ``paper`` (Eq. 44 on
  all four actuators at 1.5 s with the paper's uncertainty); ``uncertainty`` (no fault, 4
  mass-scale/payload levels); ``noise`` (no fault, 4 sensor-noise levels).
* **path** — three pick-and-place references over the ψ range (:data:`PATHS`), each inside
  ``WORKSPACE`` with cond(J_X diag(1,1,1,1/l4)) ≤ 9.6 (test; docs/geometry.md §Workspace).
* **split** — ``train`` (tuning), ``validation`` (model selection) and ``test`` (held out),
  drawn from disjoint generator seeds (:data:`SPLIT_SEED0`) and checked disjoint in content.
* **track** — ``recoverable`` / ``unrecoverable`` by :func:`schonflies_env.task.feasibility.
  feasibility` on the episode's own path (stuck actuators always unrecoverable).

Magnitude levels (:data:`LEVELS`) span each kind's feasible range: with τ_max (1 − margin) =
27 N m and |τ_req| ≤ 2.1 N m fault-free on these paths, a bias or intermittent offset up to
~25 N m, a loss of effectiveness up to ~0.92 and a drift up to ~25 N m over the remaining
time can be compensated; the top level sits near or beyond that edge on purpose, so the
feasibility rule, not the level, decides the track.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from schonflies_env.robot.errors import ScenarioError
from schonflies_env.robot.params import RobotParams, SimConfig
from schonflies_env.sim.families import ScenarioFamily
from schonflies_env.sim.scenario import PAPER_UNCERTAINTY, Scenario, named_scenario
from schonflies_env.task.feasibility import FEASIBILITY_MARGIN, feasibility
from schonflies_env.task.trajectory import TrajectoryConfig

SUITE_VERSION = "v1"
SUITE_FILE = Path(__file__).with_name(f"suite_{SUITE_VERSION}.json")

SPLITS = ("train", "validation", "test")
FAULT_FREE_FAMILIES = ("fault-free", "uncertainty", "noise")
"""The families without a fault (the chatter rule's and the FDI calibration's episodes)."""
SPLIT_SEED0 = {"train": 2_000_000, "validation": 3_000_000, "test": 4_000_000}
"""chosen: generator seeds of split s are SPLIT_SEED0[s] + i, i < 1,000,000: disjoint from
each other and from baselines/suites/heldout.py's ranges ([0, 100000), 500000+, 1000000+)."""

PER_CELL = {"train": 1, "validation": 1, "test": 2}
"""chosen: episodes per (family cell, path) and split; 2 in the test split so that it holds
>= 300 recoverable episodes (test), 1 elsewhere (tuning budgets are per episode)."""

PATHS: dict[str, TrajectoryConfig] = {
    "paper": TrajectoryConfig(),
    "high-psi": TrajectoryConfig(psi_start=0.9, psi_end=1.15),
    "low-psi": TrajectoryConfig(psi_start=0.72, psi_end=0.95, y0=0.03, z0=0.76),
}
"""chosen: the default path (ψ 0.75→1.05, cond 7.5-8.5), a path on the upper ψ range
(ψ 0.9→1.15, cond 6.0-7.0; a path to ψ = 1.2 would touch the workspace edge: 1.15 keeps
0.05 rad inside WORKSPACE) and
one on the lower range, off the y = 0 plane and 2 cm higher (ψ 0.72→0.95, y = 0.03 m,
z 0.71-0.76 m, cond 8.1-9.6): every ψ of WORKSPACE's [0.7, 1.2] is covered, all three
well conditioned (measured, test_paths_inside_workspace_and_well_conditioned)."""

KINDS = ("bias", "loss_of_effectiveness", "stuck", "drift", "intermittent")
LEVELS: dict[str, tuple[float, ...]] = {
    "bias": (2.5, 7.5, 15.0, 24.0),
    "loss_of_effectiveness": (0.2, 0.4, 0.6, 0.9),
    "stuck": (0.5, 1.5, 3.0, 6.0),
    "drift": (1.0, 3.0, 6.0, 10.0),
    "intermittent": (2.5, 7.5, 15.0, 24.0),
}
"""chosen: 4 graded |magnitude| levels per kind, drawn ±10 % around the level (random sign
except for loss of effectiveness): 0.1, 0.3, 0.6 and ~0.95 of the ~25 N m offset the
actuators can cancel (bias, intermittent); lost fractions up to 0.9 of the ~0.92 limit; drift
slopes whose offset after the latest onset's remaining 1.25 s to 2.75 s spans 1-27 N m;
stuck torques around the 1-2 N m gravity torques and beyond (all unrecoverable anyway)."""
LEVEL_SPREAD = 0.1
"""chosen: ±10 % around a level: distinct episodes per cell, levels never overlap."""

ONSETS = (0.75, 1.5, 2.25)
"""chosen: early, the paper's T_f = 1.5 s, and late in the 3 s motion (0.25 s dwell first)."""
ONSET_SPREAD = 0.1
"""chosen: ±0.1 s around each onset."""

UNCERTAINTY_LEVELS = ((1.0, 0.0), (0.9, 0.0), (PAPER_UNCERTAINTY["mass_scale"],
                                               PAPER_UNCERTAINTY["payload"]), (1.1, 0.2))
"""chosen: (mass_scale, payload [kg]): exact model, -10 % masses, the paper's +5 %/0.1 kg,
and the corner of RANDOM_RANGES (+10 %, 0.2 kg)."""
NOISE_LEVELS = ((0.0, 0.0), (1e-5, 1e-3), (2e-5, 2e-3), (5e-5, 5e-3))
"""chosen: (σ_θ [rad], σ_θ̇ [rad/s]): none, half and the top of RANDOM_RANGES (~16-bit
encoder), and 2.5x beyond it (a coarse encoder) to show the loss of accuracy with noise."""
N_COMBO = {"train": 8, "validation": 8, "test": 16}
"""chosen: two-fault episodes per path and split (default ranges of every taxonomy kind)."""

ROUND = 9
"""Digits kept of the feasibility peak ratios in the file (the verdict is computed exactly;
9 digits compare across machines whose exp/libm may differ in the last ulp)."""


@dataclass(frozen=True)
class SuiteEpisode:
    """One episode of the suite with its tags.

    :param id: ``"v1-<split>-<index>"``.
    :param family: fault-free / single / combo / paper / uncertainty / noise.
    :param kind: the fault kind (single), ``"a+b"`` (combo), ``"paper"``, or ``"none"``.
    :param level: graded level 1..4 (single, uncertainty, noise), else None.
    :param magnitude: the level's nominal |magnitude| (single), else None.
    :param onset: the nominal onset [s] (single), else None.
    :param path: key of :data:`PATHS`.
    :param track: ``"recoverable"`` or ``"unrecoverable"`` (the feasibility rule).
    :param seed: generator seed the scenario was drawn from.
    :param scenario: the scenario (its noise seed inside).
    :param feasibility: the rule's verdict, ``Feasibility.to_dict()``.
    """

    id: str
    split: str
    family: str
    kind: str
    level: int | None
    magnitude: float | None
    onset: float | None
    path: str
    track: str
    seed: int
    scenario: Scenario
    feasibility: dict[str, Any] = field(compare=False)

    @property
    def trajectory(self) -> TrajectoryConfig:
        return PATHS[self.path]

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["scenario"] = self.scenario.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SuiteEpisode:
        d = dict(d)
        d["scenario"] = Scenario.from_dict(d["scenario"])
        return cls(**d)


def group_of(ep: SuiteEpisode) -> str:
    """The fault-kind group of an episode in the per-kind tables: its fault kind, ``combo``
    for two faults, ``paper`` for Eq. 44, ``none`` for fault-free/uncertainty/noise."""
    return "combo" if ep.family == "combo" else ep.kind


@dataclass(frozen=True)
class Suite:
    """The episodes of one suite version, with the queries a runner needs."""

    version: str
    episodes: tuple[SuiteEpisode, ...]

    def select(self, split: str | None = None, track: str | None = None,
               family: str | None = None, path: str | None = None) -> list[SuiteEpisode]:
        """Episodes matching every given tag."""
        return [e for e in self.episodes if (split is None or e.split == split)
                and (track is None or e.track == track) and (family is None or
                                                             e.family == family)
                and (path is None or e.path == path)]

    def by_path(self, split: str, track: str | None = None) -> dict[str, list[SuiteEpisode]]:
        """Episodes of a split grouped by path (a rollout batch shares one trajectory)."""
        out: dict[str, list[SuiteEpisode]] = {}
        for e in self.select(split=split, track=track):
            out.setdefault(e.path, []).append(e)
        return out

    def counts(self) -> dict[str, dict[str, dict[str, int]]]:
        """split -> track -> family -> number of episodes."""
        out: dict[str, dict[str, dict[str, int]]] = {}
        for e in self.episodes:
            d = out.setdefault(e.split, {}).setdefault(e.track, {})
            d[e.family] = d.get(e.family, 0) + 1
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": self.version,
            "margin": FEASIBILITY_MARGIN,
            "sim": asdict(SimConfig()),
            "paths": {k: asdict(v) for k, v in PATHS.items()},
            "episodes": [e.to_dict() for e in self.episodes],
        }


def _level_family(kind: str, level: float, onset: float, sign: float) -> ScenarioFamily:
    lo, hi = level * (1 - LEVEL_SPREAD), level * (1 + LEVEL_SPREAD)
    if kind == "loss_of_effectiveness":
        lo, hi = min(lo, 1.0), min(hi, 1.0)
    elif sign < 0:
        lo, hi = -hi, -lo
    return ScenarioFamily(name=f"single-{kind}", kinds=(kind,), n_faults=(1, 1),
                          magnitude={kind: (lo, hi)},
                          onset=(onset - ONSET_SPREAD, onset + ONSET_SPREAD))


def _point(name: str, ms: float, pl: float, nt: float, ntd: float) -> ScenarioFamily:
    return ScenarioFamily(name=name, n_faults=(0, 0), mass_scale=(ms, ms), payload=(pl, pl),
                          noise_theta=(nt, nt), noise_theta_dot=(ntd, ntd))


def _cells(split: str) -> list[tuple[dict[str, Any], ScenarioFamily | None]]:
    """(tags, family) per episode of a split, in a fixed order; None family: Eq. 44."""
    out: list[tuple[dict[str, Any], ScenarioFamily | None]] = []
    n = PER_CELL[split]
    for path in PATHS:
        for _ in range(n):
            out.append(({"family": "fault-free", "kind": "none", "path": path},
                        ScenarioFamily(name="fault-free", n_faults=(0, 0))))
        for kind in KINDS:
            for li, level in enumerate(LEVELS[kind]):
                for onset in ONSETS:
                    for j in range(n):
                        sign = 1.0 if j % 2 == 0 else -1.0
                        if split != "test":
                            sign = 1.0 if (li + ONSETS.index(onset)) % 2 == 0 else -1.0
                        out.append(({"family": "single", "kind": kind, "level": li + 1,
                                     "magnitude": level, "onset": onset, "path": path},
                                    _level_family(kind, level, onset, sign)))
        for _ in range(N_COMBO[split]):
            out.append(({"family": "combo", "path": path},
                        ScenarioFamily(name="combo", n_faults=(2, 2))))
        for li, (ms, pl) in enumerate(UNCERTAINTY_LEVELS):
            for _ in range(n):
                out.append(({"family": "uncertainty", "kind": "none", "level": li + 1,
                             "path": path}, _point(f"uncertainty-{li + 1}", ms, pl, 0, 0)))
        for li, (nt, ntd) in enumerate(NOISE_LEVELS):
            for _ in range(n):
                out.append(({"family": "noise", "kind": "none", "level": li + 1, "path": path},
                             _point(f"noise-{li + 1}", 1.0, 0.0, nt, ntd)))
        if split == "test":
            out.append(({"family": "paper", "kind": "paper", "path": path}, None))
    return out


def _verdict(sc: Scenario, path: str, nominal: RobotParams, sim: SimConfig) -> dict[str, Any]:
    d = feasibility(sc, nominal, PATHS[path], sim).to_dict()
    d["peak_ratio"] = [r if isinstance(r, str) else round(r, ROUND) for r in d["peak_ratio"]]
    if d["first_infeasible_time"] is not None:
        d["first_infeasible_time"] = round(d["first_infeasible_time"], ROUND)
    return d


def _episode(version: str, split: str, i: int, tags: dict[str, Any],
             fam: ScenarioFamily | None, seed: int, nominal: RobotParams,
             sim: SimConfig) -> SuiteEpisode:
    """Episode ``i`` of a split's cells, drawn from ``seed``, with its track."""
    path = tags["path"]
    if fam is None:
        base = named_scenario("paper")
        sc = Scenario(name=f"paper-{path}", faults=base.faults,
                      mass_scale=base.mass_scale, payload=base.payload, seed=seed)
    else:
        sc = fam.draw(np.random.default_rng(seed))
    if tags["family"] == "combo":
        tags = dict(tags, kind="+".join(f.kind for f in sc.faults))
    v = _verdict(sc, path, nominal, sim)
    return SuiteEpisode(
        id=f"{version}-{split}-{i:04d}", split=split, family=tags["family"],
        kind=tags["kind"], level=tags.get("level"), magnitude=tags.get("magnitude"),
        onset=tags.get("onset"), path=path,
        track="recoverable" if v["recoverable"] else "unrecoverable",
        seed=seed, scenario=sc, feasibility=v)


# the scored subsets: the benchmark, the engine's chunk command and the robustness track
QUICK_STRIDE = {"recoverable": 6, "unrecoverable": 4}
"""chosen: --quick keeps every 6th recoverable / 4th unrecoverable test episode of one path."""
QUICK_PATH = "paper"

def scored_episodes(suite: Suite, quick: bool = False) -> list[SuiteEpisode]:
    """The scored episodes: the whole test split, or the --quick subset."""
    eps = suite.select(split="test")
    if not quick:
        return eps
    out = []
    for track, stride in QUICK_STRIDE.items():
        out += suite.select(split="test", track=track, path=QUICK_PATH)[::stride]
    return out


def build_suite(version: str = SUITE_VERSION) -> Suite:
    """The suite, deterministically from the seeds (nothing else is random)."""
    if version != SUITE_VERSION:
        raise ValueError(f"this code builds suite {SUITE_VERSION}, not {version!r}")
    nominal, sim = RobotParams(), SimConfig()
    return Suite(version, tuple(
        _episode(version, split, i, tags, fam, SPLIT_SEED0[split] + i, nominal, sim)
        for split in SPLITS for i, (tags, fam) in enumerate(_cells(split))))


def fresh_draw(like: str, seed0: int, families: tuple[str, ...]) -> list[SuiteEpisode]:
    """The cells of split ``like`` whose family is in ``families``, drawn afresh from the
    seeds ``seed0`` + cell index (a split's cells with new random draws: the sampling
    spread of a statistic over a split, measured without reading any split's episodes);
    ids ``fresh<seed0>-<split>-<index>``."""
    if like not in SPLITS:
        raise ValueError(f"unknown split {like!r}; known: {', '.join(SPLITS)}")
    if any(0 <= seed0 - s0 < 1_000_000 for s0 in SPLIT_SEED0.values()):
        raise ValueError(f"seed0 {seed0} falls in a split's seed range {SPLIT_SEED0}")
    nominal, sim = RobotParams(), SimConfig()
    return [_episode(f"fresh{seed0}", like, i, tags, fam, seed0 + i, nominal, sim)
            for i, (tags, fam) in enumerate(_cells(like)) if tags["family"] in families]


def _canonical(d: Any) -> Any:
    return json.loads(json.dumps(d, sort_keys=True))


def write_suite(path: str | Path = SUITE_FILE, suite: Suite | None = None) -> Path:
    """Write the suite's JSON (compact, one episode per line; sorted keys)."""
    suite = suite or build_suite()
    d = suite.to_dict()
    eps = d.pop("episodes")
    head = json.dumps(d, sort_keys=True)[:-1]
    lines = ",\n".join(json.dumps(e, sort_keys=True, separators=(",", ":")) for e in eps)
    p = Path(path)
    p.write_text(f'{head}, "episodes": [\n{lines}\n]}}\n')
    return p


def _close(a: Any, b: Any) -> bool:
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=1e-8, abs_tol=1e-12)
    return a == b


def check_suite(data: dict[str, Any], generated: Suite | None = None) -> None:
    """Raise ScenarioError unless the file's data equal the generator's output: scenarios,
    tags and tracks exactly, the feasibility numbers to 1e-8 relative."""
    gen = _canonical((generated or build_suite(data.get("version", SUITE_VERSION))).to_dict())
    got = _canonical(data)
    for key in ("version", "margin", "sim", "paths"):
        if got.get(key) != gen[key]:
            raise ScenarioError(f"suite file's {key!r} differs from the generator: "
                                f"{got.get(key)!r} != {gen[key]!r}")
    ge, fe = gen["episodes"], got.get("episodes", [])
    if len(ge) != len(fe):
        raise ScenarioError(f"suite file has {len(fe)} episodes, the generator {len(ge)}")
    for a, b in zip(fe, ge, strict=True):
        fa, fb = a.pop("feasibility", None), b.pop("feasibility")
        if a != b or not _close(fa, fb):
            raise ScenarioError(f"suite episode {b['id']} differs from the generator")


def suite_sha256(path: str | Path = SUITE_FILE) -> str:
    """SHA-256 of the suite file as shipped (the records' provenance)."""
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


_VERIFIED: set[str] = set()
"""SHA-256 of the suite files this process has verified: the check is a function of the
file's bytes (and of this code), so a file is rebuilt and compared once per process."""


def load_suite(path: str | Path = SUITE_FILE, check: bool = True) -> Suite:
    """The suite from its JSON file; with ``check`` (default) verified against
    :func:`build_suite` first (a few seconds, once per process and file content)."""
    import hashlib

    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"suite file {p} does not exist")
    raw = p.read_bytes()
    data = json.loads(raw)
    if check and (digest := hashlib.sha256(raw).hexdigest()) not in _VERIFIED:
        check_suite(data)
        _VERIFIED.add(digest)
    if data.get("version") != SUITE_VERSION:
        raise ScenarioError(f"suite file is version {data.get('version')!r}, this code reads "
                            f"{SUITE_VERSION}")
    return Suite(data["version"], tuple(SuiteEpisode.from_dict(e) for e in data["episodes"]))


def main(argv: list[str] | None = None) -> int:
    """``python -m baselines.suites.benchmark [--write]``: print the counts; --write rewrites
    the shipped file from the generator."""
    import argparse

    ap = argparse.ArgumentParser(description=main.__doc__)
    ap.add_argument("--write", action="store_true", help="rewrite suite_v1.json")
    args = ap.parse_args(argv)
    suite = build_suite()
    if args.write:
        print(f"wrote {write_suite(SUITE_FILE, suite)}")
    print(json.dumps(suite.counts(), indent=1, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["FAULT_FREE_FAMILIES", "PATHS", "SPLITS", "SUITE_FILE", "SUITE_VERSION", "Suite",
           "SuiteEpisode", "build_suite", "check_suite", "fresh_draw", "load_suite",
           "scored_episodes", "write_suite"]
