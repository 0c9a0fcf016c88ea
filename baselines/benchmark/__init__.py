"""The versioned benchmark: scenario families × paths as data (:mod:`baselines.benchmark.suite`)."""

from baselines.benchmark.suite import (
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
