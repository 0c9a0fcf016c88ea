"""baselines.stats: intervals tested by their coverage, pairing, determinism, properties, tables.

Coverage tests draw REPS = 200 synthetic data sets with a known truth and count how often
the 95 % interval covers it.  With true coverage 0.95 the count is Bin(200, 0.95) (mean
190, sd 3.1); it is accepted in [0.88, 0.99] x 200 = [176, 198], which a correctly
calibrated interval leaves with probability < 1e-3 (checked in
:func:`test_acceptance_interval`), while an interval covering only 80 % passes with
probability < 0.01 and one that always covers (e.g. a uselessly wide one) never passes.
The lower limit leaves room for the mild undercoverage bootstrap intervals have at n = 40.
Seeds are fixed, so the tests are deterministic; the figures are printed (``pytest -s``).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps

from baselines.stats import (
    EpisodeRecord,
    Interval,
    box_data,
    box_plot,
    format_cell,
    format_number,
    leaderboard_json,
    leaderboard_markdown,
    mean_ci,
    median_ci,
    median_order_ci,
    median_paired_ratio_ci,
    paired_median_diff_ci,
    scenario_table_markdown,
    summarise,
    unrecoverable_markdown,
    unrecoverable_summary,
    wilson_ci,
    win_counts,
)

REPS = 200
N = 40
B = 999
ACCEPT = (0.88, 0.99)


def _rec(policy: str, scenario: str, itae: float, lost: bool = False,
         loss_time: float | None = None, track: str = "recoverable") -> EpisodeRecord:
    if lost and loss_time is None:
        loss_time = 1.0
    return EpisodeRecord(policy, scenario, track, float(itae), lost, loss_time if lost else None,
                         0.0, 0.0)


def _records(values: dict[str, np.ndarray], lost: dict[str, np.ndarray] | None = None,
             ) -> list[EpisodeRecord]:
    lost = lost or {}
    out = []
    for policy, v in values.items():
        flags = lost.get(policy, np.zeros(len(v), bool))
        out += [_rec(policy, f"s{i:03d}", x, bool(f), 0.5 + i / 100 if f else None)
                for i, (x, f) in enumerate(zip(v, flags, strict=True))]
    return out


def _check_coverage(name: str, covered: int, upper: float = ACCEPT[1]) -> None:
    rate = covered / REPS
    print(f"\ncoverage {name}: {covered}/{REPS} = {rate:.3f}")
    assert ACCEPT[0] <= rate <= upper, f"{name}: coverage {rate:.3f} outside {ACCEPT[0], upper}"


# --------------------------------------------------------------------------- coverage


def test_acceptance_interval() -> None:
    lo, hi = round(ACCEPT[0] * REPS), round(ACCEPT[1] * REPS)
    calibrated = sps.binom(REPS, 0.95)
    assert calibrated.cdf(lo - 1) + calibrated.sf(hi) < 1e-3
    assert sps.binom(REPS, 0.80).sf(lo - 1) < 0.01
    assert sps.binom(REPS, 1.0).sf(hi) == 1.0


def test_median_ci_coverage() -> None:
    """Lognormal(0, 1): true median exp(0) = 1 (0.938 over 1000 data sets)."""
    covered = 0
    for r in range(REPS):
        x = np.exp(np.random.default_rng(10_000 + r).normal(0.0, 1.0, N))
        covered += median_ci(x, n_resamples=B, rng=np.random.default_rng(r)).contains(1.0)
    _check_coverage("median (percentile bootstrap)", covered)


def test_median_paired_ratio_coverage() -> None:
    """Paired episodes: a common episode difficulty (lognormal, sd 1.5, cancels in the
    ratio) times a policy effect whose per-episode ratio is lognormal(log 0.8, 0.5): the
    true median of the per-episode ratio is 0.8 (the verdict-stability statistic)."""
    covered = 0
    for r in range(REPS):
        g = np.random.default_rng(40_000 + r)
        hard = np.exp(g.normal(-5.0, 1.5, N))
        ratio = np.exp(g.normal(math.log(0.8), 0.5, N))
        iv = median_paired_ratio_ci(hard * ratio, hard, n_resamples=B,
                                    rng=np.random.default_rng(r))
        covered += iv.contains(0.8)
    _check_coverage("median of paired ratios (percentile bootstrap)", covered)
    with pytest.raises(ValueError, match="baseline > 0"):
        median_paired_ratio_ci([1.0, 2.0], [1.0, 0.0])


def test_mean_ci_coverage() -> None:
    """Lognormal(0, 0.75): true mean exp(sigma^2 / 2).  BCa's coverage of a skewed mean at
    n = 40 is a little below nominal (0.914 over 1000 data sets), inside the acceptance."""
    sigma = 0.75
    truth = math.exp(sigma**2 / 2)
    covered = 0
    for r in range(REPS):
        x = np.exp(np.random.default_rng(20_000 + r).normal(0.0, sigma, N))
        covered += mean_ci(x, n_resamples=B, rng=np.random.default_rng(r)).contains(truth)
    _check_coverage("mean (BCa bootstrap)", covered)


def test_paired_difference_and_ratio_coverage_through_summarise() -> None:
    """Scenario difficulty s ~ N(0, 1) shared by both policies (strongly paired):
    log baseline = s + 0.3 e1, log policy = s + mu + 0.3 e2.  Both are lognormal with
    log-medians 0 and mu, so median(policy) - median(baseline) = exp(mu) - 1 and the ratio
    is exp(mu).  Run end to end through summarise, so the pairing by scenario is exercised.

    These intervals are conservative (coverage 0.986 for the difference and 0.992 for the
    ratio over 1000 data sets: the resampled medians take few distinct values), so a
    200-run upper limit would reject them by chance; instead of an upper coverage limit,
    their width is checked to be well below that of the same interval with the pairing
    destroyed, which a uselessly wide interval would fail."""
    mu = -0.3
    covered_diff = covered_ratio = 0
    width_paired = width_unpaired = 0.0
    for r in range(REPS):
        g = np.random.default_rng(30_000 + r)
        s = g.normal(0.0, 1.0, N)
        base = np.exp(s + 0.3 * g.normal(size=N))
        pol = np.exp(s + mu + 0.3 * g.normal(size=N))
        summary = summarise(_records({"base": base, "pol": pol}), "base", n_resamples=B, seed=r)
        comp = summary.policies[1].comparison
        assert summary.policies[1].policy == "pol" and comp is not None
        covered_diff += comp.median_diff.contains(math.exp(mu) - 1)
        covered_ratio += comp.median_ratio.contains(math.exp(mu))
        if r < 20:
            width_paired += comp.median_diff.high - comp.median_diff.low
            unpaired = paired_median_diff_ci(pol, g.permutation(base), n_resamples=B,
                                             rng=np.random.default_rng(r))
            width_unpaired += unpaired.high - unpaired.low
    _check_coverage("paired median difference", covered_diff, upper=1.0)
    _check_coverage("paired median ratio", covered_ratio, upper=1.0)
    assert width_paired < 0.8 * width_unpaired


def test_win_rate_coverage() -> None:
    """Per-scenario log-ratio d ~ N(m, 1) with m = -Phi^-1(0.7): P(win) = P(d < 0) = 0.7.
    (The Wilson interval's exact coverage at n = 40, p = 0.7 is 0.944.)"""
    p_win = 0.7
    m = -sps.norm.ppf(p_win)
    covered = 0
    for r in range(REPS):
        g = np.random.default_rng(40_000 + r)
        base = np.exp(g.normal(size=N))
        pol = base * np.exp(g.normal(m, 1.0, N))
        wins, ties, losses = win_counts(pol, base)
        assert ties == 0 and wins + losses == N
        covered += wilson_ci(wins, N).contains(p_win)
    _check_coverage("win rate (Wilson)", covered)


def test_median_time_to_loss_coverage_under_censoring() -> None:
    """Exponential loss times (median ln 2 / rate), censored at a horizon after the median:
    the order-statistic interval is exact under this censoring, coverage >= 0.95."""
    rate, horizon = 0.5, 2.5
    truth = math.log(2) / rate
    covered = 0
    for r in range(REPS):
        t = np.random.default_rng(50_000 + r).exponential(1 / rate, N)
        t[t > horizon] = math.inf
        covered += median_order_ci(t).contains(truth)
    _check_coverage("median time to loss (order statistics, censored)", covered)
    assert covered / REPS >= 0.93  # distribution-free: nominally >= 0.9615 at n = 40


# --------------------------------------------------------------------------- pairing


def _two_policies(n: int = 5) -> list[EpisodeRecord]:
    return _records({"base": np.arange(1.0, n + 1), "pol": np.arange(2.0, n + 2)})


def test_summarise_refuses_missing_pairs() -> None:
    recs = [r for r in _two_policies() if not (r.policy == "pol" and r.scenario == "s002")]
    with pytest.raises(ValueError, match=r"pol lacks scenarios \['s002'\]"):
        summarise(recs, "base", n_resamples=99)


def test_summarise_refuses_extra_scenarios() -> None:
    recs = _two_policies() + [_rec("pol", "extra", 1.0)]
    with pytest.raises(ValueError, match="baseline lacks"):
        summarise(recs, "base", n_resamples=99)


def test_summarise_refuses_duplicates() -> None:
    recs = _two_policies() + [_rec("base", "s001", 3.0)]
    with pytest.raises(ValueError, match=r"duplicated .*base/s001"):
        summarise(recs, "base", n_resamples=99)


def test_summarise_refuses_unknown_baseline_and_empty_track() -> None:
    with pytest.raises(ValueError, match="baseline 'nope'"):
        summarise(_two_policies(), "nope", n_resamples=99)
    with pytest.raises(ValueError, match="no records"):
        summarise(_two_policies(), "base", track="unrecoverable", n_resamples=99)
    with pytest.raises(ValueError, match="track must be"):
        summarise(_two_policies(), "base", track="other", n_resamples=99)


def test_other_track_is_ignored_when_pairing() -> None:
    recs = _two_policies() + [_rec("pol", "only_here", 1.0, True, 0.3, track="unrecoverable")]
    assert summarise(recs, "base", n_resamples=99) == summarise(_two_policies(), "base",
                                                                n_resamples=99)


def test_paired_helpers_refuse_unequal_lengths() -> None:
    with pytest.raises(ValueError, match="equal 1-D shapes"):
        paired_median_diff_ci([1.0, 2.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="equal 1-D shapes"):
        win_counts([1.0], [1.0, 2.0])


def test_record_validation() -> None:
    with pytest.raises(ValueError, match="track"):
        EpisodeRecord("p", "s", "easy", 1.0, False, None, 0.0, 0.0)
    with pytest.raises(ValueError, match="lost_at"):
        EpisodeRecord("p", "s", "recoverable", 1.0, True, None, 0.0, 0.0)
    with pytest.raises(ValueError, match="not lost"):
        EpisodeRecord("p", "s", "recoverable", 1.0, False, 2.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="itae"):
        EpisodeRecord("p", "s", "recoverable", math.nan, False, None, 0.0, 0.0)


# --------------------------------------------------------------------------- determinism


def _suite(seed: int = 0, n: int = 25) -> list[EpisodeRecord]:
    g = np.random.default_rng(seed)
    s = g.normal(size=n)
    values = {p: np.exp(s + shift + 0.4 * g.normal(size=n))
              for p, shift in (("anfitsm", 0.0), ("ctc", 0.5), ("smc", -0.2))}
    lost = {"ctc": np.arange(n) % 6 == 0}
    values["ctc"][lost["ctc"]] *= 20  # the termination charge
    return _records(values, lost)


def test_same_seed_same_summary_other_seed_other_intervals() -> None:
    recs = _suite()
    a = summarise(recs, "anfitsm", n_resamples=499, seed=3)
    assert a == summarise(recs, "anfitsm", n_resamples=499, seed=3)
    assert json.dumps(a.to_dict()) == json.dumps(summarise(recs, "anfitsm", n_resamples=499,
                                                           seed=3).to_dict())
    b = summarise(recs, "anfitsm", n_resamples=499, seed=4)
    assert [p.median.estimate for p in a.policies] == [p.median.estimate for p in b.policies]
    assert [p.median.low for p in a.policies] != [p.median.low for p in b.policies]


def test_adding_a_policy_leaves_the_others_unchanged() -> None:
    recs = _suite()
    extra = [replace(r, policy="pid", itae_star=r.itae_star * 1.1) for r in recs
             if r.policy == "smc"]
    a = summarise(recs, "anfitsm", n_resamples=499)
    b = summarise(recs + extra, "anfitsm", n_resamples=499)
    assert {p.policy: p for p in a.policies}.items() <= {p.policy: p for p in b.policies}.items()


# --------------------------------------------------------------------------- properties


@st.composite
def record_sets(draw: st.DrawFn) -> list[EpisodeRecord]:
    n_scen = draw(st.integers(2, 12))
    n_pol = draw(st.integers(2, 3))
    itae = st.floats(1e-3, 1e3, allow_nan=False)
    recs = []
    for p in range(n_pol):
        for s in range(n_scen):
            lost = draw(st.booleans())
            t = draw(st.floats(0.0, 10.0)) if lost else None
            recs.append(_rec(f"p{p}", f"s{s}", draw(itae), lost, t))
    return recs


def _intervals(summary) -> list[Interval]:
    out = []
    for p in summary.policies:
        out += [p.median, p.mean]
        if p.comparison is not None:
            c = p.comparison
            out += [c.median_diff, c.median_ratio, c.win_rate]
    return out


@settings(max_examples=40, deadline=None)
@given(recs=record_sets(), order=st.randoms(use_true_random=False))
def test_summary_properties(recs: list[EpisodeRecord], order) -> None:
    summary = summarise(recs, "p0", n_resamples=199, seed=1)
    # record order is irrelevant
    shuffled = list(recs)
    order.shuffle(shuffled)
    assert summarise(shuffled, "p0", n_resamples=199, seed=1) == summary
    # every interval holds its point estimate
    for iv in _intervals(summary):
        assert iv.estimate is not None and iv.low is not None and iv.high is not None
        assert iv.low <= iv.estimate <= iv.high, iv
    for p in summary.policies:
        assert p.n_lost == sum(r.lost for r in recs if r.policy == p.policy)
        c = p.comparison
        if c is None:
            continue
        assert c.wins + c.ties + c.losses == c.n_pairs == p.n
        assert 0.0 <= c.win_rate.low <= c.win_rate.high <= 1.0
        assert 0.0 <= c.sign_test_p <= 1.0
    assert json.loads(json.dumps(leaderboard_json(summary), allow_nan=False))


@settings(max_examples=40, deadline=None)
@given(recs=record_sets(), pick=st.integers(0, 10**6), factor=st.floats(1.0, 100.0))
def test_worse_run_never_improves_the_standing(recs: list[EpisodeRecord], pick: int,
                                               factor: float) -> None:
    """Raising one of a policy's ITAE* (e.g. a heavier termination charge on a lost run)
    never lowers its median nor adds a win against the baseline."""
    others = [i for i, r in enumerate(recs) if r.policy != "p0"]
    i = others[pick % len(others)]
    worse = list(recs)
    worse[i] = replace(recs[i], itae_star=recs[i].itae_star * factor)
    a = {p.policy: p for p in summarise(recs, "p0", n_resamples=99).policies}
    b = {p.policy: p for p in summarise(worse, "p0", n_resamples=99).policies}
    pol = recs[i].policy
    assert b[pol].median.estimate >= a[pol].median.estimate
    assert b[pol].comparison.wins <= a[pol].comparison.wins
    assert b[pol].comparison.losses >= a[pol].comparison.losses


@given(p=st.lists(st.floats(0.0, 1e6), min_size=1, max_size=20), data=st.data())
def test_win_counts_antisymmetric(p: list[float], data: st.DataObject) -> None:
    b = data.draw(st.lists(st.floats(0.0, 1e6), min_size=len(p), max_size=len(p)))
    w, t, l = win_counts(p, b)
    assert win_counts(b, p) == (l, t, w)


# --------------------------------------------------------------------------- tables


@given(itae=st.floats(0.0, 1e9), t=st.floats(0.0, 1e4))
def test_format_cell_lost_is_never_a_number(itae: float, t: float) -> None:
    cell = format_cell(itae, True, t)
    assert cell == f"lost at {t:.3f} s"
    with pytest.raises(ValueError):
        float(cell)
    assert format_cell(itae, True, None) == "lost"
    assert float(format_cell(itae, False, None)) == pytest.approx(itae, rel=1e-3)


def test_format_number() -> None:
    assert format_number(9.996) == "10.0"
    assert format_number(0.09996) == "0.100"
    assert format_number(-0.06983) == "-0.0698"
    assert format_number(12345.6) == "12346"
    assert format_number(1.234e-4) == "1.23e-04"
    assert format_number(0.0) == "0"
    assert format_number(None) == format_number(math.inf) == "—"


def test_leaderboard_markdown_and_json() -> None:
    summary = summarise(_suite(), "anfitsm", n_resamples=499)
    md = leaderboard_markdown(summary)
    header, _, *rows = md.strip().splitlines()[2:]
    assert "| lost |" in header and "sign-test p" in header
    cells = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:-1]] for r in rows}
    assert set(cells) == {"anfitsm (baseline)", "ctc", "smc"}
    assert cells["ctc"][:2] == ["25", "5"]  # episodes, lost
    assert cells["anfitsm (baseline)"][1] == "0" and cells["anfitsm (baseline)"][4] == "—"
    # sorted by median
    js = leaderboard_json(summary)
    medians = [row["median"]["estimate"] for row in js["rows"]]
    assert medians == sorted(medians)
    assert [row["policy"] for row in js["rows"]] == [r.split("|")[1].strip().split()[0]
                                                      for r in rows]
    assert js["baseline"] == "anfitsm" and js["rows"][0]["episodes"] == 25
    json.dumps(js, allow_nan=False)


