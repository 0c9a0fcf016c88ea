"""The web report in a real browser: headless Debian Chromium driven by Selenium over the
report of the records fixture (tests/report_records.py; the quick benchmark's fdi.json).

Skipped when chromium/chromedriver are absent, except under CI (``CI=true``), which must run
them (.ci/run installs both).  Screenshots of the main page and of an episode page go to the
report's ``screenshots/``; with ``REPORT_ARTIFACTS`` set the report is copied there.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

CHROMIUM, DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
if not (CHROMIUM.exists() and DRIVER.exists()):
    if os.environ.get("CI") == "true":
        pytest.fail("CI must run the browser tests: install chromium and chromium-driver",
                    pytrace=False)
    pytest.skip("no headless chromium (apt-get install -y chromium chromium-driver)",
                allow_module_level=True)
pytest.importorskip("selenium")

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

pytestmark = pytest.mark.slow
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         "--window-size=1400,1000")
LOCAL = ("file://", "data:", "blob:", "about:")


@pytest.fixture(scope="module")
def browser() -> Iterator[webdriver.Chrome]:
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for f in FLAGS:
        opts.add_argument(f)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    drv = webdriver.Chrome(service=Service(str(DRIVER)), options=opts)
    try:
        yield drv
    finally:
        drv.quit()


def _open(drv: webdriver.Chrome, page: Path) -> None:
    drv.get_log("browser")
    drv.get_log("performance")  # drop what earlier pages logged
    drv.get(page.as_uri())
    WebDriverWait(drv, 30).until(
        lambda d: d.execute_script("return document.readyState") == "complete")


def _pages(report: Path) -> list[Path]:
    return sorted(report.glob("*.html")) + sorted((report / "episodes").glob("*.html"))


def _records(results: Path) -> list[dict]:
    return [json.loads(x) for x in (results / "records.jsonl").read_text().splitlines()]


def test_every_page_loads_offline_without_errors(browser: webdriver.Chrome,
                                                 report_dir: Path) -> None:
    pages = _pages(report_dir)
    assert {p.name for p in pages} >= {"index.html", "aggregate.html", "fdi.html", "rl.html",
                                       "episodes.html"}
    for page in pages:
        _open(browser, page)
        errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
        assert not errors, (page.name, errors)
        urls = []
        for e in browser.get_log("performance"):
            msg = json.loads(e["message"])["message"]
            if msg["method"] == "Network.requestWillBeSent":
                urls.append(msg["params"]["request"]["url"])
        urls += browser.execute_script(
            "return performance.getEntriesByType('resource').map(e => e.name)")
        assert urls, page.name  # the page loads at least its script/stylesheet
        outside = [u for u in urls if not u.startswith(LOCAL)]
        assert not outside, (page.name, outside)


def _rows(drv: webdriver.Chrome) -> dict[str, dict[str, str | None]]:
    out = {}
    for tr in drv.find_elements(By.CSS_SELECTOR, "#leaderboard tbody tr"):
        cells = {td.get_attribute("data-col"): td.get_attribute("data-value")
                 for td in tr.find_elements(By.TAG_NAME, "td")}
        out[tr.get_attribute("data-policy")] = cells
    return out


def _expected(recs: list[dict], track: str, kind: str | None = None) -> dict[str, dict]:
    out = {}
    for p in dict.fromkeys(r["policy"] for r in recs):
        mine = [r for r in recs if r["policy"] == p and r["track"] == track
                and (kind is None or r["kind"] == kind)]
        if mine:
            out[p] = {"n": len(mine), "lost": sum(r["lost"] for r in mine),
                      "median": float(np.median([r["itae_star"] for r in mine]))}
    return out


def _check(rows: dict, expected: dict) -> None:
    assert set(rows) == set(expected)
    for p, e in expected.items():
        assert int(rows[p]["n"]) == e["n"], p
        assert int(rows[p]["lost"]) == e["lost"], p
        assert float(rows[p]["median"]) == e["median"], p  # bit for bit: same arithmetic


def test_leaderboard_is_the_records(browser: webdriver.Chrome, report_dir: Path,
                                    results_dir: Path) -> None:
    _open(browser, report_dir / "index.html")
    recs = _records(results_dir)
    rows = _rows(browser)
    meta = json.loads((results_dir / "meta.json").read_text())
    assert set(rows) == {p["name"] for p in meta["policies"]}  # one row per policy
    _check(rows, _expected(recs, "recoverable"))
    # the whole-track view shows the baselines.stats interval
    text = browser.find_element(By.CSS_SELECTOR, "#leaderboard tr.baseline td[data-col=median]")
    assert "[" in text.text
    browser.save_screenshot(str(_shots(report_dir) / "index.png"))


def test_a_fault_kind_filter_shows_exactly_that_subset(browser: webdriver.Chrome,
                                                       report_dir: Path,
                                                       results_dir: Path) -> None:
    _open(browser, report_dir / "index.html")
    recs = _records(results_dir)
    before = _rows(browser)
    Select(browser.find_element(By.ID, "filter-kind")).select_by_value("bias")
    after = _rows(browser)
    assert after != before
    _check(after, _expected(recs, "recoverable", "bias"))
    episodes = browser.find_elements(By.CSS_SELECTOR, "#episodes tbody tr")
    ids = {r["scenario"] for r in recs if r["track"] == "recoverable" and r["kind"] == "bias"}
    assert {tr.find_element(By.TAG_NAME, "td").text for tr in episodes} == ids


def test_sorting_orders_a_column(browser: webdriver.Chrome, report_dir: Path) -> None:
    _open(browser, report_dir / "index.html")
    head = browser.find_element(By.CSS_SELECTOR, "#leaderboard th[data-col=median]")

    def column() -> list[float]:
        return [float(v["median"]) for v in _rows(browser).values()]

    first = column()
    assert first == sorted(first)  # ranked by median by default
    head.click()
    assert column() == sorted(first, reverse=True)
    # a second column (the win rate: distinct values whatever is lost; the baseline has none)
    browser.find_element(By.CSS_SELECTOR, "#leaderboard th[data-col=win]").click()
    win = [float(v["win"]) for v in _rows(browser).values() if v["win"] not in (None, "")]
    assert win == sorted(win) and len(set(win)) > 1


PLOTTED = ("g.trace path, g.trace .point, g.hm image, g.boxlayer path, g.heatmaplayer image, "
           "g.errorbars path")


def test_every_plotly_plot_has_rendered(browser: webdriver.Chrome, report_dir: Path) -> None:
    n = 0
    for page in _pages(report_dir):
        _open(browser, page)
        for div in browser.find_elements(By.CSS_SELECTOR, ".js-plotly-plot"):
            name = (page.name, div.get_attribute("id"))
            assert div.find_elements(By.CSS_SELECTOR, "svg.main-svg"), name
            marks = div.find_elements(By.CSS_SELECTOR, PLOTTED)
            drawn = [m for m in marks if (m.get_attribute("d") or "").strip()
                     or m.tag_name == "image"]
            assert drawn, name
            # the traces Plotly drew, arrays decoded (its JSON may hold them base64-typed)
            assert browser.execute_script(
                "return arguments[0]._fullData.some(t => ['x', 'y', 'z'].some("
                "k => t[k] && t[k].length > 0))", div), name
            n += 1
    assert n >= 9  # box, 3 aggregates, 3 FDI, learning curves, an episode


def test_the_episode_animation_loads(browser: webdriver.Chrome, report_dir: Path) -> None:
    page = report_dir / "episodes" / "ANFITSM-TDE__v1-test-0154.html"
    _open(browser, page)
    img = browser.find_element(By.ID, "animation")
    WebDriverWait(browser, 30).until(lambda d: d.execute_script(
        "return arguments[0].complete && arguments[0].naturalWidth > 0", img))
    assert browser.execute_script("return arguments[0].naturalWidth", img) == 640
    assert browser.find_element(By.ID, "itae-check").get_attribute("data-ok") == "true"
    browser.execute_script("arguments[0].scrollIntoView()", img)
    browser.save_screenshot(str(_shots(report_dir) / "episode.png"))
    artifacts = os.environ.get("REPORT_ARTIFACTS")
    if artifacts:
        shutil.copytree(report_dir, artifacts, dirs_exist_ok=True)


def _shots(report: Path) -> Path:
    d = report / "screenshots"
    d.mkdir(exist_ok=True)
    return d
