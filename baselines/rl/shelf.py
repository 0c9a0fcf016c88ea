"""What is shipped and what is not: the measured numbers of every agent the project keeps,
the rule that decides where it sits, and the indexes that carry both.

    python -m baselines.rl.shelf            # rewrite trained/index.json and retired/index.json
    python -m baselines.rl.shelf --check    # only check that each agent sits where its numbers say
    python -m baselines.rl.shelf --measure-quick   # the shipped agents on the quick subset

``baselines/rl/trained/`` holds only agents that work: on the full test split each one beats
its base (the paired ratio's 95 % CI upper bound < 1) and is admissible by the chattering
rule every analytic law is held to, and it beats its base on random scenarios it never saw
(``HELDOUT_AT``: the held-out suite of ``baselines.score``, CI upper bound < 1).  Every
other kept agent sits in ``baselines/rl/retired/`` (its README says why), loadable and
checksummed like a shipped one
(``baselines.engine.integrity``).  The numbers are not re-measured here: they are those of
documented full runs (``MEASURED_AT``, named by each agent's ``at``), copied into each
folder's ``index.json`` under ``measured`` so that a user sees them beside the checksums.
Each shipped agent also carries ``quick_ratio``: its median per-episode ratio to its base on
the quick subset (:data:`QUICK_ARGS`), which a test re-measures on the machine it runs on and
compares within the cross-machine tolerance (``baselines.engine.portability.TOLERANCE``).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from baselines.engine.integrity import read_index, write_index

HERE = Path(__file__).resolve().parent
TRAINED = HERE / "trained"
RETIRED = HERE / "retired"

_TEXTS = {
    "episodes": "ratio: the 362 recoverable test episodes of the three reference paths "
                "(suite v1); chatter: the 54 fault-free test episodes",
    "ratio": "median ITAE* of the agent over its base alone's (the pinned base), paired "
             "bootstrap 95 % CI",
    "admissible": "the leaderboard's flag: the analytic laws' chattering rule "
                  "(baselines/tuning/procedure.py, chatter_budget) on the fault-free episodes",
    "worst_over_budget": "the worst fault-free episode's chatter over its budget (the agent's; "
                         "base_worst_over_budget: its base alone's)",
}
MEASURED_AT: dict[str, dict[str, str]] = {
    "full-45a6fe6": {
        "doc": "docs/rl.md, 'The leaderboard on the full test split' (summed up in 'What is "
               "shipped and what is not')",
        "command": "python -m baselines.rl.leaderboard --agents baselines/rl/trained/*/ "
                   "baselines/rl/retired/*/ --all-paths --n 0 --out results/rl_full",
        "commit": "45a6fe6 (the docs commit of that run; every agent then sat in trained/)",
        **_TEXTS},
    "full-trained-2026-12-25": {
        "doc": "docs/rl.md, 'What is shipped and what is not' (and 'Retrained on the "
               "whole-vector gains')",
        "command": "python -m baselines.rl.leaderboard --agents baselines/rl/trained/*/ "
                   "--all-paths --n 0 --out results/rl_trained",
        "commit": "3184a02 (every shipped agent in trained/), 2026-12-25, AMD EPYC",
        **_TEXTS},
}
"""Where the numbers below were measured, one entry per documented full run (at the agents'
current deployment: the CTC PPO agents behind the 0.2 s residual filter)."""
HELDOUT_AT = "heldout-trained-2026-12-25"
MEASURED_AT[HELDOUT_AT] = {
    "doc": "docs/rl.md, 'What is shipped and what is not' (held-out random scenarios)",
    "command": "python -m baselines.score --agents baselines/rl/trained/*/ --n-scenarios 100 "
               "--out results/heldout_trained",
    "commit": "a08b4ef, 2026-12-25, AMD EPYC",
    "episodes": "101 random scenarios no agent saw (generator seeds 1000000-1000099 of "
                "baselines/suites/heldout.py, and the paper scenario)",
    "heldout_ratio": "median over the scenarios of ITAE*(agent) / ITAE*(its pinned base "
                     "alone), bootstrap 95 % CI over the scenarios (heldout_ci); "
                     "heldout_better_worse: scenarios where the agent is better / worse",
}

TRAINED_RUN = "full-trained-2026-12-25"
"""The run the shipped agents' numbers come from (``MEASURED_AT``)."""
ANFITSM_PINNED = ("ANFITSM-TDE, pinned gains gamma 2.03e5, vartheta 734 (the registry's since: "
                  "2.41e5, 1260)")
