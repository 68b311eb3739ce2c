"""The leaderboard site built from real stored runs, checked on disk and in a real browser.

The module runs the harness once (``tiny/trajectory-v0`` and ``tiny/krauss-sanity-v0`` at the
smoke profile, methods Expert and CFM-default: a few seconds of SUMO) into a temporary
results folder laid out like the repository (``results/`` beside ``reports/<profile>``), then
renders it with ``python -m benchmark report`` -- the command ``nox -s tables`` runs.

* Without a browser: the report is byte-identical when regenerated, and every relative link
  and image of every page resolves to a file (run manifests included).
* With headless Chromium (``browser`` marker; see ``tests/browser.py``): the site opened from
  disk (``file://``) and served by ``python -m http.server`` on 127.0.0.1; a column header is
  clicked and the rows checked sorted, clicked again for the reverse order; a task page is
  reached by its link, its figures are checked loaded and its table sorted; a run manifest is
  followed and checked to load. A screenshot of the sorted leaderboard is kept at
  ``artifacts/screenshots/leaderboard.png`` (repo-relative, git-ignored).
"""

from __future__ import annotations

import html as html_mod
import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import browser as chrome  # tests/browser.py: installs and drives headless Chromium
import pytest
from helpers import file_bytes

from benchmark.plugins import discover
from benchmark.run.paths import REPO_ROOT
from benchmark.run.plan import plan
from benchmark.run.sweep import sweep
from benchmark.tasks import load_tasks

pytestmark = pytest.mark.sumo

PROFILE = "smoke"
TASKS = ["tiny/trajectory-v0", "tiny/krauss-sanity-v0"]
METHODS = ["Expert", "CFM-default"]
SCREENSHOT = REPO_ROOT / "artifacts" / "screenshots" / "leaderboard.png"


def run_report(results: Path, out: Path) -> None:
    """``python -m benchmark report`` exactly as ``nox -s tables`` calls it (plus --results)."""
    subprocess.run(
        [sys.executable, "-m", "benchmark", "report", "--profile", PROFILE,
         "--results", str(results), "--out", str(out)],
        cwd=REPO_ROOT, check=True, capture_output=True, text=True, timeout=300,
    )


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Real runs in ``<root>/results`` and their report in ``<root>/reports/smoke``."""
    root = tmp_path_factory.mktemp("site")
    results = root / "results"
    planned, _ = plan(load_tasks(), discover(), profile=PROFILE, tasks=TASKS, methods=METHODS,
                      results=results)
    res = sweep(planned, jobs=2)
    assert not res.failed, res.failed
    assert len(res.finished) == len(TASKS) * len(METHODS)
    out = root / "reports" / PROFILE
    run_report(results, out)
    yield {"root": root, "results": results, "out": out, "files": file_bytes(out)}


# --------------------------------------------------------------------------------------------
# Without a browser
# --------------------------------------------------------------------------------------------


def test_report_regenerates_byte_identical(site: dict[str, Any]) -> None:
    # What `nox -s tables` does on every call: render the whole site and the LaTeX again
    # from the stored results; not one byte may change.
    first = site["files"]
    run_report(site["results"], site["out"])
    assert file_bytes(site["out"]) == first
    names = set(first)
    assert {"index.html", "paper.html", "paper_claims.txt", "paper_vs_ours_table1.tex",
            "paper_vs_ours_table2.tex", "paper_vs_ours_table3.tex"} <= names
    for task in ("tiny-trajectory-v0", "tiny-krauss-sanity-v0"):
        assert f"tasks/{task}.html" in names
        for fig in ("position_time.svg", "rmse_time.svg"):
            assert f"tasks/{task}/{fig}" in names


def test_every_relative_link_resolves(site: dict[str, Any]) -> None:
    out: Path = site["out"]
    manifests: list[Path] = []
    for rel, data in site["files"].items():
        if not rel.endswith(".html"):
            continue
        html = data.decode()
        for href in re.findall(r'(?:href|src)="([^"#]*)(?:#[^"]*)?"', html):
            if not href:
                continue  # same-page anchor
            assert not re.match(r"[a-z]+:", href), f"{rel}: absolute URL {href}"
            target = Path(os.path.normpath(out / Path(rel).parent / href))
            assert target.is_file(), f"{rel} links to missing {href}"
            if target.name == "manifest.json":
                manifests.append(target)
                man = json.loads(target.read_text())
                assert man["status"] == "finished" and man["task_id"] in TASKS
    # Each run's manifest is linked from its task page and from the run index.
    assert len(set(manifests)) == len(TASKS) * len(METHODS)
    assert len(manifests) == 2 * len(TASKS) * len(METHODS)


def test_task_page_shows_cost_and_command(site: dict[str, Any]) -> None:
    html = site["files"]["tasks/tiny-trajectory-v0.html"].decode()
    # The manifest's own reproduce command (its rep, results folder and --force), escaped.
    man = json.loads((site["results"] / PROFILE / "tiny__trajectory-v0" / "CFM-default" / "rep0"
                      / "manifest.json").read_text())
    assert man["command"] == ("python -m benchmark run --profile smoke --tasks "
                              "tiny/trajectory-v0 --methods CFM-default --rep 0 --results "
                              f"{site['results']} --force")
    assert f"<code>{html_mod.escape(man['command'])}</code>" in html
    assert re.search(r'<span class="cost">[0-9.]+ s, [0-9,]+ steps, [0-9,]+ veh-steps/s</span>',
                     html)
    assert '<img src="tiny-trajectory-v0/position_time.svg"' in html


def test_tasks_are_grouped_by_control(site: dict[str, Any]) -> None:
    # The tiny -v0 tasks run are direct control: they sit in the direct group of the index,
    # after the ceiling group, and their pages say so; no paper-layout table is made of them.
    index = site["files"]["index.html"].decode()
    direct = index.index('<h3 id="control-direct">Direct control (learned safety; beyond the '
                         'paper)</h3>')
    if 'id="control-ceiling"' in index:
        assert index.index('id="control-ceiling"') < direct
    assert index.index('<span class="n">tiny/trajectory-v0</span>') > direct
    page = site["files"]["tasks/tiny-trajectory-v0.html"].decode()
    assert '<span class="badge control direct">direct control</span>' in page
    assert not [f for f in site["files"] if f.startswith("table") and
                not f.endswith("_direct.tex")]


# --------------------------------------------------------------------------------------------
# In a real browser
# --------------------------------------------------------------------------------------------

_COLUMN_JS = """
const table = document.querySelector(arguments[0]);
const headers = Array.from(table.tHead.rows[0].cells);
const col = headers.findIndex(th => th.textContent.trim() === arguments[1]);
if (col < 0) { return null; }
return Array.from(table.tBodies[0].rows).map(
  r => r.cells[col] ? r.cells[col].getAttribute('data-value') : '');
