"""Building the static report: every page into a temporary folder, then moved into place.

The output folder holds ``index.html`` (leaderboard), ``aggregate.html`` (rliable),
``fdi.html`` (with an ``fdi.json``), ``rl.html`` (with agents that have a ``run_dir``),
``episodes.html`` and ``episodes/*.html`` + ``*.gif``, ``assets/`` (Plotly's offline bundle,
the stylesheet and the table script) and ``report.json`` (what was built, the episode
checks).  Nothing refers outside the folder: it opens from ``file://`` with no network.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import shutil
import sys
from collections.abc import Sequence
from datetime import datetime, timezone
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from baselines import stats
from baselines.report import aggregate, episodes, figures, rl, tables
from baselines.report.inputs import Results, read_results
from baselines.report.params import ReportParams

EPISODE_ROWS = 1000
"""chosen: episodes listed at once in the index's episode table (the full suite has 927)."""


def _env() -> Any:
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("baselines.report", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]),
                             undefined=jinja2.StrictUndefined)
    env.globals.update(fmt=lambda x: stats.format_number(x, 3), pct=_pct)
    return env


def _pct(d: dict[str, Any]) -> str:
    return (f"{100 * d['estimate']:.1f} % [{100 * d['low']:.1f}, {100 * d['high']:.1f}] "
            f"({d.get('k', '?')}/{d.get('n', '?')})")


def provenance(res: Results, params: ReportParams) -> dict[str, Any]:
    """What every page's footer shows (meta.json's provenance, the report's own)."""
    m = res.meta
    return {"suite_version": m["suite_version"], "suite_sha256": m.get("suite_sha256", "?"),
            "suite_hash_ok": res.suite_hash_ok, "git_revision": m.get("git_revision", "?"),
            "date": m.get("date", "?"), "command": m.get("command", "?"),
            "executor": m.get("executor", "?"), "machine": m.get("machine") or {},
            "packages": m.get("packages") or {}, "seed": params.seed,
            "built": datetime.now(timezone.utc).isoformat(timespec="seconds")}


def slug(policy: str, scenario: str) -> str:
    """A file name for an episode page."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{policy}__{scenario}").strip("_")


class Site:
    """The pages being written into one (temporary) folder."""

    def __init__(self, out: Path, res: Results, params: ReportParams) -> None:
        self.out, self.res, self.params = out, res, params
        self.env = _env()
        self.common = {"prov": provenance(res, params), "has_fdi": res.fdi is not None,
                       "has_rl": False}

    def page(self, name: str, template: str, title: str, plots: Sequence[str] = (),
             **ctx: Any) -> Path:
        depth = name.count("/")
        html = self.env.get_template(template).render(
            **self.common, title=title, plots=list(plots), root="../" * depth, **ctx)
        path = self.out / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(html, encoding="utf-8")
        return path


def write_assets(out: Path) -> None:
    """Plotly's offline bundle, the stylesheet and the table script into ``assets/``."""
    from plotly.offline import get_plotlyjs

    assets = out / "assets"
    assets.mkdir(parents=True, exist_ok=True)
    (assets / "plotly.min.js").write_text(get_plotlyjs(), encoding="utf-8")
    for name in ("report.js", "report.css"):
        src = resources.files("baselines.report").joinpath("static", name)
        (assets / name).write_text(src.read_text(encoding="utf-8"), encoding="utf-8")


def index_page(site: Site, pages: dict[str, str]) -> None:
    """The leaderboard with its filters, from the embedded records."""
    res, p = site.res, site.params
    pols = res.policies
    views, note = tables.intervals(res.records, pols, res.meta["baseline"], p)
    kinds = {d["name"]: d.get("kind", "?") for d in res.meta["policies"]}
    for r in res.records:
        kinds[r["policy"]] = r["policy_kind"]
    data = {"policies": pols, "baseline": res.meta["baseline"], "views": views,
            "records": tables.embedded(res.records, pols), "facets": list(tables.FACETS),
            "rel_tol": stats.REL_TOL, "kinds": kinds, "pages": pages,
            "admissible": {d["name"]: d.get("admissible") for d in res.meta["policies"]},
            "episode_rows": EPISODE_ROWS}
    box = figures.html(figures.itae_box(res.records, pols), "plot-box")
    site.page("index.html", "index.html.j2", "Leaderboard", plots=[box], box=box, data=data,
              baseline=res.meta["baseline"], filters=tables.filter_options(res.records),
              n_records=len(res.records), main_note=note)