CTC_RETUNED = ("CTC, pinned omega_n = 50.2, zeta = 0.3 (the registry's, tuned on its whole "
               "gain vector)")
CTC_RETIRED = ("CTC, pinned omega_n = 35.7 (commit 41507fa; retired: inadmissible alone, its "
               "worst fault-free episode 1.84x the chatter budget; the registry's CTC is "
               "re-tuned)")


@dataclass(frozen=True)
class Measured:
    """One agent's headline numbers on the full test split (``MEASURED_AT``)."""

    base: str
    ratio: float
    ratio_ci: tuple[float, float]
    wins: int
    losses: int
    lost_base: int
    lost_agent: int
    worst_over_budget: float
    base_worst_over_budget: float
    admissible: bool
    why: str = ""
    """For an agent that is not shipped: why, in one sentence."""
    at: str = "full-45a6fe6"
    """The run of ``MEASURED_AT`` the numbers come from."""
    rule_statistic: float | None = None
    """The chattering rule's statistic (admissible: <= 1; the base alone's beside it is
    ``base_rule_statistic``), where the run recorded it."""
    base_rule_statistic: float | None = None
    quick_ratio: float | None = None
    """Median per-episode ITAE*(agent) / ITAE*(base) on the quick subset (:data:`QUICK_ARGS`,
    :func:`quick_ratios`), measured with ``--measure-quick`` on the machine of ``at``."""
    heldout_ratio: float | None = None
    """On random scenarios it never saw (``MEASURED_AT[HELDOUT_AT]``): the median
    per-scenario ratio to its base, its CI ``heldout_ci`` and ``heldout_better_worse``."""
    heldout_ci: tuple[float, float] | None = None
    heldout_better_worse: tuple[int, int] | None = None

    @property
    def beats_base(self) -> bool:
        return self.ratio_ci[1] < 1.0

    @property
    def beats_base_unseen(self) -> bool:
        """Better than its base on the held-out random scenarios beyond the CI."""
        return self.heldout_ci is not None and self.heldout_ci[1] < 1.0

    @property
    def ships(self) -> bool:
        """The shelf's rule: better than its base beyond the CI on the test split and on
        unseen random scenarios, and admissible."""
        return self.beats_base and self.beats_base_unseen and self.admissible

    def to_json(self) -> dict:
        return {**asdict(self), "ratio_ci": list(self.ratio_ci),
                "heldout_ci": None if self.heldout_ci is None else list(self.heldout_ci),
                "heldout_better_worse": None if self.heldout_better_worse is None
                else list(self.heldout_better_worse),
                "beats_base": self.beats_base, "beats_base_unseen": self.beats_base_unseen,
                "ships": self.ships}


_PPO_CTC_WHY = ("inadmissible because its base is: the residual filter keeps it at its base's "
                "chatter, and the base is retired")
