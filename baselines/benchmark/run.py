"""The benchmark run: every registered controller on the held-out test split, both tracks.

    python -m baselines.benchmark --out results/benchmark [--quick]
    schonflies-benchmark --out results/benchmark

Every controller of :func:`controllers.registry.names` (the registered gains) runs one
episode on every test episode of suite v1 (:mod:`baselines.suites.benchmark`), grouped by
path (one :func:`baselines.engine.runner.run_suite` per path).  Scored by ITAE*
(``SuiteResult.itae_star``: -return, the termination charge of the environment's
return).  Writes into ``--out``:

* ``leaderboard.md`` / ``leaderboard.json`` — the recoverable track (the main score): per
  controller median and mean ITAE* with bootstrap 95 % CIs, lost count, and against
  ANFITSM-TDE the paired difference of medians (paired bootstrap CI), the win rate (Wilson
  CI) and an exact sign test (:func:`baselines.stats.summarise`); the same per fault kind;
  the unrecoverable track scored by time to loss and by the state at the loss;
* ``episodes.md`` — every episode's cell (a lost run reads "lost at t s");
* ``box_recoverable.png`` (lost runs drawn apart, never as values), ``box_<kind>.png``,
  ``unrecoverable.png``;
* the FDI benchmark (:mod:`baselines.benchmark.fdi`): ``fdi.md``, ``fdi.json``, ``fdi_*.png``;
* with more than one fidelity level (``--fidelity``; a full run's default): ``robustness.md``,
  and (unless ``--no-fdi``) the FDI per plant (:mod:`baselines.benchmark.fdi_plants`; with
  ``--quick`` its quick subsets on the first and the last level only,
  :func:`quick_plants`): ``fdi_plants.json`` / ``.md``, its table appended to
  ``robustness.md``.

``--quick`` (CI): the paper path only, every 6th recoverable and every 4th unrecoverable
test episode, 999 bootstrap resamples, the suite file loaded without regenerating it.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from baselines import stats
from baselines.benchmark import fdi as fdi_bench
from baselines.benchmark import fdi_plants
from baselines.benchmark.robustness import json_row as fidelity_json_row
from baselines.benchmark.robustness import markdown as fidelity_markdown
from baselines.benchmark.robustness import summarise_levels
from baselines.engine import (
    EpisodeRecord,
    Policy,
    PolicyError,
    evaluate,
    resolve_policies,
    resolve_policy,
    scored,
    write_records,
)
from baselines.engine.admissibility import policy_verdicts
from baselines.engine.executors import add_arguments, make_executor
from baselines.engine.provenance import provenance
from baselines.suites.benchmark import (
    SuiteEpisode,
    group_of,
    load_suite,
    scored_episodes,
    suite_sha256,
)
from controllers import registry
from schonflies_env.robot.errors import ScenarioError
from schonflies_env.sim.fidelity import LEVEL_NAMES, resolve_fidelity

BASELINE = "anfitsm"
"""The controller every other is paired against (the paper's method)."""
N_RESAMPLES = {False: 9999, True: 999}
"""Bootstrap resamples per interval (full run / --quick)."""


def run_policies(episodes: Sequence[SuiteEpisode], policies: Sequence[Any],
                 progress: bool = True, executor: Any = None,
                 fidelity: Any = None) -> list[EpisodeRecord]:
    """Every policy on every episode through the evaluation engine."""
    return evaluate(episodes, policies, executor=executor, progress=progress,
                    fidelity=fidelity)


def rest_summary(records: Sequence[EpisodeRecord], n_resamples: int) -> list[dict[str, Any]]:
    """Per policy on the unrecoverable track: median kinetic energy and peak joint speed at
    the loss (percentile bootstrap 95 % CIs) over its lost runs (the records' ``at_loss``)."""
    out = []
    unrec = [r for r in scored(records) if r.track == "unrecoverable"]
    for policy in sorted({r.policy for r in unrec}):
        lost = [r.at_loss or {} for r in unrec if r.policy == policy and r.lost]
        row: dict[str, Any] = {"policy": policy, "lost": len(lost)}
        for key in ("kinetic_energy", "peak_speed"):
            v = np.array([d[key] for d in lost if d.get(key) is not None], dtype=float)
            row[key] = (None if not len(v) else
                        stats.median_ci(v, n_resamples=n_resamples).__dict__)
        out.append(row)
    return out


def _rest_markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["State at the loss (the last sample before it), median over the lost runs "
             "[95 % percentile-bootstrap CI]; lower is a safer hand-over to a protective "
             "stop.", "",
             "| policy | lost runs | kinetic energy ½Θ̇ᵀMΘ̇ [J] | peak joint speed [rad/s] |",
             "|---|---:|---:|---:|"]
    for r in rows:
        cells = [("—" if r[k] is None else stats.format_interval(stats.Interval(**r[k])))
                 for k in ("kinetic_energy", "peak_speed")]
        lines.append(f"| {r['policy']} | {r['lost']} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def unrecoverable_plot(records: Sequence[EpisodeRecord], path: Path) -> Path:
    """Time to loss and kinetic energy at the loss per policy (unrecoverable track)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pol = sorted({r.policy for r in scored(records) if r.track == "unrecoverable"})
    fig = Figure(figsize=(max(6.0, 1.6 * len(pol) + 3), 4.0))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    times, energy, never = [], [], []
    for p in pol:
        rs = [r for r in scored(records) if r.track == "unrecoverable" and r.policy == p]
        times.append([r.lost_at for r in rs if r.lost] or [math.nan])
        energy.append([(r.at_loss or {}).get("kinetic_energy") or math.nan
                       for r in rs if r.lost] or [math.nan])
        never.append(sum(not r.lost for r in rs))
    pos = np.arange(1, len(pol) + 1)
    ax1.boxplot(times, positions=pos, widths=0.5, showfliers=True)
    for p_, k in zip(pos, never, strict=True):
        if k:
            ax1.annotate(f"never lost: {k}", (p_, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(0, -12), textcoords="offset points", ha="center", fontsize=8)
    ax1.set_ylabel("time to loss [s] (later is better)")
    ax2.boxplot([np.array(e, dtype=float)[np.isfinite(e)] for e in energy], positions=pos,
                widths=0.5)
    ax2.set_yscale("log")
    ax2.set_ylabel("kinetic energy at the loss [J]")
    for ax in (ax1, ax2):
        ax.set_xticks(pos, pol, rotation=30, ha="right")
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("Unrecoverable track", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def effort_rows(records: Sequence[EpisodeRecord], pols: Sequence[str],
                n_resamples: int) -> list[dict[str, Any]]:
    """Per policy on the recoverable track: median chatter (mean |Δτ|, worst actuator) with
    CI, episodes with any time at the limit, and episodes over their chatter budget (the
    fault-free ones, where the budget applies)."""
    rows = []
    rec = [r for r in scored(records) if r.track == "recoverable"]
    for pol in pols:
        rs = [r for r in rec if r.policy == pol]
        if not rs:
            continue
        judged = [r for r in rs if math.isfinite(r.chatter_budget)]
        rows.append({
            "policy": pol, "episodes": len(rs),
            "chatter_median": asdict(stats.median_ci([r.chatter for r in rs],
                                                     n_resamples=n_resamples)),
            "at_limit": sum(r.saturation_share > 0 for r in rs),
            "over_budget": sum(r.chatter > r.chatter_budget for r in judged),
            "judged": len(judged)})
    return rows


def _effort_markdown(rows: list[dict[str, Any]]) -> list[str]:
    lines = ["## Effort on the recoverable track", "",
             "Median over episodes [95 % percentile-bootstrap CI] of the chattering measure "
             "mean |Δτ| (worst actuator, N m per period), the episodes with any time at the "
             "torque limit, the fault-free episodes whose mean |Δτ| exceeds their "
             "(noise-scaled) chattering budget, and the admissibility rules' statistics "
             "(quantiles over the episodes, as the tuning judges a gain set).", "",
             "| policy | median mean\\|Δτ\\| [N m] | episodes at the limit | over the "
             "chatter budget | limit rule | chatter rule | admissible |",
             "|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        adm = r.get("admissibility") or {}
        rules = adm.get("rules", {})
        cells = [f"{stats.format_number(rules[k]['statistic'])} (bound "
                 f"{stats.format_number(rules[k]['threshold'])})" if k in rules else "—"
                 for k in ("limit", "chatter")]
        verdict = {True: "yes", False: "**no**"}.get(adm.get("admissible"), "—")
        chatter = stats.format_interval(stats.Interval(**r["chatter_median"]))
        lines.append(f"| {r['policy']} | {chatter}"
                     f" | {r['at_limit']}/{r['episodes']} | {r['over_budget']}/{r['judged']} "
                     f"| {cells[0]} | {cells[1]} | {verdict} |")
    return lines + [""]


def _summaries(records: Sequence[EpisodeRecord], episodes: Sequence[SuiteEpisode],
               baseline: str, n_resamples: int) -> tuple[Any, dict[str, Any]]:
    """(the recoverable track's summary, per fault kind)."""
    summ = stats.summarise(records, baseline, "recoverable", n_resamples=n_resamples)
    groups = {e.id: group_of(e) for e in episodes}
    kinds = sorted({groups[e.id] for e in episodes if e.track == "recoverable"})
    per_kind = {k: stats.summarise([r for r in records if groups[r.scenario] == k], baseline,
                                   "recoverable", n_resamples=n_resamples) for k in kinds}
    return summ, per_kind


def _intro(meta: dict[str, Any], episodes: Sequence[SuiteEpisode], n_resamples: int) -> list[str]:
    n_rec = sum(e.track == "recoverable" for e in episodes)
    return [f"# Benchmark leaderboard (suite {meta['suite']}, test split"
            f"{', --quick subset' if meta['quick'] else ''})", "",
            f"{n_rec} recoverable and {len(episodes) - n_rec} unrecoverable held-out episodes; "
            f"policies: {', '.join(meta['controllers'])}; paired against {meta['baseline']}. "
            "ITAE* = ITAE of Eq. 45 with the termination charge: a lost run is charged at the "
            "error bound from the loss to the end (the environment's return), so a lost run "
            "enters the statistics as a large ITAE*, never as its partial integral. Median "
            f"CIs: percentile bootstrap; mean CIs: BCa bootstrap ({n_resamples} resamples); "
            "Δmedian: paired percentile bootstrap of median(policy) − median(baseline); win "
            "rate: Wilson score interval; sign test: exact, two-sided, ties dropped.", ""]


def write_report(records: list[EpisodeRecord], episodes: Sequence[SuiteEpisode], out: Path,
                 n_resamples: int, meta: dict[str, Any]) -> dict[str, Any]:
    """leaderboard.md/.json, episodes.md and the plots from the records."""
    out.mkdir(parents=True, exist_ok=True)
    base = meta["baseline"]
    summ, per_kind = _summaries(records, episodes, base, n_resamples)
    unrec = [r for r in scored(records) if r.track == "unrecoverable"]
    loss = stats.unrecoverable_summary(unrec) if unrec else None
    rest_rows = rest_summary(records, n_resamples) if unrec else []
    verdicts = policy_verdicts(records)
    adm = {p: v["admissible"] for p, v in verdicts.items()}
    pols = [r["policy"] for r in stats.leaderboard_json(summ, adm)["rows"]]  # ranked
    eff = effort_rows(records, pols, n_resamples)
    for row in eff:
        row["admissibility"] = verdicts.get(row["policy"])
    failed = [r for r in records if r.failed]
    doc = {"meta": meta, "itae_star": "ITAE with the termination charge "
           "(the environment's -return; baselines.engine.records)",
           "recoverable": stats.leaderboard_json(summ, adm),
           "per_kind": {k: stats.leaderboard_json(s) for k, s in per_kind.items()},
           "unrecoverable": {"time_to_loss": None if loss is None else loss.to_dict(),
                             "state_at_loss": rest_rows},
           "effort": {r["policy"]: r for r in eff},
           "failed": [{"policy": r.policy, "scenario": r.scenario, "failure": r.failure}
                      for r in failed]}
    (out / "leaderboard.json").write_text(json.dumps(doc, indent=1))
    lines = _intro(meta, episodes, n_resamples) + [
        "## Recoverable track (the main score)", "", stats.leaderboard_markdown(summ, adm),
        "Admissibility (the tuning's rules, docs/controllers.md, applied to every policy "
        "on these episodes): a policy marked inadmissible is ranked after every admissible "
        "one; see the effort table for its statistics.", "",
        "## Per fault kind (recoverable track)", ""]
    for k, sm in per_kind.items():
        lines += [f"### {k}", "", stats.leaderboard_markdown(sm)]
    lines += _effort_markdown(eff)
    if loss is not None:
        lines += ["## Unrecoverable track", "", stats.unrecoverable_markdown(loss),
                  _rest_markdown(rest_rows)]
    if failed:
        lines += ["## Failed episodes (left out of every statistic)", ""] + [
            f"- {r.policy} on {r.scenario}: {r.failure}" for r in failed] + [""]
    lines += ["Per-episode cells: `episodes.md`; every record: `records.jsonl` "
              "(docs/records.md). Figures: `box_recoverable.png`, `box_<kind>.png`, "
              "`unrecoverable.png`.", ""]
    (out / "leaderboard.md").write_text("\n".join(lines))
    ep_md = ["# Every episode (ITAE*, or \"lost at t s\")", ""]
    for track in ("recoverable", "unrecoverable"):
        if any(r.track == track for r in scored(records)):
            ep_md += [f"## {track}", "", stats.scenario_table_markdown(scored(records), track,
                                                                       pols)]
    (out / "episodes.md").write_text("\n".join(ep_md))
    stats.box_plot(scored(records), out / "box_recoverable.png", "recoverable")
    groups = {e.id: group_of(e) for e in episodes}
    for k in per_kind:
        stats.box_plot([r for r in scored(records) if groups[r.scenario] == k],
                       out / f"box_{k}.png", "recoverable")
    if unrec:
        unrecoverable_plot(records, out / "unrecoverable.png")
    return doc


def pick_baseline(policies: Sequence[Policy], baseline: str | None) -> tuple[list[Policy], str]:
    """(the policies, with the baseline added if it is not among them; its name).  Default:
    :data:`BASELINE` if it runs, else the first policy."""
    pols = list(policies)
    if baseline is None:
        named = [p for p in pols if p.spec == BASELINE]
        return pols, (named[0].name if named else pols[0].name)
    for p in pols:
        if baseline in (p.spec, p.name):
            return pols, p.name
    extra = resolve_policy(baseline)
    if extra.name in {p.name for p in pols}:
        raise ValueError(f"--baseline {baseline!r} resolves to {extra.name!r}, the name of "
                         "another policy of the run")
    return pols + [extra], extra.name


def levels_of(fidelity: Sequence[str] | None, quick: bool) -> list[str]:
    """The fidelity levels of a run: the given ones (ideal first when present), else every
    level in a full run and the ideal plant alone with --quick."""
    if fidelity is None:
        return ["ideal"] if quick else list(LEVEL_NAMES)
    for lv in fidelity:
        resolve_fidelity(lv)  # an unknown level fails before any work
    return sorted(dict.fromkeys(fidelity), key=lambda x: x != "ideal")


def robustness(records: Sequence[EpisodeRecord], levels: Sequence[str], out: Path,
               n_resamples: int) -> dict[str, Any]:
    """The robustness track: per policy and level, median ITAE* with CI and the paired
    degradation ratio to the ideal plant (``robustness.md``); returns its JSON."""
    rows = summarise_levels(records, levels, n_resamples)
    md = ["# Robustness track: the same policies on each plant fidelity level", "",
          "Recoverable track of the test split; the policies keep their nominal rigid model "
          "and gains (docs/fidelity.md). Degradation: median ITAE*(level) / median "
          "ITAE*(ideal) over the same episodes, paired percentile bootstrap 95 % CI.", "",
          fidelity_markdown(rows), ""]
    (out / "robustness.md").write_text("\n".join(md))
    return {"levels": list(levels), "rows": [fidelity_json_row(r) for r in rows]}


def quick_plants(levels: Sequence[str]) -> list[str]:
    """The levels of a --quick run's FDI per plant: the first (ideal when it runs) and the
    last (the most degraded of a default run), to keep CI's run short: each level more costs
    a calibration and two scorings (~8 s on the reference machine)."""
    return list(dict.fromkeys([levels[0], levels[-1]]))


def fdi_per_plant(suite: Any, levels: Sequence[str], out: Path, quick: bool,
                  progress: bool) -> dict[str, Any]:
    """The FDI per plant (:func:`baselines.benchmark.fdi_plants.measure`: each level's own
    calibration and the ideal one transferred) on the run's levels: ``fdi_plants.json`` and
    ``.md``, and its table appended to ``robustness.md``."""
    doc = fdi_plants.measure(levels, quick=quick, progress=progress, suite=suite)
    fdi_plants.write(doc, out)
    rob = out / "robustness.md"
    rob.write_text(rob.read_text().rstrip("\n") + "\n\n" + fdi_plants.markdown(doc, "##"))
    return doc


def run(out: Path, quick: bool = False, names: Sequence[Any] | None = None,
        progress: bool = True, fdi: bool = True, baseline: str | None = None,
        executor: Any = None, fidelity: Sequence[str] | None = None,
        labels: dict[str, str] | None = None,
        fdi_thresholds: dict[str, Path] | None = None) -> dict[str, Any]:
    """The whole benchmark (policies at each fidelity level, then FDI); returns the
    leaderboard's JSON (the main leaderboard: the first level, ideal when it runs).
    ``labels``: policy spec -> the name its rows carry; ``fdi_thresholds``: level -> a
    thresholds file (:mod:`baselines.benchmark.calibrate`) the FDI is also scored with
    there."""
    t0 = time.perf_counter()
    levels = levels_of(fidelity, quick)
    suite = load_suite(check=not quick)
    policies = relabel(resolve_policies(list(registry.names() if names is None else names)),
                       labels or {})
    policies, base = pick_baseline(policies, baseline)
    episodes = scored_episodes(suite, quick)
    all_records: list[EpisodeRecord] = []
    for lv in levels:
        all_records += evaluate(episodes, policies, executor=executor, progress=progress,
                                fidelity=lv)
    records = [r for r in all_records if r.fidelity == levels[0]]
    t_run = time.perf_counter() - t0
    meta = {"suite": suite.version, "suite_version": suite.version,
            "suite_sha256": suite_sha256(), "split": "test", "quick": quick,
            "controllers": [p.name for p in policies], "baseline": base, "fidelity": levels,
            "policies": [p.describe() for p in policies], "episodes": len(episodes),
            "run_s": round(t_run, 1), **provenance(getattr(executor, "name", "local"))}
    write_records(out, all_records, meta)
    doc = write_report(records, episodes, out, N_RESAMPLES[quick], meta)
    if len(levels) > 1:
        doc["robustness"] = robustness(all_records, levels, out, N_RESAMPLES[quick])
        (out / "leaderboard.json").write_text(json.dumps(doc, indent=1))
    if fdi:
        for lv in levels:
            fdi_bench.run(suite, out, quick=quick, progress=progress, fidelity=lv)
            if lv in (fdi_thresholds or {}):
                fdi_bench.run(suite, out, quick=quick, progress=progress, fidelity=lv,
                              thresholds=fdi_thresholds[lv])
        if len(levels) > 1:
            fdi_per_plant(suite, quick_plants(levels) if quick else levels, out, quick,
                          progress)
    doc["meta"]["total_s"] = round(time.perf_counter() - t0, 1)
    return doc


def _level_file(arg: str) -> tuple[str, Path]:
    """``LEVEL=FILE`` of --fdi-thresholds."""
    level, sep, path = arg.partition("=")
    if not sep or level not in LEVEL_NAMES:
        raise ValueError(f"--fdi-thresholds takes LEVEL=FILE with LEVEL one of "
                         f"{', '.join(LEVEL_NAMES)}, got {arg!r}")
    return level, Path(path)


def main(argv: list[str] | None = None) -> int:
    """``schonflies-benchmark``: the benchmark (``--write``: rewrite the suite file only)."""
    ap = argparse.ArgumentParser(description="The versioned benchmark suite: leaderboard, "
                                 "per-kind tables, unrecoverable track, FDI benchmark.")
    ap.add_argument("--out", type=Path, default=Path("results/benchmark"))
    ap.add_argument("--quick", action="store_true", help="a small subset (CI)")
    ap.add_argument("--controllers", nargs="+", default=None, metavar="POLICY",
                    help="policies: registered names, package.module:Object, SB3 .zip files "
                    "or train.py run directories (default: every registered controller); "
                    "loading a module, zip or run executes its code: score only what you "
                    "trust (a shipped run is checked against its folder's index.json)")
    ap.add_argument("--label", nargs="+", default=[], metavar="POLICY=LABEL",
                    help="the name a policy's rows carry (default: a registered law's label, "
                    "an object's label attribute or its name in the module, a run's base + "
                    "algorithm), e.g. --label mymod:J15='Jin (M~ x1.5)'")
    ap.add_argument("--baseline", default=None,
                    help=f"the policy every other is paired against (default {BASELINE!r} "
                    "if it runs, else the first policy)")
    ap.add_argument("--fidelity", nargs="+", default=None, metavar="LEVEL",
                    help=f"plant fidelity levels ({', '.join(LEVEL_NAMES)}; default: all in "
                    "a full run, ideal with --quick); the main leaderboard is the first "
                    "(ideal when given), robustness.md pairs each level with ideal")
    ap.add_argument("--no-fdi", action="store_true", help="skip the FDI benchmark")
    ap.add_argument("--fdi-thresholds", nargs="+", default=[], metavar="LEVEL=FILE",
                    help="also score the FDI at LEVEL with a thresholds file of that plant "
                    "(schonflies calibrate); outputs fdi_<level>_<design>_cal-<plant>.md")
    ap.add_argument("--report", action=argparse.BooleanOptionalAction, default=None,
                    help="build the web report into OUT/report (default: on a full run; "
                    "needs the report extra)")
    add_arguments(ap)
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--docs", type=Path, default=None, metavar="DIR",
                    help="after a full run, write its tables into DIR/benchmark.md and "
                    "DIR/fidelity.md (their generated blocks; baselines.benchmark.published "
                    "does it from an earlier run)")
    ap.add_argument("--write", action="store_true",
                    help="only rewrite the shipped suite file from its generator")
    ap.add_argument("--counts", action="store_true", help="only print the suite's counts")
    args = ap.parse_args(argv)
    if args.write or args.counts:
        from baselines.suites.benchmark import main as suite_main
        return suite_main(["--write"] if args.write else [])
    if args.docs is not None and args.quick:
        ap.error("--docs publishes a full run: drop --quick")
    try:
        labels = parse_labels(args.label)
        thresholds = dict(_level_file(x) for x in args.fdi_thresholds)
        with make_executor(args.executor, args.ray_address, args.workers) as ex:
            doc = run(args.out, args.quick, args.controllers, not args.no_progress,
                      not args.no_fdi, args.baseline, executor=ex, fidelity=args.fidelity,
                      labels=labels, fdi_thresholds=thresholds)
    except (PolicyError, ValueError, ScenarioError, ConnectionError) as err:
        ap.error(str(err))
    print((args.out / "leaderboard.md").read_text().split("## Per fault kind")[0])
    print(f"wrote {args.out} in {doc['meta']['total_s']} s")
    if args.docs is not None:
        from baselines.benchmark.published import publish

        print("published into " + ", ".join(map(str, publish(args.out, args.docs))))
    if args.report if args.report is not None else not args.quick:
        web_report(args.out, not args.no_progress)
    return 0


def relabel(policies: list[Any], labels: dict[str, str]) -> list[Any]:
    """``policies`` with the names ``labels`` gives their specs.

    :raises ValueError: a label for a policy that does not run, or two policies one name."""
    unknown = set(labels) - {p.spec for p in policies}
    if unknown:
        raise ValueError(f"--label names policies that do not run: {sorted(unknown)}; "
                         f"running: {[p.spec for p in policies]}")
    for p in policies:
        p.name = labels.get(p.spec, p.name)
    names = [p.name for p in policies]
    if len(set(names)) != len(names):
        raise ValueError(f"two policies would share a name: {names}")
    return policies


def parse_labels(items: Sequence[str]) -> dict[str, str]:
    """``POLICY=LABEL`` items (``--label``) as {policy spec: label}."""
    out = {}
    for item in items:
        spec, sep, label = item.rpartition("=")
        if not sep or not spec or not label.strip():
            raise ValueError(f"--label takes POLICY=LABEL, got {item!r}")
        out[spec] = label.strip()
    return out


def web_report(out: Path, progress: bool) -> Path | None:
    """The static web report of the run (``out/report/index.html``), if its extra is there."""
    try:
        from baselines.report.build import build_report
    except ImportError as err:
        print(f"no web report ({err.name} is missing): pip install -e \".[report]\" and run "
              f"python -m baselines.report {out}")
        return None
    index = build_report(out, out / "report", progress=progress)
    print(f"web report: {index} (a static folder: open it from disk or publish it as is)")
    return index


__all__ = ["BASELINE", "main", "parse_labels", "pick_baseline", "relabel", "run",
           "run_policies", "write_report"]
