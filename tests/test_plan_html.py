"""plan.html in a real browser: Debian's Chromium, headless, driven by Playwright.

The page is opened from disk (file://) with every http(s) request blocked and recorded, so a
page that needed the network (a CDN script, tiles by default) fails here. The tests count the
layers and markers against plan.json, toggle a vehicle's layer, read a task's popup against the
plan, check that markup in names shows as text, and that ``--tiles`` asks for its template.
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from click.testing import CliRunner
from PIL import Image
from playwright.sync_api import Browser, Page, Route, sync_playwright

from groundstation.cli import main
from groundstation.plan_html import TileUrlError, script_json
from groundstation.plan_output import write_plan_outputs
from planner.assignment.objective import arrival_times
from planner.load import load_scenario
from planner.pipeline import plan_scenario
from tests.conftest import MISSIONS, ROOT

pytestmark = pytest.mark.timeout(300)

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
WAIT_MS = 30_000  # every wait in the browser is bounded by this
VIEWPORT = {"width": 1400, "height": 900}
DOCS_IMG = ROOT / "docs" / "img" / "plan-html.png"
TILES = "https://tiles.example.test/{z}/{x}/{y}.png"


class BrowserPage:
    """A fresh context and page that records every request and lets only file:// through."""

    def __init__(self, browser: Browser) -> None:
        self.context = browser.new_context(viewport=VIEWPORT)
        self.context.set_default_timeout(WAIT_MS)
        self.requests: list[str] = []  # every URL the page asked for
        self.blocked: list[str] = []  # those that would have left the file
        self.dialogs: list[str] = []  # alert() and friends: script injected by a name
        self.errors: list[str] = []  # uncaught exceptions in the page
        self.context.on("request", lambda r: self.requests.append(r.url))
        self.context.route(re.compile(r"^(?!file:)"), self._block)
        self.page: Page = self.context.new_page()
        self.page.on("dialog", self._dialog)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))

    def _block(self, route: Route) -> None:
        self.blocked.append(route.request.url)
        route.abort()

    def _dialog(self, dialog) -> None:
        self.dialogs.append(dialog.message)
        dialog.dismiss()

    def open(self, html: Path) -> Page:
        self.page.goto(html.resolve().as_uri(), wait_until="load", timeout=WAIT_MS)
        self.page.wait_for_selector(".mp-task", state="attached", timeout=WAIT_MS)
        return self.page

    def close(self) -> None:
        self.context.close()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    with sync_playwright() as p:
        # A fresh profile: launch() gives every browser its own temporary user-data dir.
        b = p.chromium.launch(
            executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True, timeout=WAIT_MS * 2
        )
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def tab(browser: Browser) -> Iterator[BrowserPage]:
    tab = BrowserPage(browser)
    try:
        yield tab
    finally:
        tab.close()


def _planned(tmp_path_factory, name: str):
    """A scenario planned and written (plan.html among the files), with its result."""
    scenario = load_scenario(MISSIONS / name)
    result = plan_scenario(scenario)
    out = tmp_path_factory.mktemp("plan") / "out"
    write_plan_outputs(result, scenario, out)
    return scenario, result, out


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    return _planned(tmp_path_factory, "paper-4x12.yaml")


@pytest.fixture(scope="module", params=["paper-4x12.yaml", "zurich-3x6-geodetic.yaml"])
def planned(request, tmp_path_factory):
    """The paper's scenario (local metres) and a geodetic one."""
    if request.param == "paper-4x12.yaml":
        return request.getfixturevalue("paper")
    return _planned(tmp_path_factory, request.param)


def _plan_doc(out: Path) -> dict:
    return json.loads((out / "plan.json").read_text())


def _layer_label(page: Page, text: str):
    return page.locator(".leaflet-control-layers-overlays label", has_text=text)


def test_every_vehicle_layer_and_task_marker_is_there_and_nothing_left_the_file(planned, tab):
    scenario, _result, out = planned
    page = tab.open(out / "plan.html")
    doc = _plan_doc(out)
    labels = page.locator(".leaflet-control-layers-overlays label").all_inner_texts()
    vehicle_labels = [t.strip() for t in labels if t.strip().startswith("vehicle ")]
    assert vehicle_labels == [
        f"vehicle {v['id']}: {len(v['tasks'])} task" + ("" if len(v["tasks"]) == 1 else "s")
        for v in doc["vehicles"]
    ]
    task_ids = [t for v in doc["vehicles"] for t in v["tasks"]] + doc["unassigned"]
    markers = page.locator(".mp-task")
    assert markers.count() == len(task_ids) == len(scenario.tasks)
    shown = sorted(markers.nth(k).get_attribute("data-task") for k in range(markers.count()))
    assert shown == sorted(task_ids)
    with_tasks = [v for v in doc["vehicles"] if v["tasks"]]
    assert page.locator("path.mp-track").count() == len(with_tasks)
    assert page.locator(".mp-arrow").count() == 5 * len(with_tasks)  # the way each is flown
    assert page.locator("path.mp-waypoint").count() == sum(v["waypoints"] + 1 for v in with_tasks)
    assert page.locator(".mp-start").count() == len(doc["vehicles"])
    assert page.locator("path.mp-zone").count() == len(scenario.zones)
    assert page.locator("path.mp-margin").count() == len(scenario.zones)
    assert page.locator(".leaflet-control-scale-line").inner_text().strip()
    assert "no-fly zone" in page.locator(".mp-legend").inner_text()
    assert page.title() == f"{scenario.name} - mavplan plan"
    assert tab.blocked == [] and tab.errors == []
    assert set(tab.requests) == {(out / "plan.html").resolve().as_uri()}


