"""Calibrate the FDI on fault-free episodes and write a thresholds file (Eq. 43).

    schonflies calibrate --level worn --out worn.json              # the suite's train split
    schonflies calibrate --traces my_runs/ --plant cell-3 --out cell3.json   # own data

From a fidelity level: the split's fault-free, uncertainty and noise episodes run by the
engine under ANFITSM-TDE on that level's plant (``--write-traces DIR`` also writes them as
trace files).  From trace files (:mod:`controllers.fdi_traces`): every trace must be
fault-free (a trace with faults is refused, named), of one controller, one gains hash
and one sample time.  The file (:mod:`controllers.fdi_thresholds`) is what the FDI
benchmark (``schonflies benchmark --fdi-thresholds``, :mod:`baselines.benchmark.fdi`)
and :class:`controllers.fdi_thresholds.Detector` read.  The test split never calibrates.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from baselines.engine.traces import EngineEpisode, fdi_runs, write_traces
from baselines.suites.benchmark import (
    FAULT_FREE_FAMILIES,
    Suite,
    SuiteEpisode,
    load_suite,
    suite_sha256,
)
from controllers.fdi_designs import names
from controllers.fdi_thresholds import (
    ThresholdsError,
    calibrate,
    gains_sha256,
    write_thresholds,
)
from controllers.fdi_traces import read_trace, residual_run, trace_files
from controllers.params import FDIDesignParams, FDIParams
from controllers.registry import make_controller
from schonflies_env.robot.params import SimConfig
from schonflies_env.sim.fidelity import LEVEL_NAMES

CONTROLLER = "anfitsm"
"""The controller under which the residual runs (as in the paper, Section 6.2)."""
SPLITS = ("train", "validation")
"""The splits a calibration may read (never test: it is held out for the scores)."""


def command() -> str:
    return " ".join([Path(sys.argv[0]).name, *sys.argv[1:]])


def engine_episode(e: SuiteEpisode, suite: Suite) -> EngineEpisode:
    return EngineEpisode(e.id, e.scenario, e.trajectory, suite.version)


def calibration_episodes(suite: Suite, split: str = "train", quick: bool = False,
                         design_params: FDIDesignParams | None = None) -> list[SuiteEpisode]:
    """A split's fault-free, uncertainty and noise episodes (every path); --quick: the
    first ``min_episodes`` of them, the smallest set a calibration accepts."""
    if split not in SPLITS:
        raise ValueError(f"calibration reads the {' or '.join(SPLITS)} split, not {split!r} "
                         "(the test split is held out)")
    eps = [e for e in suite.select(split=split) if e.family in FAULT_FREE_FAMILIES]
    return eps[:(design_params or FDIDesignParams()).min_episodes] if quick else eps


def calibrate_level(level: str, design: str = "eq42", split: str = "train",
                    quick: bool = False, suite: Suite | None = None,
                    episodes: Sequence[SuiteEpisode] | None = None,
                    params: FDIParams | None = None,
                    design_params: FDIDesignParams | None = None) -> dict[str, Any]:
    """A thresholds document from a split's fault-free episodes on ``level``'s plant."""
    suite = suite or load_suite(check=False)
    eps = list(episodes) if episodes is not None else calibration_episodes(
        suite, split, quick, design_params)
    faulty = [e.id for e in eps if e.scenario.faults]
    if faulty:
        raise ThresholdsError(f"calibration needs fault-free episodes; these have faults: "
                              f"{', '.join(faulty)}")
    runs = fdi_runs(CONTROLLER, [engine_episode(e, suite) for e in eps], level, params)
    items = [{"id": e.id, "sha256": engine_episode(e, suite).sha256()} for e in eps]
    return calibrate(design, runs, items, plant=level, controller=CONTROLLER,
                     gains=gains_sha256(make_controller(CONTROLLER)), source="suite",
                     command=command(), sample_time=SimConfig().sample_time,
                     suite_version=suite.version, suite_sha256=suite_sha256(), split=split,
                     params=params, design_params=design_params)


def _one(values: set, what: str, where: str) -> Any:
    if len(values) != 1:
        raise ThresholdsError(f"the traces of {where} are of more than one {what}: "
                              f"{sorted(map(str, values))}; calibrate each apart")
    return values.pop()


def calibrate_traces(paths: str | Path | Sequence[str | Path], design: str = "eq42",
                     plant: str | None = None, params: FDIParams | None = None,
                     design_params: FDIDesignParams | None = None) -> dict[str, Any]:
    """A thresholds document from a user's own fault-free trace files (a folder, a file or
    a list of files).

    :raises ThresholdsError: a trace with faults (all such named), traces of several
        controllers, gains or sample times, or too few of them.
    """
    files = ([Path(p) for f in paths for p in trace_files(f)]
             if isinstance(paths, (list, tuple)) else trace_files(paths))
    traces = [read_trace(f) for f in files]
    faulty = [f"{f.name} ({tr.meta['episode']})" for f, tr in zip(files, traces, strict=True)
              if not tr.fault_free]
    if faulty:
        raise ThresholdsError(f"calibration needs fault-free runs; {len(faulty)} trace(s) "
                              f"have faults: {', '.join(faulty)}")
    where = str(paths) if not isinstance(paths, (list, tuple)) else f"{len(files)} files"
    ctrl = _one({tr.meta["controller"] for tr in traces}, "controller", where)
    gains = _one({tr.meta["gains_sha256"] for tr in traces}, "gains hash", where)
    L = _one({tr.sample_time for tr in traces}, "sample time", where)
    plant = plant or _one({tr.meta["plant"] for tr in traces}, "plant", where)
    runs = [residual_run(tr, params=params) for tr in traces]
    items = [{"id": str(tr.meta["episode"]), "sha256": hashlib.sha256(f.read_bytes())
              .hexdigest(), "file": f.name} for f, tr in zip(files, traces, strict=True)]
    return calibrate(design, runs, items, plant=plant, controller=ctrl, gains=gains,
                     source="traces", command=command(), sample_time=L, params=params,
                     design_params=design_params)


def main(argv: list[str] | None = None) -> int:
    """The CLI (see the module docstring)."""
    ap = argparse.ArgumentParser(description="Calibrate the FDI's thresholds on fault-free "
                                 "episodes (a fidelity level's split, or trace files) and "
                                 "write a thresholds file.")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--level", choices=LEVEL_NAMES, help="the plant fidelity level whose "
                     "split the engine runs")
    src.add_argument("--traces", type=Path, help="a folder (or file) of trace .npz files of "
                     "fault-free runs (docs/fdi-calibration.md)")
    ap.add_argument("--design", default="eq42", choices=names(), help="the decision statistic")
    ap.add_argument("--split", default="train", choices=SPLITS, help="with --level")
    ap.add_argument("--plant", help="with --traces: the plant's name (default: the traces')")
    ap.add_argument("--out", type=Path, required=True, help="the thresholds file to write")
    ap.add_argument("--write-traces", type=Path, metavar="DIR",
                    help="with --level: also write the episodes' trace files to DIR")
    ap.add_argument("--quick", action="store_true", help="with --level: the fewest episodes "
                    "a calibration accepts (FDIDesignParams.min_episodes)")
    args = ap.parse_args(argv)
    try:
        if args.traces is not None:
            doc = calibrate_traces(args.traces, args.design, args.plant)
        else:
            suite = load_suite(check=False)
            eps = calibration_episodes(suite, args.split, args.quick)
            if args.write_traces:
                write_traces(args.write_traces, CONTROLLER,
                             [engine_episode(e, suite) for e in eps], args.level)
            doc = calibrate_level(args.level, args.design, suite=suite, episodes=eps,
                                  split=args.split)
    except (ValueError, OSError) as exc:
        print(f"calibrate: {exc}", file=sys.stderr)
        return 2
    write_thresholds(args.out, doc)
    z = ", ".join(f"{x:.3f}" for x in doc["values"]["thresholds"])
    print(f"wrote {args.out}: design {doc['design']}, plant {doc['plant']}, "
          f"{len(doc['episodes'])} episodes, thresholds {z} {doc['values']['unit']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = ["CONTROLLER", "calibrate_level", "calibrate_traces", "calibration_episodes", "main"]
