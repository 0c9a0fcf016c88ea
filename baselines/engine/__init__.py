"""The evaluation engine: policies -> records -> (``baselines.stats``) leaderboards.

:func:`evaluate` runs suite episodes x policies through an executor and returns one
:class:`EpisodeRecord` per episode (every score of the project: the one entry point);
:func:`resolve_policy` turns a spec into a :class:`Policy` (:func:`load_run`: the one loader
of a run directory); :func:`write_records` / :func:`read_records` keep them
as ``records.jsonl`` + ``meta.json`` (docs/records.md).
"""

from baselines.engine.evaluate import LocalExecutor, evaluate, run_chunk
from baselines.engine.policies import (
    Policy,
    PolicyError,
    load_run,
    resolve_policies,
    resolve_policy,
)
from baselines.engine.records import EpisodeRecord, read_records, scored, write_records

__all__ = ["EpisodeRecord", "LocalExecutor", "Policy", "PolicyError", "evaluate", "load_run",
           "read_records", "resolve_policies", "resolve_policy", "run_chunk", "scored",
           "write_records"]