def test_a_vehicle_layer_toggles_off_and_on(paper, tab):
    _scenario, _result, out = paper
    page = tab.open(out / "plan.html")
    doc = _plan_doc(out)
    k = next(k for k, v in enumerate(doc["vehicles"]) if len(v["tasks"]) > 1)
    vid = doc["vehicles"][k]["id"]
    mine = f"path.mp-track.mp-v{k}"
    others = page.locator("path.mp-track").count() - 1
    assert page.locator(mine).count() == 1
    checkbox = _layer_label(page, f"vehicle {vid}:").locator("input")
    checkbox.uncheck(timeout=WAIT_MS)
    page.wait_for_selector(mine, state="detached", timeout=WAIT_MS)
    assert page.locator(f".mp-v{k}").count() == 0  # route, track, arrows, waypoints, start
    assert page.locator("path.mp-track").count() == others
    assert page.locator(".mp-task").count() == sum(len(v["tasks"]) for v in doc["vehicles"])
    checkbox.check(timeout=WAIT_MS)
    page.wait_for_selector(mine, state="attached", timeout=WAIT_MS)


def _popup_text(page: Page, task_id: str) -> str:
    page.locator(f'[data-task="{task_id}"]').click(timeout=WAIT_MS)
    popup = page.locator(".leaflet-popup-content")
    popup.wait_for(state="visible", timeout=WAIT_MS)
    # Leaflet fades a popup in: wait until it is fully shown (for the screenshot).
    page.wait_for_function(
        "getComputedStyle(document.querySelector('.leaflet-popup')).opacity === '1'",
        timeout=WAIT_MS,
    )
    return popup.inner_text()


def test_a_task_popup_says_id_score_vehicle_order_arrival_and_miss(paper, tab):
    scenario, result, out = paper
    page = tab.open(out / "plan.html")
    doc = _plan_doc(out)
    k, entry = next((k, v) for k, v in enumerate(doc["vehicles"]) if len(v["tasks"]) >= 3)
    order = 2
    tid = entry["tasks"][order - 1]
    flown = next(t for t in entry["flight"]["tasks"] if t["id"] == tid)
    plan = result.vehicles[k]
    arrival = arrival_times(result.problem, k, plan.task_indices)[order - 1]
    text = _popup_text(page, tid)
    assert f"task {tid}" in text
    assert re.search(rf"score\s+{scenario.task(tid).score:g}\b", text)
    assert re.search(rf"vehicle\s+{entry['id']}\b", text)
    assert re.search(rf"order\s+{order} of {len(entry['tasks'])}\b", text)
    assert re.search(rf"arrival \(predicted\)\s+{arrival:.1f} s", text)
    assert re.search(rf"flown miss\s+{flown['miss_m']:.1f} m", text)
    assert re.search(rf"flown arrival\s+{flown['time_s']:.1f} s", text)
    _screenshot(page, out / "plan-html.png")


def _screenshot(page: Page, path: Path) -> None:
    """Save the page; also as the README's image when MAVPLAN_UPDATE_DOCS=1 (never otherwise:
    the committed image is what the README shows)."""
    page.screenshot(path=str(path), timeout=WAIT_MS)
    with Image.open(path) as image:
        assert image.size == (VIEWPORT["width"], VIEWPORT["height"])
        # A blank page would be one colour: the map has zones, tracks and markers on it.
        assert len(image.convert("RGB").getcolors(maxcolors=1 << 16) or range(1 << 16)) > 50
    if os.environ.get("MAVPLAN_UPDATE_DOCS") == "1":
        DOCS_IMG.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, DOCS_IMG)


def test_the_readme_shows_the_committed_screenshot():
    readme = (ROOT / "README.md").read_text()
    assert "](docs/img/plan-html.png)" in readme
    with Image.open(DOCS_IMG) as image:
        assert image.format == "PNG" and image.size == (VIEWPORT["width"], VIEWPORT["height"])


MARKUP_NAME = "<script>alert(1)</script> & co"
MARKUP_VEHICLE = "<img src=x onerror=alert(2)>"
MARKUP_TASK = "<b onmouseover=alert(3)>b"