def aggregate_page(site: Site) -> dict[str, Any]:
    """rliable's IQM, optimality gap, performance profiles, probability of improvement."""
    res, p = site.res, site.params
    scores, keys = aggregate.score_matrices(res.records, res.policies, res.meta["baseline"])
    est = aggregate.interval_estimates(scores, p)
    plots = []
    if est:
        names, m = aggregate.improvement_matrix(scores)
        plots = [figures.html(figures.aggregate_intervals(est), "plot-aggregate"),
                 figures.html(figures.performance_profiles(est, aggregate.taus(p)),
                              "plot-profiles"),
                 figures.html(figures.improvement_heatmap(names, m), "plot-improvement")]
    site.page("aggregate.html", "aggregate.html.j2", "Aggregates (rliable)", plots=plots,
              estimates=est, n_tasks=len(keys), baseline=res.meta["baseline"],
              reps=int(p.rliable_reps), seed=p.seed)
    return est


def fdi_page(site: Site) -> None:
    """ROC with the operating point, detection delays, isolation confusion matrix."""
    fdi = site.res.fdi
    plots = [figures.html(figures.fdi_roc(fdi, rl.base_label(fdi.get("controller", "?"))),
                          "plot-roc"),
             figures.html(figures.fdi_delays(fdi), "plot-delays"),
             figures.html(figures.fdi_confusion(fdi), "plot-confusion")]
    recs = site.res.records
    with_fdi = [p for p in site.res.policies if any(r["policy"] == p and r.get("fdi")
                                                     for r in recs)]
    if with_fdi:  # the baseline's runs if it has FDI records, else the first policy's
        who = site.res.meta["baseline"] if site.res.meta["baseline"] in with_fdi else with_fdi[0]
        plots.append(figures.html(figures.fdi_isolation(recs, who), "plot-isolation"))
    site.page("fdi.html", "fdi.html.j2", "Fault detection and isolation", plots=plots,
              fdi=fdi, controller=rl.base_label(fdi.get("controller", "?")),
              plants=fdi_plants(site.res.root))


def fdi_plants(root: Path) -> dict[str, Any] | None:
    """``fdi_plants.json`` of the results folder (python -m baselines.benchmark.fdi_plants, or
    a benchmark run over several levels: each level with its own calibration and with the
    ideal one; its ``table``, the rows the docs' table is rendered from), or None."""
    path = root / "fdi_plants.json"
    if not path.is_file():
        return None
    doc = json.loads(path.read_text())
    rows = doc.get("table")  # fdi_plants.table_rows, stored by the run (the docs' rows)
    if rows is None:  # written before the rows were stored: rerun fdi_plants --from RUN
        return None
    return {"design": doc["design"], "n_clean": doc["n_clean"], "n_faulty": doc["n_faulty"],
            "quick": bool(doc.get("quick")), "rows": rows}


def rl_page(site: Site) -> bool:
    """Learning curves over seeds with bands, each agent's ratio to its base."""
    groups = rl.curves(site.res.meta, site.res.root)
    if not groups:
        return False
    bands = {g: rl.band(runs) for g, runs in groups.items()}
    ratios = rl.ratios(site.res.records, groups, site.params)
    plots = [figures.html(figures.learning_curves(groups, bands), "plot-learning")]
    if any(r["ratio"] is not None for r in ratios):
        plots.append(figures.html(figures.ratio_bars(ratios), "plot-ratio"))
    site.page("rl.html", "rl.html.j2", "Reinforcement learning", plots=plots, ratios=ratios)
    return True


def _fields(rec: dict[str, Any]) -> list[tuple[str, str]]:
    keys = ("policy", "policy_spec", "policy_kind", "scenario", "split", "track", "family",
            "kind", "level", "path", "actuators", "fidelity", "seed", "itae_star", "lost",
            "lost_at", "chatter", "saturation_share", "fdi")
    return [(k, json.dumps(rec.get(k)) if isinstance(rec.get(k), (list, dict)) else
             str(rec.get(k))) for k in keys]