MEASURED: dict[str, Measured] = {
    "ppo_anfitsm_s0": Measured(ANFITSM_PINNED, 0.217, (0.192, 0.244), 322, 40, 1, 0,
                               0.593, 0.592, True, at=TRAINED_RUN, rule_statistic=0.589,
                               base_rule_statistic=0.588, quick_ratio=0.281065,
                               heldout_ratio=0.25, heldout_ci=(0.22, 0.276),
                               heldout_better_worse=(97, 4)),
    "ppo_anfitsm_s8": Measured(ANFITSM_PINNED, 0.243, (0.215, 0.267), 325, 37, 1, 0,
                               0.593, 0.592, True, at=TRAINED_RUN, rule_statistic=0.589,
                               base_rule_statistic=0.588, quick_ratio=0.286269,
                               heldout_ratio=0.252, heldout_ci=(0.221, 0.278),
                               heldout_better_worse=(99, 2)),
    "ppo_anfitsm_s16": Measured(ANFITSM_PINNED, 0.240, (0.212, 0.264), 328, 34, 1, 0,
                                0.593, 0.592, True, at=TRAINED_RUN, rule_statistic=0.589,
                                base_rule_statistic=0.588, quick_ratio=0.267695,
                                heldout_ratio=0.26, heldout_ci=(0.239, 0.287),
                                heldout_better_worse=(98, 3)),
    "ppo_ctc_retuned_s0": Measured(CTC_RETUNED, 0.311, (0.275, 0.359), 310, 52, 16, 13,
                                   1.04, 1.03, True, at=TRAINED_RUN, rule_statistic=0.966,
                                   base_rule_statistic=0.964, quick_ratio=0.813749,
                                   heldout_ratio=0.713, heldout_ci=(0.531, 0.946),
                                   heldout_better_worse=(79, 22)),
    "ppo_ctc_retuned_s8": Measured(CTC_RETUNED, 0.273, (0.228, 0.394), 356, 6, 16, 13,
                                   1.04, 1.03, True, at=TRAINED_RUN, rule_statistic=0.966,
                                   base_rule_statistic=0.964, quick_ratio=0.189593,
                                   heldout_ratio=0.313, heldout_ci=(0.261, 0.4),
                                   heldout_better_worse=(99, 2)),
    "ppo_ctc_retuned_s16": Measured(CTC_RETUNED, 0.293, (0.256, 0.361), 342, 20, 16, 12,
                                    1.05, 1.03, True, at=TRAINED_RUN, rule_statistic=0.974,
                                    base_rule_statistic=0.964, quick_ratio=0.708552,
                                    heldout_ratio=0.48, heldout_ci=(0.415, 0.656),
                                    heldout_better_worse=(89, 12)),
    "ppo_ctc_s0": Measured(CTC_RETIRED, 0.189, (0.157, 0.219), 356, 6, 63, 13,
                           1.83, 1.84, False, _PPO_CTC_WHY),
    "ppo_ctc_s8": Measured(CTC_RETIRED, 0.147, (0.125, 0.171), 360, 2, 63, 19,
                           1.84, 1.84, False, _PPO_CTC_WHY),
    "ppo_ctc_s16": Measured(CTC_RETIRED, 0.0845, (0.0665, 0.128), 362, 0, 63, 22,
                            1.85, 1.84, False, _PPO_CTC_WHY),
    "sac_ctc_s0": Measured(CTC_RETIRED, 0.463, (0.390, 0.533), 264, 98, 63, 19,
                           24.9, 1.84, False,
                           "chatters 24.9x the budget (no filter in the SAC recipe), on a "
                           "retired base"),
    "sac_ctc_s8": Measured(CTC_RETIRED, 0.977, (0.808, 1.15), 180, 182, 63, 23,
                           28.4, 1.84, False,
                           "not better than its base (CI upper 1.15) and chatters 28.4x the "
                           "budget, on a retired base"),
    "sac_ctc_s16": Measured(CTC_RETIRED, 0.250, (0.210, 0.287), 311, 51, 63, 6,
                            28.0, 1.84, False,
                            "chatters 28.0x the budget (no filter in the SAC recipe), on a "
                            "retired base"),
    "bc_ctc_s0": Measured("CTC as the cloned expert, " + CTC_RETIRED, 11.5, (9.38, 13.7),
                          1, 361, 63, 335, 6.51, 1.84, False,
                          "behaviour cloning: 11.5x its expert's median, 335 of 362 episodes "
                          "lost, and inadmissible"),
}
"""docs/rl.md's full-test-split leaderboard, row by row (``MEASURED_AT``); ratios to the
agent's base alone, or for behaviour cloning to its expert."""


