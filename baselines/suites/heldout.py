"""Seeded scenario suites for residual RL: training, validation and the held-out test suite.

Every random scenario of the project is :func:`schonflies_env.sim.scenario.random_scenario`
drawn from a NumPy generator; a generator is fixed by its integer seed.  The three uses
draw from three disjoint ranges of generator seeds:

=============  ==============================  =========================================
use            generator seeds                 who draws
=============  ==============================  =========================================
training       ``[0, TRAIN_SEED_END)``         the environment's ``np_random``, seeded by
                                               SB3 with ``seed + rank`` at the first reset
                                               of sub-environment ``rank``; every later
                                               episode continues that stream
validation     ``VALIDATION_SEED0 + i``        the evaluation callback of ``train.py``
               (i < ``VALIDATION_MAX``)        (model selection, learning curves)
held-out test  ``HELDOUT_SEED0 + i``           ``python -m baselines.score`` only
=============  ==============================  =========================================

How disjointness is guaranteed:

* ``train.py`` refuses a seed whose sub-environment seeds ``seed .. seed + n_envs - 1``
  leave ``[0, TRAIN_SEED_END)`` (:func:`check_training_seed`), so no training stream
  starts from a validation or held-out generator seed (``np_random`` seeded with s is
  ``default_rng(s)``, the very generator a suite entry with seed s uses).
* A later training episode is a later draw of a PCG64 stream; it could equal a suite
  scenario only if two SeedSequence-hashed streams overlapped, which they do not in
  practice (and ``tests/baselines/test_score.py`` checks the first episodes of the training
  streams of seeds 0-3 against the whole suite).
* The paper scenario (Eq. 44 on all four actuators) is in the held-out suite but can
  never be a training episode: ``random_scenario`` draws the taxonomy's other kinds only.
* ``train.py`` trains on ``scenario="random"`` or on the benchmark suite's recoverable train
  split (``"suite-train-recoverable"``, validated on the suite's validation split).  The
  suite draws its splits from generator seeds ``SPLIT_SEED0`` = 2,000,000+ (train),
  3,000,000+ (validation), 4,000,000+ (test), each below a million entries, so none is a
  held-out seed; its paper-family episodes sit in the test split only
  (``tests/baselines/test_score.py`` checks both).  Either way the held-out suite is unseen
  (:data:`HELD_OUT_FROM`).
"""

from __future__ import annotations

import numpy as np

from baselines.suites.benchmark import SuiteEpisode
from schonflies_env.sim.scenario import Scenario, named_scenario, random_scenario

TRAIN_SEED_END = 100_000
"""Training generator seeds are ``[0, TRAIN_SEED_END)`` (chosen: far more than any run
needs, far below the suites' seeds)."""
VALIDATION_SEED0 = 500_000
"""First generator seed of the validation scenarios (training-time evaluation)."""
VALIDATION_MAX = 100_000
HELDOUT_SEED0 = 1_000_000
"""First generator seed of the held-out test scenarios."""
HELD_OUT_FROM = ("random", "suite-train-recoverable")
"""The training scenario specs this module's held-out suite is unseen by (see above)."""
DEFAULT_HELDOUT = 20
"""chosen: 20 random held-out scenarios (+ the paper's): ~1 s per episode and policy."""
DEFAULT_VALIDATION = 4
"""chosen: 4 validation scenarios per evaluation: a few seconds every ``eval_freq``."""


def describe(ep: SuiteEpisode) -> str:
    """Short text of an episode's faults, e.g. ``"a1 bias +5.2 @1.3s; a3 stuck"``."""
    if not ep.scenario.faults:
        return "no fault"
    return "; ".join(f"a{f.actuator + 1} {f.kind} {f.magnitude:+.2g} @{f.onset:.2f}s"
                     for f in ep.scenario.faults)


def random_episode(label: str, scenario: Scenario, seed: int, split: str) -> SuiteEpisode:
    """A scenario of these seeded suites as a suite episode (the engine's one episode type):
    the recoverable track on the paper path, tagged ``family="random"``."""
    kinds = sorted({f.kind for f in scenario.faults})
    return SuiteEpisode(id=label, split=split, family="random",
                        kind="+".join(kinds) if kinds else "none", level=None, magnitude=None,
                        onset=None, path="paper", track="recoverable", seed=int(seed),
                        scenario=scenario, feasibility={})


def scenario_from_seed(seed: int, label: str) -> Scenario:
    """The random scenario of generator seed ``seed`` (its first draw)."""
    return random_scenario(np.random.default_rng(seed), name=label)


def heldout_suite(n: int = DEFAULT_HELDOUT, paper: bool = True) -> list[SuiteEpisode]:
    """The held-out test suite: ``n`` random scenarios (seeds ``HELDOUT_SEED0 + i``) and,
    if ``paper``, the paper scenario (Eq. 44 at 1.5 s with +5 % mass, 0.1 kg payload)."""
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    out = [random_episode(f"heldout-{i:02d}", scenario_from_seed(HELDOUT_SEED0 + i,
                                                                 f"heldout-{i:02d}"),
                          HELDOUT_SEED0 + i, "heldout") for i in range(n)]
    if paper:
        out.append(random_episode("paper", named_scenario("paper"), HELDOUT_SEED0 - 1,
                                  "heldout"))
    if not out:
        raise ValueError("an empty suite")
    return out


def validation_suite(n: int = DEFAULT_VALIDATION) -> list[SuiteEpisode]:
    """The validation scenarios of training-time evaluation (seeds ``VALIDATION_SEED0 + i``)."""
    if not 1 <= n <= VALIDATION_MAX:
        raise ValueError(f"n must lie in [1, {VALIDATION_MAX}], got {n}")
    return [random_episode(f"val-{i:02d}", scenario_from_seed(VALIDATION_SEED0 + i,
                                                              f"val-{i:02d}"),
                           VALIDATION_SEED0 + i, "validation") for i in range(n)]


def check_training_seed(seed: int, n_envs: int) -> None:
    """Raise unless the sub-environment seeds ``seed .. seed + n_envs - 1`` are training seeds."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an integer, got {seed!r}")
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    if seed < 0 or seed + n_envs > TRAIN_SEED_END:
        raise ValueError(
            f"training seeds {seed}..{seed + n_envs - 1} leave [0, {TRAIN_SEED_END}): "
            f"seeds from {VALIDATION_SEED0} (validation) and {HELDOUT_SEED0} (held-out test) "
            "are reserved (baselines/suites/heldout.py)"
        )


def training_scenarios(seed: int, n_episodes: int) -> list[Scenario]:
    """The first ``n_episodes`` scenarios a training sub-environment seeded with ``seed``
    draws (its ``np_random`` = ``default_rng(seed)``; every episode draws its scenario and,
    if it has none, nothing else: random scenarios carry their own noise seed)."""
    rng = np.random.default_rng(seed)
    return [random_scenario(rng) for _ in range(n_episodes)]


__all__ = [
    "DEFAULT_HELDOUT",
    "DEFAULT_VALIDATION",
    "HELDOUT_SEED0",
    "HELD_OUT_FROM",
    "TRAIN_SEED_END",
    "VALIDATION_SEED0",
    "describe",
    "random_episode",
    "check_training_seed",
    "heldout_suite",
    "scenario_from_seed",
    "training_scenarios",
    "validation_suite",
]
