"""The episodes every score is computed on, below the evaluation engine: the versioned
benchmark suite (:mod:`baselines.suites.benchmark`: scenario families × paths as data,
``suite_v1.json``, its splits and the scored subsets) and the random held-out scenarios of
the training callback and ``baselines.score`` (:mod:`baselines.suites.heldout`)."""

from baselines.suites.benchmark import (
    PATHS,
    SPLITS,
    SUITE_FILE,
    SUITE_VERSION,
    Suite,
    SuiteEpisode,
    build_suite,
    check_suite,
    load_suite,
    write_suite,
)

__all__ = ["PATHS", "SPLITS", "SUITE_FILE", "SUITE_VERSION", "Suite", "SuiteEpisode",
           "build_suite", "check_suite", "load_suite", "write_suite"]
