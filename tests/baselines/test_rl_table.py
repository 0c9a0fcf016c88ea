"""The RL benchmark table (``python -m baselines.rl.table``, rows by baselines.stats.runs).

Synthetic leaderboard outputs (records.json written as baselines.rl.leaderboard writes it:
an EpisodeRecord's dict, the residual's fields and the ``run``) with known ratios check the
statistics by their statistics: the ratio CI's coverage, the probability of improvement at
~1 for a uniformly better algorithm and ~0.5 for an equal one.  Then the files: the docs
block between its markers and idempotent, bad input as one line and exit 2, the report's
RL page rows the table's own, and one end-to-end pass over the real leaderboard.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from baselines.engine.records import EpisodeRecord
from baselines.report import rl as report_rl
from baselines.report.params import ReportParams
from baselines.rl import table
from baselines.stats import runs as runstats

BASE = "anfitsm"
N_EPISODES = 30
SEEDS = (0, 8, 16)


def _records(run: str, agent: str, ratio: float, rng: np.random.Generator,
             base_itae: np.ndarray, noise: float = 0.05) -> list[dict]:
    """The base alone's and the agent's records of one run, as the leaderboard writes them:
    the agent's ITAE* = the base's x ``ratio`` x lognormal noise (median 1), so the ratio of
    the population medians is exactly ``ratio``."""
    agent_itae = base_itae * ratio * np.exp(noise * rng.standard_normal(base_itae.size))
    out = []
    for name, itae in ((f"{BASE} alone", base_itae), (agent, agent_itae)):
        for i, v in enumerate(itae):
            rec = EpisodeRecord(policy=name, scenario=f"test-{i:03d}", track="recoverable",
                                itae_star=float(v), itae=float(v), itase=float(v),
                                iase=float(v), chatter=0.01, chatter_budget=0.1,
                                policy_kind="residual", split="test", family="bias",
                                kind="bias", path="paper", seed=i)
            out.append(rec.to_dict() | {"residual_rms": 0.0 if name.endswith("alone") else 1.0,
                                        "residual_unit": "rad/s^2", "run": run})
    return out


def _run_dir(root: Path, algo: str, seed: int, *, ratio_column: bool = True) -> Path:
    """A train.py run directory: run.json (two training segments) and evaluations.csv."""
    run = root / f"{algo}_{BASE}_s{seed}"
    run.mkdir(parents=True)
    meta = {"algo": algo, "base": BASE, "seed": seed, "timesteps": 200_000,
            "timesteps_done": 200_000,
            "segments": [{"start": 0, "end": 100_000, "wall_s": 30.0, "cpu_s": 20.0},
                         {"start": 100_000, "end": 200_000, "wall_s": 50.0, "cpu_s": 30.0}]}
    (run / "run.json").write_text(json.dumps(meta))
    cols = ["timesteps", "mean_itae_charged"] + (["ratio_to_base"] if ratio_column else [])
    with (run / "evaluations.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for t, y in ((0, 1.0), (100_000, 0.8 + 0.01 * seed), (200_000, 0.5)):
            w.writerow([t, y * 0.02] + ([y] if ratio_column else []))
    return run


def _leaderboard(tmp: Path, ratios: dict[str, float], seed: int = 1) -> tuple[Path, list[Path]]:
    """A leaderboard output folder of len(ratios) algorithms x 3 seeds x 30 episodes (one
    base draw shared by every run, as the leaderboard's cache shares it) and its runs."""
    rng = np.random.default_rng(seed)
    base_itae = np.exp(rng.normal(np.log(0.02), 1.0, N_EPISODES))
    out, runs, recs, adm = tmp / "lb", [], [], {}
    for algo, ratio in ratios.items():
        for s in SEEDS:
            run = _run_dir(tmp / "runs", algo, s, ratio_column=algo == "ppo")
            runs.append(run)
            recs += _records(str(run), f"{BASE} + {algo} ({run.name}, final)", ratio, rng,
                             base_itae)
            adm[run.name] = {"agent": {"admissible": s != 16}, "base": {"admissible": True}}
    out.mkdir()
    (out / "records.json").write_text(json.dumps(recs, indent=1))
    (out / "admissibility.json").write_text(json.dumps(adm))
    return out, runs


def test_the_ratio_ci_covers_the_known_ratio() -> None:
    """Over 40 synthetic agents (true ratio 0.6), the 95 % CI covers 0.6 at about its rate."""
    rng = np.random.default_rng(7)
    agents, recs = [], []
    for k in range(40):
        base = np.exp(rng.normal(np.log(0.02), 1.0, N_EPISODES))
        name = f"agent {k}"
        recs += _records(f"r{k}", name, 0.6, rng, base, noise=0.3)
        agents.append(runstats.AgentRun(policy=name, base=f"{BASE} alone", algo="ppo",
                                        base_label="ANFITSM-TDE", seed=k, run=f"r{k}"))
    rows = runstats.run_rows(agents, recs, n_resamples=999)
    covered = [r["ratio"][1] <= 0.6 <= r["ratio"][2] for r in rows]
    assert all(r["n"] == N_EPISODES for r in rows)
    assert np.mean(covered) >= 0.85, np.mean(covered)
    assert all(r["beats"] == (r["ratio"][2] < 1.0) for r in rows)


def test_probability_of_improvement_uniformly_better_and_equal() -> None:
    rng = np.random.default_rng(3)
    base = np.exp(rng.normal(0.0, 1.0, (1, N_EPISODES)))

    def scores(ratio: float) -> np.ndarray:  # base / agent, 3 seeds x 30 episodes
        return base / (base * ratio * np.exp(0.05 * rng.standard_normal((3, N_EPISODES))))

    assert runstats.improvement(scores(0.3), scores(0.6)) == pytest.approx(1.0)
    assert runstats.improvement(scores(0.6), scores(0.3)) == pytest.approx(0.0)
    same = [runstats.improvement(scores(0.5), scores(0.5)) for _ in range(20)]
    assert abs(np.mean(same) - 0.5) < 0.03 and all(abs(p - 0.5) < 0.2 for p in same)
    x = scores(0.5)
    assert runstats.improvement(x, x) == 0.5  # identical runs: a tie on every episode


def test_the_table_of_two_algorithms(tmp_path: Path) -> None:
    """SAC uniformly better than PPO (ratios 0.3 and 0.6): its P(improvement) ~1, both
    groups' IQM CIs cover their known normalised score, the costs and flags per run."""
    lb, runs = _leaderboard(tmp_path, {"ppo": 0.6, "sac": 0.3})
    t = table.build([lb], None, n_resamples=999, reps=500)
    assert [(r["algo"], r["seed"]) for r in t["runs"]] == [(a, s) for a in ("ppo", "sac")
                                                           for s in SEEDS]
    for r in t["runs"]:
        assert r["base_label"] == runstats.base_label(BASE) and r["n"] == N_EPISODES
        assert r["steps"] == 200_000 and r["cpu_s_per_M"] == pytest.approx(250.0)
        assert r["wall_s_per_M"] == pytest.approx(400.0)
        assert r["admissible"] == (r["seed"] != 16) and r["beats"] is True
    g = {r["algo"]: r for r in t["groups"]}
    assert g["ppo"]["p_improve"] is None and g["sac"]["p_improve"] == pytest.approx(1.0)
    for algo, true in (("ppo", 1 / 0.6), ("sac", 1 / 0.3)):
        iqm, low, high = g[algo]["iqm"]
        assert low <= true <= high and low <= iqm <= high
        assert g[algo]["seeds"] == list(SEEDS) and g[algo]["admissible"] == 2
    md = table.markdown(t)
    assert "| SAC | ANFITSM-TDE | 0, 8, 16 | 30 |" in md and "**yes**" in md


def test_equal_algorithms_improve_half_the_time(tmp_path: Path) -> None:
    lb, _ = _leaderboard(tmp_path, {"ppo": 0.5, "sac": 0.5})
    t = table.build([lb], None, n_resamples=99, reps=100)
    sac = next(r for r in t["groups"] if r["algo"] == "sac")
    assert abs(sac["p_improve"] - 0.5) < 0.2


def test_cli_writes_files_and_an_idempotent_docs_block(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    lb, _ = _leaderboard(tmp_path, {"ppo": 0.6, "sac": 0.3})
    docs = tmp_path / "rl.md"
    docs.write_text("# RL\n\nbefore\n\n<!-- BEGIN rl-table (baselines.rl.table) -->\n"
                    "placeholder\n<!-- END rl-table -->\n\nafter\n")
    argv = ["--leaderboards", str(lb), "--out", str(tmp_path / "out"), "--docs", str(docs),
            "--n-resamples", "199", "--reps", "100"]
    assert table.main(argv) == 0
    out = tmp_path / "out"
    assert {p.name for p in out.iterdir()} == {"rl_table.md", "rl_table.json",
                                               "rl_curves.png"}
    text = docs.read_text()
    assert text.startswith("# RL\n\nbefore\n\n<!-- BEGIN rl-table") and "placeholder" not in text
    assert text.endswith("<!-- END rl-table -->\n\nafter\n")
    block = text.split("(baselines.rl.table) -->\n")[1].split("\n<!-- END")[0]
    assert block == (out / "rl_table.md").read_text().rstrip("\n")
    assert "written" in capsys.readouterr().out
    assert table.main(argv) == 0
    assert docs.read_text() == text and "unchanged" in capsys.readouterr().out
    assert json.loads((out / "rl_table.json").read_text())["groups"][1]["algo"] == "sac"


def _fails(argv: list[str], capsys: pytest.CaptureFixture[str], what: str) -> None:
    assert table.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and what in err, err


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    lb, runs = _leaderboard(tmp_path, {"ppo": 0.6})
    out = ["--out", str(tmp_path / "out")]
    (tmp_path / "empty").mkdir()
    _fails(["--leaderboards", str(tmp_path / "empty"), *out], capsys, "no records.json")
    _fails(["--leaderboards", str(lb), "--runs", *map(str, runs[:2]), *out], capsys,
           "no run directory")
    (runs[0] / "run.json").unlink()
    _fails(["--leaderboards", str(lb), *out], capsys, "no run.json")
    assert not (tmp_path / "out").exists()


def test_the_report_page_rows_are_the_tables(tmp_path: Path) -> None:
    """The report's RL page (an agent of meta.json with a run_dir) renders the same rows."""
    rng = np.random.default_rng(5)
    run = _run_dir(tmp_path, "ppo", 0)
    label = runstats.base_label(BASE)
    recs = [dict(r, policy=label if r["policy"].endswith("alone") else r["policy"])
            for r in _records(str(run), "agent", 0.5, rng, np.exp(rng.normal(0, 1, 20)))]
    meta = {"policies": [{"name": "agent", "run_dir": str(run), "admissible": True},
                         {"name": label}]}
    groups = report_rl.curves(meta, tmp_path)
    rows = report_rl.ratios(recs, groups, ReportParams(n_resamples=199))
    agent = runstats.AgentRun(policy="agent", base=label, algo="ppo", base_label=label,
                              seed=0, steps=200_000, cpu_s=50.0, wall_s=80.0, admissible=True)
    assert rows == runstats.run_rows([agent], recs, n_resamples=199)
    assert rows[0]["beats"] is True and rows[0]["n"] == 20


@pytest.mark.stored
def test_end_to_end_on_the_real_leaderboard(tmp_path: Path) -> None:
    """The real leaderboard on a shipped agent (3 episodes), then the table on its output."""
    from baselines.rl import leaderboard

    trained = Path(__file__).resolve().parents[2] / "baselines" / "rl" / "trained"
    run = sorted(p for p in trained.iterdir() if p.is_dir())[0]
    lb = tmp_path / "lb"
    assert leaderboard.main(["--agents", str(run), "--n", "3", "--out", str(lb),
                             "--fault-free-per-path", "1"]) == 0
    assert table.main(["--leaderboards", str(lb), "--out", str(tmp_path / "out"),
                       "--n-resamples", "199", "--reps", "100"]) == 0
    t = json.loads((tmp_path / "out" / "rl_table.json").read_text())
    meta = json.loads((run / "run.json").read_text())
    (row,) = t["runs"]
    assert (row["algo"], row["seed"], row["n"]) == (meta["algo"], meta["seed"], 3)
    adm = json.loads((lb / "admissibility.json").read_text())[run.name]["agent"]
    assert row["admissible"] == adm["admissible"] and row["ratio"] is not None
    cpu = sum(s["cpu_s"] for s in meta["segments"])
    assert row["cpu_s_per_M"] == pytest.approx(cpu * 1e6 / meta["timesteps_done"])
    assert (tmp_path / "out" / "rl_curves.png").stat().st_size > 0


def test_two_gain_sets_of_one_law_are_two_groups() -> None:
    from controllers import registry

    now = registry.gain_vector("ctc")
    assert runstats.base_label("ctc", now) == runstats.base_label("ctc") == registry.label("ctc")
    old = {**now, "omega_n": 35.7}
    assert runstats.base_label("ctc", old) == f"{registry.label('ctc')} (pinned omega_n 35.7)"
    assert runstats.base_label("none") == "none"