def test_scenario_table_shows_lost_runs_as_lost() -> None:
    recs = _suite()
    md = scenario_table_markdown(recs)
    for r in recs:
        if r.lost:
            assert f"lost at {r.lost_at:.3f} s" in md
            assert format_number(r.itae_star, 4) not in md


def test_unrecoverable_summary() -> None:
    recs = []
    for i in range(9):  # a: lost at 1..9 s; b: never lost on 5 of 9; c: never lost
        recs.append(_rec("a", f"s{i}", 5.0, True, float(i + 1), track="unrecoverable"))
        recs.append(_rec("b", f"s{i}", 5.0, i < 4, float(i + 1), track="unrecoverable"))
        recs.append(_rec("c", f"s{i}", 5.0, False, track="unrecoverable"))
    u = unrecoverable_summary(recs + _two_policies())
    assert [p.policy for p in u.policies] == ["c", "b", "a"]
    a, b, c = u.policies[2], u.policies[1], u.policies[0]
    assert a.median_loss_time.estimate == 5.0 and a.never_lost.estimate == 0.0
    assert a.median_loss_time.low == 2.0 and a.median_loss_time.high == 8.0  # l = 2 at n = 9
    assert b.median_loss_time.estimate is None and b.median_loss_time.high is None
    assert b.n_lost == 4 and b.never_lost.estimate == pytest.approx(5 / 9)
    assert c.never_lost.estimate == 1.0 and c.never_lost.low < 1.0
    md = unrecoverable_markdown(u)
    assert "beyond" in md and "| a | 9 | 9 |" in md
    json.dumps(u.to_dict(), allow_nan=False)


# --------------------------------------------------------------------------- plot


def test_box_data_keeps_lost_runs_out_of_the_boxes() -> None:
    recs = _suite()
    data = {p: (f, lost) for p, f, lost in box_data(recs)}
    lost_itae = {r.itae_star for r in recs if r.lost}
    finished, lost = data["ctc"]
    assert len(lost) == 5 and len(finished) == 20
    assert not lost_itae & set(finished.tolist())


def test_box_plot_writes_png(tmp_path: Path) -> None:
    recs = _suite() + [replace(r, policy="all_lost", lost=True, lost_at=1.0)
                       for r in _suite() if r.policy == "smc"]
    out = box_plot(recs, tmp_path / "box.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_module_imports_no_matplotlib() -> None:
    code = "import sys, baselines.stats; assert 'matplotlib' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, cwd=Path(__file__).parents[2])
