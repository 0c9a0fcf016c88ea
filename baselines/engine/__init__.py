"""The evaluation engine: policies -> records -> (``baselines.stats``) leaderboards.

:func:`evaluate` runs suite episodes x policies through an executor and returns one
:class:`EpisodeRecord` per episode; :func:`write_records` / :func:`read_records` keep them
as ``records.jsonl`` + ``meta.json`` (docs/records.md).
"""

from baselines.engine.evaluate import LocalExecutor, evaluate, run_chunk
from baselines.engine.policies import Policy, PolicyError, resolve_policies, resolve_policy
from baselines.engine.records import EpisodeRecord, read_records, scored, write_records

__all__ = ["EpisodeRecord", "LocalExecutor", "Policy", "PolicyError", "evaluate",
           "read_records", "resolve_policies", "resolve_policy", "run_chunk", "scored",
           "write_records"]