@functools.lru_cache(maxsize=1)
def suite_episodes() -> dict[str, Any]:
    """The suite's episodes by id, loaded once per process (0.25 s a load)."""
    from baselines.suites.benchmark import load_suite

    return {e.id: e for e in load_suite(check=False).episodes}


def render_batch(payload: dict[str, Any]) -> list[dict[str, Any]]:
    """Re-simulate the episode pages of one evaluation batch (one run for all of them,
    :func:`baselines.report.episodes.evaluation_batch`), write their GIFs, return each
    page's plot and checks (module-level, picklable payload: an executor's ``map`` may run
    it in another process)."""
    recs, p = payload["records"], payload["params"]
    suite = suite_episodes()
    lacking = [s for s in payload["batch"] if s not in suite]
    notes: list[str | None] = []
    for rec in recs:
        if rec["scenario"] not in suite:
            notes.append("scenario is not an episode of this suite")
        elif lacking:
            notes.append(f"the batch the engine ran this episode in holds scenarios that "
                         f"are not episodes of this suite: {lacking[:3]}")
        else:
            notes.append(episodes.can_resimulate(rec))
    todo = [k for k, why in enumerate(notes) if why is None]
    traces: dict[int, episodes.Trace] = {}
    if todo:
        run = episodes.RESIMULATORS[recs[0]["policy_kind"]]
        got = run([recs[k] for k in todo], [suite[s] for s in payload["batch"]])
        traces = dict(zip(todo, got, strict=True))
    return [{"note": why} if why is not None else
            _render_page(recs[k], suite[recs[k]["scenario"]], traces[k], payload["gifs"][k],
                         payload["thresholds"], p)
            for k, why in enumerate(notes)]


def _render_page(rec: dict[str, Any], ep: Any, trace: episodes.Trace, gif: str,
                 thresholds: Any, p: ReportParams) -> dict[str, Any]:
    """One re-simulated episode's GIF, plot and checks."""
    flags, first = episodes.alarms(trace, thresholds)
    onsets = {f.actuator: f.onset for f in ep.scenario.faults}
    every = max(1, math.ceil(len(trace.t) / p.max_points))
    alarm = (rec.get("fdi") or {}).get("alarm_time")
    plot = figures.html(figures.episode(trace, onsets, first, alarm, every), "plot-episode")
    path = Path(gif)
    path.parent.mkdir(parents=True, exist_ok=True)
    episodes.write_gif(trace, ep, flags, first, path, p)
    return {"note": None, "plot": plot, "gif": path.name,
            "check": {"ok": episodes.itae_matches(trace, rec, p), "resim": trace.itae_star,
                      "record": rec["itae_star"], "rtol": p.itae_rtol},
            "alarms": [None if np.isnan(a) else float(a) for a in first]}


def episode_page(site: Site, rec: dict[str, Any], done: dict[str, Any]) -> dict[str, Any]:
    """One episode page from :func:`render_batch`'s result; its index entry."""
    name = f"episodes/{slug(rec['policy'], rec['scenario'])}.html"
    why, check = done["note"], done.get("check")
    info = {"policy": rec["policy"], "scenario": rec["scenario"], "href": name,
            "itae_star": rec["itae_star"], "resimulated": why is None, "note": why,
            "status": why or ("ITAE* equal" if check["ok"] else "ITAE* DIFFERS")}
    if check is not None:
        info.update(itae_match=check["ok"], itae_resimulated=check["resim"],
                    alarms=done["alarms"])
    site.page(name, "episode.html.j2", f"{rec['policy']} on {rec['scenario']}",
              plots=[done["plot"]] if why is None else [], fields=_fields(rec), note=why,
              check=check, gif=done.get("gif"))
    return info


def _local_map(fn: Any, items: Sequence[Any], desc: str | None = None,
               progress: bool = True) -> list[Any]:
    return [fn(x) for x in tqdm(items, desc=desc, disable=not progress, leave=False)]