"""


def _column(driver: Any, table: str, header: str) -> list[str]:
    values = driver.execute_script(_COLUMN_JS, table, header)
    assert values is not None, f"no column {header!r} in {table}"
    return list(values)


def _header(driver: Any, table: str, header: str) -> Any:
    from selenium.webdriver.common.by import By

    for th in driver.find_elements(By.CSS_SELECTOR, f"{table} thead tr:first-child th"):
        if th.text.strip() == header:
            return th
    raise AssertionError(f"no header {header!r} in {table}")


def _assert_sorted(values: list[str], descending: bool, what: str) -> None:
    """Numbers in order, empty cells (missing values) after all of them."""
    filled = [v for v in values if v != ""]
    assert values == filled + [""] * (len(values) - len(filled)), f"{what}: empties not last"
    nums = [float(v) for v in filled]
    assert nums == sorted(nums, reverse=descending), f"{what}: {nums} not sorted"
    assert len(set(nums)) > 1, f"{what}: nothing to sort ({nums})"


def _sort_twice(driver: Any, table: str, header: str) -> None:
    """Click a header: ascending; click again: descending (checked each time)."""
    for descending in (False, True):
        _header(driver, table, header).click()
        state = "descending" if descending else "ascending"
        chrome.wait_for(lambda state=state: _header(driver, table, header).get_attribute("aria-sort") == state,
                 f"{header} sorted {state}")
        _assert_sorted(_column(driver, table, header), descending, f"{table} by {header}")


def _check_site(driver: Any, index_url: str, screenshot: Path | None) -> None:
    from selenium.webdriver.common.by import By

    driver.get(index_url)
    chrome.wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, "#overview-direct tbody tr"),
             "the overview table")
    # The leaderboard: sort the tasks by a method's score, then reverse.
    # The tiny -v0 tasks are direct control, so they sit in the direct group's table.
    _sort_twice(driver, "#overview-direct", "CFM-default")
    if screenshot is not None:
        screenshot.parent.mkdir(parents=True, exist_ok=True)
        driver.execute_script("window.scrollTo(0, 0);")
        height = driver.execute_script("return document.documentElement.scrollHeight")
        driver.set_window_size(1400, int(min(max(height, 800), 6000)))
        assert driver.save_screenshot(str(screenshot)), "screenshot failed"
        driver.set_window_size(1400, 1000)

    # Follow the link to a task page (not a direct get: the link itself is under test).
    link = driver.find_element(By.CSS_SELECTOR, 'a[href="tasks/tiny-trajectory-v0.html"]')
    driver.execute_script("arguments[0].scrollIntoView();", link)
    link.click()
    chrome.wait_for(lambda: driver.find_elements(By.CSS_SELECTOR, "#results tbody tr"),
             "the task's results table")
    assert "tiny/trajectory-v0" in driver.title
    _sort_twice(driver, "#results", "Pos (m) \u2193")
    loaded = chrome.wait_for(lambda: driver.execute_script(
        "const im = Array.from(document.images);"
        "return im.length > 0 && im.every(i => i.complete && i.naturalWidth > 0) && im.length;"),
        "the task's figures to load")
    assert loaded >= 2

    # Follow a run manifest and check it loads as the run's JSON.
    manifest = driver.find_element(By.CSS_SELECTOR, "a.manifest")
    driver.execute_script("arguments[0].scrollIntoView();", manifest)
    manifest.click()
    text = chrome.wait_for(lambda: driver.find_element(By.TAG_NAME, "pre").text,
                    "the manifest to load")
    man = json.loads(text)
    assert man["task_id"] == "tiny/trajectory-v0" and man["status"] == "finished"
    assert man["method"] in METHODS and math.isfinite(man["metrics"]["rmse_position"])


@pytest.mark.browser
@pytest.mark.slow
def test_site_in_chromium(site: dict[str, Any]) -> None:
    chrome.ensure_browser()
    out: Path = site["out"]
    if SCREENSHOT.exists():
        SCREENSHOT.unlink()
    with chrome.chromium() as driver:
        _check_site(driver, out.joinpath("index.html").as_uri(), SCREENSHOT)
        with chrome.http_server(site["root"]) as base:
            rel = out.relative_to(site["root"]).as_posix()
            _check_site(driver, f"{base}/{rel}/index.html", None)
    assert SCREENSHOT.is_file() and SCREENSHOT.stat().st_size > 10_000
    assert SCREENSHOT.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