def _markup_scenario(tmp_path: Path) -> Path:
    """tiny-2x4 with markup in its name, a vehicle id and a task id; ranges cut so that some
    tasks are unassigned (their popups give the reason); one more vehicle that stays home."""
    doc = yaml.safe_load((MISSIONS / "tiny-2x4.yaml").read_text())
    doc["name"] = MARKUP_NAME
    doc["vehicles"][0]["id"] = MARKUP_VEHICLE
    doc["tasks"][1]["id"] = MARKUP_TASK
    for vehicle in doc["vehicles"]:
        vehicle["range"] = 9000
    # and a vehicle whose cost per second outweighs every task: it stays home (a layer of its own)
    doc["vehicles"].append({**doc["vehicles"][1], "id": "idle", "cost_weight": 1000.0})
    path = tmp_path / "markup.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_markup_in_names_and_ids_shows_as_text(tmp_path, tab):
    scenario = load_scenario(_markup_scenario(tmp_path))
    result = plan_scenario(scenario)
    assert MARKUP_TASK in result.unassigned  # out of range at 9 km
    write_plan_outputs(result, scenario, tmp_path / "out")
    page = tab.open(tmp_path / "out" / "plan.html")
    assert page.locator("#title").inner_text() == MARKUP_NAME
    assert page.title() == f"{MARKUP_NAME} - mavplan plan"
    assert _layer_label(page, f"vehicle {MARKUP_VEHICLE}:").count() == 1
    assert _layer_label(page, "vehicle idle: 0 tasks").count() == 1
    assert page.locator(".mp-start").count() == 3
    assert page.locator(".mp-v2").count() == 1  # its start, no track, no waypoints
    assert page.locator("script").count() == 3  # data, Leaflet, the map: nothing injected
    assert page.locator("img[src='x'], b[onmouseover]").count() == 0
    text = _popup_text(page, MARKUP_TASK)
    assert f"task {MARKUP_TASK}" in text
    assert re.search(r"unassigned\s+out of range", text)
    assert tab.dialogs == [] and tab.errors == [] and tab.blocked == []


def _tile_png() -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", (256, 256), (205, 225, 205)).save(buf, format="PNG")
    return buf.getvalue()


def test_tiles_option_loads_the_given_template(tmp_path, tab):
    out = tmp_path / "out"
    run = CliRunner().invoke(
        main, ["plan", str(MISSIONS / "tiny-2x4.yaml"), "--out", str(out), "--tiles", TILES]
    )
    assert run.exit_code == 0, run.output
    served: list[str] = []
    png = _tile_png()

    def serve(route: Route) -> None:  # the tile server, on no network
        served.append(route.request.url)
        route.fulfill(status=200, content_type="image/png", body=png)

    tab.context.route("https://tiles.example.test/**", serve)
    page = tab.open(out / "plan.html")
    page.wait_for_selector("img.leaflet-tile-loaded", state="attached", timeout=WAIT_MS)
    pattern = re.compile(r"https://tiles\.example\.test/(\d+)/(\d+)/(\d+)\.png")
    assert served and all(pattern.fullmatch(url) for url in served)
    zooms = {int(pattern.fullmatch(url).group(1)) for url in served}
    assert len(zooms) == 1 and 8 <= zooms.pop() <= 19  # a few km across: a town's zoom
    assert tab.blocked == []  # nothing but the tiles asked for


@pytest.mark.parametrize(
    ("url", "why"),
    [
        ("tiles.example/{z}/{x}/{y}.png", "not an http(s) URL"),
        ("https://tiles.example/{z}/{x}.png", "lacks {y}"),
        ("https://tiles.example/a b/{z}/{x}/{y}.png", "not an http(s) URL"),
    ],
)
def test_bad_tiles_is_a_usage_error_before_planning(tmp_path, url, why):
    run = CliRunner().invoke(
        main,
        ["plan", str(MISSIONS / "tiny-2x4.yaml"), "--out", str(tmp_path / "o"), "--tiles", url],
    )
    assert run.exit_code == 2 and why in run.output and "--tiles" in run.output
    assert not (tmp_path / "o").exists()


def test_script_json_cannot_end_its_script_element():
    doc = {"name": "</script><script>alert(1)</script>", "id": "a&b<!--", "n": [1.5, None]}
    text = script_json(doc)
    assert "<" not in text and ">" not in text and "&" not in text
    assert json.loads(text) == doc


def test_a_bad_tile_url_from_a_caller_writes_nothing(tmp_path):
    scenario = load_scenario(MISSIONS / "tiny-2x4.yaml")
    with pytest.raises(TileUrlError, match="lacks"):
        write_plan_outputs(plan_scenario(scenario), scenario, tmp_path / "out", tiles="https://t/x")
    assert list(tmp_path.iterdir()) == []