def episode_pages(site: Site, extra: Sequence[str], progress: bool,
                  executor: Any = None) -> list[dict[str, Any]]:
    """The selected episode pages and their index; ``executor``: anything with the
    evaluation engine's ``map(fn, items, desc=None) -> list`` (default: a plain loop), one
    item per evaluation batch (the pages that share one are re-simulated by one run)."""
    res = site.res
    pairs = episodes.select(res.records, res.policies, extra)
    by = {(r["policy"], r["scenario"]): r for r in res.records if r["fidelity"] == "ideal"}
    fdi = res.fdi
    thr = None if fdi is None else fdi["operating_point"]["thresholds"]
    groups: dict[tuple[Any, ...], dict[str, Any]] = {}
    where = []  # (group key, index in it) of each page
    for pair in pairs:
        rec = by[pair]
        batch = episodes.evaluation_batch(rec, res.records)
        key = (rec["policy"], rec["fidelity"], *batch)
        g = groups.setdefault(key, {"records": [], "gifs": [], "batch": batch,
                                    "params": site.params, "thresholds": thr})
        where.append((key, len(g["records"])))
        g["records"].append(rec)
        g["gifs"].append(str(site.out / "episodes" / f"{slug(*pair)}.gif"))
    items = list(groups.values())
    if executor is None:
        done = _local_map(render_batch, items, "episode pages", progress)
    else:
        done = executor.map(render_batch, items, desc="episode pages")
    results = dict(zip(groups, done, strict=True))
    out = [episode_page(site, by[pair], results[key][k])
           for pair, (key, k) in zip(pairs, where, strict=True)]
    site.page("episodes.html", "episodes.html.j2", "Episode pages", pages=out)
    return out


def _replace(tmp: Path, out: Path) -> None:
    """Move the finished folder into place (the old one, if any, only after)."""
    old = out.with_name(f".{out.name}.old-{os.getpid()}")
    if out.exists():
        out.rename(old)
    tmp.rename(out)
    if old.exists():
        shutil.rmtree(old)


def build_report(results_dir: str | Path, out_dir: str | Path = "report", *,
                 extra_episodes: Sequence[str] = (), episode_pages_on: bool = True,
                 params: ReportParams | None = None, progress: bool = True,
                 executor: Any = None) -> Path:
    """Build the static report of ``results_dir`` into ``out_dir``; returns its index.html.

    The folder is validated first (:func:`baselines.report.inputs.read_results`), every
    page is written into a temporary sibling folder, and only a complete report replaces
    ``out_dir``: a failure leaves the previous report (or none), never a partial one.

    :param extra_episodes: ``POLICY:SCENARIO`` pairs to add to the default episode pages.
    :param episode_pages_on: build the episode pages (re-simulation and animation).
    :param executor: runs the episode pages' re-simulations (the evaluation engine's
        ``Executor``: ``map(fn, items, desc=None)``); default a plain loop here.
    :raises ReportInputError: a results folder that is missing, empty or of another
        schema or suite version.
    """
    p = params or ReportParams()
    res = read_results(results_dir)
    out = Path(out_dir).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        site = Site(tmp, res, p)
        site.common["has_rl"] = bool(rl.curves(res.meta, res.root))
        write_assets(tmp)
        eps = (episode_pages(site, extra_episodes, progress, executor) if episode_pages_on
               else [])
        pages = {f"{e['policy']}|{e['scenario']}": e["href"] for e in eps}
        index_page(site, pages)
        est = aggregate_page(site)
        if res.fdi is not None:
            fdi_page(site)
        if site.common["has_rl"]:
            rl_page(site)
        manifest = {"results": str(Path(results_dir).resolve()), "episodes": eps,
                    "aggregate": est, "params": {k: getattr(p, k) for k in
                                                 p.__dataclass_fields__}}
        (tmp / "report.json").write_text(json.dumps(manifest, indent=1))
        _replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    bad = [e for e in eps if e.get("itae_match") is False]
    if bad:
        print(f"report: re-simulated ITAE* differs from the record on {len(bad)} episode "
              f"page(s): {[(e['policy'], e['scenario']) for e in bad]}", file=sys.stderr)
    return out / "index.html"


__all__ = ["build_report", "provenance", "slug"]