QUICK_ARGS = ("--n", "1", "--all-paths", "--no-admissibility")
"""chosen: the quick subset of the leaderboard: one test episode per path (3), the ratio only
(a check that the shipped files still score as recorded, not a measurement)."""


def quick_ratios(records: list[dict], runs: list[Path]) -> dict[str, float]:
    """Run name -> the median over the recoverable episodes both finished of ITAE*(agent) /
    ITAE*(its base alone), from a leaderboard's ``records.json`` (the pairing of the RL
    table, :func:`baselines.stats.runs.paired_itae`)."""
    from baselines.rl.leaderboard import baseline_name
    from baselines.stats.runs import AgentRun, paired_itae

    out = {}
    for run in runs:
        meta = json.loads((run / "run.json").read_text())
        base = baseline_name(meta)
        agent = {r["policy"] for r in records if r["run"] == str(run)} - {base}
        if len(agent) != 1:
            raise ValueError(f"{run}: expected one agent beside {base!r}, got {sorted(agent)}")
        _, a, b = paired_itae(records, AgentRun(policy=agent.pop(), base=base,
                                                algo=str(meta["algo"]), base_label=base,
                                                run=str(run)))
        if a.size:
            out[run.name] = float(np.median(a / b))
    return out


def measure_quick(runs: list[Path], out: Path) -> dict[str, float]:
    """The leaderboard on the quick subset for ``runs`` (into ``out``), and its ratios."""
    from baselines.rl import leaderboard

    argv = ["--agents", *map(str, runs), *QUICK_ARGS, "--out", str(out)]
    if leaderboard.main(argv) != 0:
        raise RuntimeError(f"the leaderboard failed on {argv}")
    return quick_ratios(json.loads((out / "records.json").read_text()), runs)


def runs_in(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if (p / "run.json").is_file()) \
        if folder.is_dir() else []


def misplaced() -> list[str]:
    """Agents not where their numbers put them (or without numbers); empty when all is well."""
    out = []
    for folder, shipped in ((TRAINED, True), (RETIRED, False)):
        for name in runs_in(folder):
            m = MEASURED.get(name)
            if m is None:
                out.append(f"{folder.name}/{name}: no measured numbers in baselines.rl.shelf")
            elif m.ships != shipped:
                out.append(f"{folder.name}/{name}: ships={m.ships} by its numbers")
    return out


def write_indexes() -> list[Path]:
    """Rewrite both folders' indexes: the checksums, and each run's ``measured`` numbers."""
    paths = []
    for folder in (TRAINED, RETIRED):
        names = runs_in(folder)
        path = write_index(folder, {n: {"measured": MEASURED[n].to_json()} for n in names})
        index = read_index(folder) or {}
        index["measured_at"] = MEASURED_AT
        index["shelf"] = ("agents that beat their base (paired ratio CI upper < 1) and are "
                          "admissible on the full test split, and beat it on unseen random "
                          "scenarios (CI upper < 1)" if folder == TRAINED else
                          "agents kept for the record, not shipped: see README.md")
        path.write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    """The CLI (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="only check that every agent sits where its numbers say")
    ap.add_argument("--measure-quick", action="store_true",
                    help="score the shipped agents on the quick subset and print their "
                         "quick_ratio (to record in MEASURED)")
    args = ap.parse_args(argv)
    if args.measure_quick:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            got = measure_quick([TRAINED / n for n in runs_in(TRAINED)], Path(tmp))
        for name, q in sorted(got.items()):
            print(f"{name}: quick_ratio {q:.6g}")
        return 0
    bad = misplaced()
    if bad:
        print("error: " + "; ".join(bad), file=sys.stderr)
        return 1
    if not args.check:
        for p in write_indexes():
            print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
