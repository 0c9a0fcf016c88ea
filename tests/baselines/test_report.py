"""The web report's data (baselines.report): its numbers are the records', its intervals the
project's statistics, its aggregates rliable's, its bad-input errors clear, its writes whole.
The pages in a real browser: test_report_browser.py."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rliable")
pytest.importorskip("plotly")
pytest.importorskip("jinja2")

from baselines import stats  # noqa: E402
from baselines.report import ReportInputError, aggregate, build_report, tables  # noqa: E402
from baselines.report.inputs import read_results  # noqa: E402
from baselines.report.params import ReportParams  # noqa: E402

pytestmark = pytest.mark.slow


def _embedded(report: Path) -> dict:
    html = (report / "index.html").read_text()
    start = html.index('<script id="report-data" type="application/json">')
    body = html[start:].split(">", 1)[1].split("</script>", 1)[0]
    return json.loads(body)


def _records(results: Path) -> list[dict]:
    return [json.loads(x) for x in (results / "records.jsonl").read_text().splitlines()]


def test_embedded_records_are_the_records(results_dir: Path, report_dir: Path) -> None:
    d = _embedded(report_dir)
    recs = _records(results_dir)
    cols = d["records"]["columns"]
    assert len(d["records"]["rows"]) == len(recs)
    for row, r in zip(d["records"]["rows"], recs, strict=True):
        e = dict(zip(cols, row, strict=True))
        assert d["policies"][e["policy"]] == r["policy"]
        for k in ("scenario", "track", "kind", "path", "itae_star", "lost", "chatter"):
            assert e[k] == r[k]


def test_main_intervals_are_stats_summarise(results_dir: Path, report_dir: Path) -> None:
    """The whole recoverable track shows baselines.stats.summarise's median CI and win rate
    (the benchmark's leaderboard numbers) for every policy."""
    d = _embedded(report_dir)
    recs = [r for r in _records(results_dir) if r["track"] == "recoverable"]
    ers = [stats.EpisodeRecord(r["policy"], r["scenario"], r["track"], r["itae_star"],
                               r["lost"], r["lost_at"] if r["lost"] else None, r["itase"],
                               r["iase"]) for r in recs]
    p = ReportParams()
    summ = stats.summarise(ers, d["baseline"], n_resamples=p.n_resamples, seed=p.seed)
    view = d["views"]["track=recoverable"]
    for s in summ.policies:
        assert view[s.policy]["median"] == [s.median.estimate, s.median.low, s.median.high]
        if s.comparison is not None:
            w = s.comparison.win_rate
            assert view[s.policy]["win"] == [w.estimate, w.low, w.high]


def _rliable_median_ci(x: np.ndarray) -> np.ndarray:
    from rliable import library as rly
    from rliable import metrics

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # arch: random_state deprecated
        np.random.seed(1)  # noqa: NPY002 (arch draws from the global state)
        # one run per episode: the episodes are the tasks, resampled (task bootstrap)
        _, ci = rly.get_interval_estimates({"p": x[None, :]}, metrics.aggregate_median,
                                           reps=4000, task_bootstrap=True)
    return ci["p"][:, 0]


def test_rliable_and_stats_agree_on_the_median(results_dir: Path, report_dir: Path) -> None:
    """rliable's median against baselines.stats' (what the report shows): the same estimate
    on every policy's recoverable ITAE*; and on a 301-episode lognormal sample (ITAE*'s
    spread over decades) the two independent percentile bootstraps put each bound within
    two order statistics of each other."""
    from rliable import metrics

    view = _embedded(report_dir)["views"]["track=recoverable"]
    recs = [r for r in _records(results_dir) if r["track"] == "recoverable"]
    for policy in sorted({r["policy"] for r in recs}):
        x = np.array([r["itae_star"] for r in recs if r["policy"] == policy])
        assert metrics.aggregate_median(x[None, :]) == view[policy]["median"][0]
    x = np.exp(np.random.default_rng(3).normal(-4.0, 1.5, 301))
    ours = stats.median_ci(x, n_resamples=9999)
    srt = np.sort(x)
    for theirs, bound in zip(_rliable_median_ci(x), (ours.low, ours.high), strict=True):
        k = int(np.searchsorted(srt, bound))
        assert srt[k - 2] <= theirs <= srt[k + 2], (theirs, bound)


def test_closed_forms_are_rliables(results_dir: Path) -> None:
    """The probability-of-improvement matrix and the score distribution, evaluated in closed
    form for speed, equal rliable's own functions on every pair / threshold."""
    from rliable import library as rly
    from rliable import metrics

    res = read_results(results_dir)
    scores, keys = aggregate.score_matrices(res.records, res.policies, res.meta["baseline"])
    assert len(keys) >= 5
    names, m = aggregate.improvement_matrix(scores)
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            assert m[i, j] == pytest.approx(
                metrics.probability_of_improvement(scores[a], scores[b]), abs=1e-12)
    t = aggregate.taus(ReportParams())
    for s in scores.values():
        np.testing.assert_array_equal(aggregate.score_distribution(s, t),
                                      rly.score_distributions(s, t))
    # the baseline's normalised score is 1 on every episode: IQM 1, optimality gap 0
    est = aggregate.interval_estimates(scores, ReportParams(rliable_reps=50))
    assert est[res.meta["baseline"]]["iqm"] == [1.0, 1.0, 1.0]
    assert est[res.meta["baseline"]]["optimality_gap"] == [0.0, 0.0, 0.0]


def test_isolation_counts_partition_the_runs(results_dir: Path) -> None:
    """The per-actuator isolation matrix of the records' fdi: each actuator's row splits
    the policy's runs with FDI, its faulty columns the runs where it was faulty, and the
    isolated column never exceeds the runs whose fdi names it."""
    from baselines.report.figures import isolation_counts

    recs = [r for r in _records(results_dir) if r["policy"] == "ANFITSM-TDE"]
    assert all(r["fdi"] is not None for r in recs)
    m = isolation_counts(recs, "ANFITSM-TDE")
    for a in range(1, 5):
        assert m[a - 1].sum() == len(recs)
        assert m[a - 1, :2].sum() == sum(a in r["actuators"] for r in recs)
        assert m[a - 1, 0] + m[a - 1, 2] == sum(a in r["fdi"]["isolated"] for r in recs)
    assert m[:, 0].sum() > 0  # some fault was isolated on these episodes


def test_views_cover_each_single_filter(results_dir: Path, report_dir: Path) -> None:
    d = _embedded(report_dir)
    res = read_results(results_dir)
    for track, values in (("recoverable", tables.filter_options(res.records)["kind"]),):
        for v in values:
            n = {p: sum(r["policy"] == p and r["track"] == track and r["kind"] == v
                        for r in res.records) for p in res.policies}
            view = d["views"].get(tables.view_key(track, "kind", v), {})
            for p, k in n.items():
                assert (view[p]["n"] if p in view else 0) == k


def test_episode_pages_resimulate_the_records(report_dir: Path) -> None:
    man = json.loads((report_dir / "report.json").read_text())
    eps = man["episodes"]
    done = [e for e in eps if e["resimulated"]]
    # every kind re-simulates: compiled laws on the runner, the user's Python controller
    # and the residual agent on the engine's vector loop (baselines.engine.loop.trace_vector)
    assert {e["policy"] for e in done} == {"ANFITSM-TDE", "CTC", "SMC", "PD (user, Python)",
                                           "ANFITSM-TDE + PPO (ppo_anfitsm_s0)"}
    assert ("CTC", "v1-test-0002") in {(e["policy"], e["scenario"]) for e in eps}
    for e in done:
        # the torch agent too: its page re-runs the record's own batch of episodes (its
        # float32 inference depends on the batch, evaluation_batch)
        assert e["itae_match"], e
        assert (report_dir / e["href"].replace(".html", ".gif")).stat().st_size > 10_000
    assert all(e["resimulated"] for e in eps)


def test_evaluation_batch_is_the_engines(results_dir: Path) -> None:
    """The batch a page re-runs is the chunk the evaluation engine ran the record in
    (baselines.engine.evaluate.chunks of the episodes evaluate was given), rebuilt from the
    records file alone; a compiled law's is its own episode."""
    from report_records import pick_episodes

    from baselines.engine.evaluate import chunks
    from baselines.engine.policies import Policy
    from baselines.report.episodes import evaluation_batch

    recs = read_results(results_dir).records
    eps = pick_episodes()
    agents = 0
    for r in recs:
        got = evaluation_batch(r, recs)
        if r["policy_kind"] == "compiled":
            assert got == [r["scenario"]]
            continue
        agents += 1
        pol = Policy(name=r["policy"], spec=r["policy_spec"], kind=r["policy_kind"], obj=None)
        want = [[e.id for e in c["episodes"]] for c in chunks([pol], eps)]
        assert got in want and r["scenario"] in got
    assert agents == 2 * len(eps)  # the user's Python PD and the residual agent


def test_pages_of_one_batch_are_one_run(results_dir: Path, tmp_path: Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """The Python PD's pages on three episodes of one batch re-run that batch once (and
    each matches its record); the baseline's pages are their own."""
    from baselines.report import episodes

    src = tmp_path / "res"
    src.mkdir()
    keep = ("ANFITSM-TDE", "PD (user, Python)")
    recs = [r for r in _records(results_dir) if r["policy"] in keep]
    (src / "records.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    meta = json.loads((results_dir / "meta.json").read_text())
    meta.update(policies=[p for p in meta["policies"] if p["name"] in keep],
                n_records=len(recs))
    (src / "meta.json").write_text(json.dumps(meta))
    pd = [r for r in recs if r["policy"] == keep[1]]
    batch = episodes.evaluation_batch(next(r for r in pd if r["family"] == "paper"), pd)
    assert len(batch) >= 3
    runs = []

    def counted(rs, eps):
        runs.append(([r["scenario"] for r in rs], [e.id for e in eps]))
        return episodes.resimulate_engine(rs, eps)

    monkeypatch.setitem(episodes.RESIMULATORS, "python", counted)
    extra = [f"{keep[1]}:{s}" for s in batch[:2]]
    build_report(src, tmp_path / "r", extra_episodes=extra, progress=False)
    mine = [e for e in json.loads((tmp_path / "r" / "report.json").read_text())["episodes"]
            if e["policy"] == keep[1]]
    assert all(e["itae_match"] for e in mine)
    assert len(mine) >= 3 and len(runs) == len({tuple(b) for _, b in runs})
    assert next(scs for scs, b in runs if b == batch) == [
        e["scenario"] for e in mine if e["scenario"] in batch]


def test_the_gif_decodes_to_its_frames(tmp_path: Path) -> None:
    """Frames of fewer colours than the palette, all in the first and last frame, come back
    from the file pixel for pixel: the changed-pixels-only encoding loses nothing."""
    from PIL import Image

    from baselines.report.episodes import save_gif

    rng = np.random.default_rng(0)
    colours = rng.integers(0, 256, (12, 3), dtype=np.uint8)
    frames = []
    for _ in range(6):  # 12 flat blocks that move from frame to frame, overlapping
        f = np.full((48, 64, 3), 255, np.uint8)
        for c in colours:
            y, x = rng.integers(0, 44), rng.integers(0, 60)
            f[y:y + 4, x:x + 4] = c
        frames.append(f)
    for c in colours:  # every colour visible in the first and the last frame
        assert (frames[0] == c).all(axis=2).any() and (frames[-1] == c).all(axis=2).any()
    path = save_gif(frames, tmp_path / "a.gif", ReportParams())
    with Image.open(path) as im:
        assert im.n_frames == len(frames)
        for k, f in enumerate(frames):
            im.seek(k)
            np.testing.assert_array_equal(np.asarray(im.convert("RGB")), f)


def test_report_is_reproducible(results_dir: Path, tmp_path: Path) -> None:
    a = build_report(results_dir, tmp_path / "a", episode_pages_on=False, progress=False)
    b = build_report(results_dir, tmp_path / "b", episode_pages_on=False, progress=False)
    ja, jb = (json.loads((x.parent / "report.json").read_text()) for x in (a, b))
    assert ja["aggregate"] == jb["aggregate"]
    assert _embedded(a.parent)["views"] == _embedded(b.parent)["views"]


def _copy(results_dir: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "res"
    shutil.copytree(results_dir, dst)
    return dst


@pytest.mark.parametrize("case, match", [
    ("missing", r"no such results folder"),
    ("no_records", r"records\.jsonl: missing"),
    ("empty", r"records\.jsonl: empty"),
    ("schema", r"meta\.json: field 'schema' is 0; this report reads schema 1"),
    ("suite", r"meta\.json: field 'suite_version' is 'v0'"),
    ("field", r"records\.jsonl:3: record lacks the field 'track'"),
    ("type", r"records\.jsonl:1: field 'itae_star' must be a finite number"),
])
def test_bad_input_is_named_and_leaves_the_old_report(results_dir: Path, tmp_path: Path,
                                                      case: str, match: str) -> None:
    src = _copy(results_dir, tmp_path)
    out = tmp_path / "report"
    out.mkdir()
    (out / "index.html").write_text("previous report")
    lines = (src / "records.jsonl").read_text().splitlines()
    meta = json.loads((src / "meta.json").read_text())
    if case == "missing":
        shutil.rmtree(src)
    elif case == "no_records":
        (src / "records.jsonl").unlink()
    elif case == "empty":
        (src / "records.jsonl").write_text("\n")
    elif case in ("schema", "suite"):
        meta.update({"schema": 0} if case == "schema" else {"suite_version": "v0"})
        (src / "meta.json").write_text(json.dumps(meta))
    else:
        rec = json.loads(lines[2 if case == "field" else 0])
        rec.pop("track") if case == "field" else rec.update(itae_star="0.1")
        lines[2 if case == "field" else 0] = json.dumps(rec)
        (src / "records.jsonl").write_text("\n".join(lines))
    with pytest.raises(ReportInputError, match=match):
        build_report(src, out, progress=False)
    assert (out / "index.html").read_text() == "previous report"
    assert not list(tmp_path.glob(".report.tmp-*"))


def test_a_failure_midway_leaves_nothing_half_written(results_dir: Path, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    from baselines.report import figures

    def boom(*a: object, **k: object) -> None:
        raise RuntimeError("figure failed")

    monkeypatch.setattr(figures, "fdi_roc", boom)
    out = tmp_path / "report"
    with pytest.raises(RuntimeError, match="figure failed"):
        build_report(results_dir, out, episode_pages_on=False, progress=False)
    assert not out.exists()
    assert not list(tmp_path.iterdir())


def test_unknown_episode_is_an_error(results_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="no record of policy 'nobody'"):
        build_report(results_dir, tmp_path / "r", extra_episodes=["nobody:v1-test-0002"],
                     progress=False)
    assert not (tmp_path / "r").exists()


def test_the_fdi_page_shows_the_per_plant_table(results_dir: Path, tmp_path: Path) -> None:
    """With the run's fdi_plants.json (a benchmark run over several levels, or fdi_plants
    --out), the FDI page has one table row per stored row (fdi_plants.table_rows), in order;
    without it, no such table."""
    import re

    from test_fdi_plants import synthetic

    src = _copy(results_dir, tmp_path)
    doc = synthetic()
    (src / "fdi_plants.json").write_text(json.dumps(doc))
    page = (build_report(src, tmp_path / "r", episode_pages_on=False, progress=False).parent
            / "fdi.html").read_text()
    table = page.split("Per plant fidelity level")[1].split("</table>")[0]
    rows = re.findall(r"<tr><td>(\w+)</td><td>(\w+)</td>", table)
    assert rows == [(r["level"], r["calibration"]) for r in doc["table"]]
    assert "10.0 % [5.0, 15.0] (1/10)" in table and "54.8" in table
    assert "0.801 [0.791, 0.811]" in table
    bare = (build_report(results_dir, tmp_path / "b", episode_pages_on=False,
                         progress=False).parent / "fdi.html").read_text()
    assert "Per plant fidelity level" not in bare
