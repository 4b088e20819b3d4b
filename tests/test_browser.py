"""The viewer page in a real headless Chromium (Debian's `chromium`, driven by Playwright for
Python): `nbar serve` on loopback, a preset through plan and refine, the animation and the
topology text, bad input and its message, the no-path view, the downloads, a 1,000-link path,
and the screenshot the README shows: `python -m pytest tests/test_browser.py -k screenshot
--screenshot docs/figures/viewer.png` rewrites docs/figures/viewer.png; without the option it
goes to the test's temporary folder.

Without a Chromium binary (NBAR_CHROMIUM, default /usr/bin/chromium) or the playwright package
these tests skip, unless NBAR_REQUIRE_BROWSER=1 (as `.ci/run` sets), where they fail instead.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import numpy as np
import pytest

import planner
import refine
from service.launch import free_port, nbar, start, stop
from tests.truth import check_path

CHROMIUM = os.environ.get("NBAR_CHROMIUM", "/usr/bin/chromium")
# The flags this machine's closed network needs (see the env tool's machines/python.md).
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync"]


def _browser_missing() -> str | None:
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "the playwright package is not installed (pip install -e '.[test]')"
    if not Path(CHROMIUM).exists():
        return f"no Chromium at {CHROMIUM} (apt-get install chromium, or set NBAR_CHROMIUM)"
    return None


_MISSING = _browser_missing()
if _MISSING and os.environ.get("NBAR_REQUIRE_BROWSER") == "1":
    raise RuntimeError(f"NBAR_REQUIRE_BROWSER=1 but {_MISSING}")
pytestmark = pytest.mark.skipif(_MISSING is not None, reason=_MISSING or "")


@pytest.fixture(scope="module")
def url():
    port = free_port()
    proc = start([nbar(), "serve", "--host", "127.0.0.1", "--port", str(port), "--workers", "1"], port)
    try:
        yield f"http://127.0.0.1:{port}/"
    finally:
        stop(proc)


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=FLAGS)
        yield b
        b.close()


@pytest.fixture
def page(browser, url):
    """A fresh page on the viewer, presets loaded; fails the test on any script error."""
    context = browser.new_context(viewport={"width": 1500, "height": 1000}, accept_downloads=True)
    pg = context.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" and "status of 4" not in m.text else None)
    pg.goto(url)
    wait_status(pg, "ready")
    yield pg
    context.close()
    assert not errors, errors


def wait_status(pg, prefix: str, timeout: float = 60_000) -> str:
    pg.wait_for_function("p => document.getElementById('status').textContent.startsWith(p)", arg=prefix,
                         timeout=timeout)
    return pg.inner_text("#status")


def wait_error(pg) -> str:
    pg.wait_for_selector("#error:not([hidden])", timeout=30_000)
    return pg.inner_text("#error")


def problem(pg) -> dict:
    return json.loads(pg.input_value("#problem"))


def inked(pg, canvas: str) -> int:
    """Pixels of `canvas` that are not blank."""
    return pg.evaluate("""id => { const c = document.getElementById(id);
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let k = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) k++; return k; }""", canvas)


def coloured(pg, canvas: str, rgb: tuple[int, int, int]) -> int:
    """Pixels of `canvas` within 40 of colour `rgb`."""
    return pg.evaluate("""([id, r, g, b]) => { const c = document.getElementById(id);
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let k = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i + 3] > 200 && Math.abs(d[i] - r) + Math.abs(d[i + 1] - g)
            + Math.abs(d[i + 2] - b) < 40) k++; return k; }""", [canvas, *rgb])


def scrub(pg, value: int) -> None:
    pg.eval_on_selector("#scrubber", "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input')); }", value)


def frames(pg) -> int:
    return pg.evaluate("window.nbarViewer.framesDrawn")


def test_preset_plans_refines_animates_and_makes_the_screenshot(page, request, tmp_path):
    names = page.eval_on_selector_all("#preset option", "os => os.map(o => o.value)")
    assert names == ["fig1_connected", "fig1_two_components", "grashof", "non_grashof", "twenty_bar",
                     "fifty_bar_three_long", "custom"]
    p = problem(page)
    assert len(p["lengths"]) == 6
    # the option inputs hold the service's defaults (from /v1/examples, not restated in the page)
    assert float(page.input_value("#max-step")) == planner.DEFAULT_MAX_STEP
    assert int(page.input_value("#knots")) == refine.RefineOptions().knots
    assert page.input_value("#strategy") == planner.DEFAULT_STRATEGY
    assert page.eval_on_selector_all("#strategy option", "os => os.map(o => o.value)") == list(planner.STRATEGIES)

    page.click("#plan-btn")
    assert "planned:" in wait_status(page, "planned")
    topo = page.inner_text("#topology")
    assert "connected: 1 component, dimension 3" in topo and "start: valid; goal: valid" in topo
    planned = np.array(page.evaluate("window.nbarViewer.plan.path"))
    check_path(p["lengths"], p["start"], p["goal"], planned, 0.05)  # what the page animates is a real path
    assert inked(page, "planned-canvas") > 500 and inked(page, "angles-canvas") > 500

    page.click("#refine-btn")
    assert wait_status(page, "refined: ").split()[1] in ("optimal", "acceptable")
    assert page.inner_text("#refined-caption").split(",")[0] in ("optimal", "acceptable")
    refined = np.array(page.evaluate("window.nbarViewer.refined.path"))
    check_path(p["lengths"], p["start"], p["goal"], refined, 0.05)
    assert inked(page, "refined-canvas") > 500

    # the scrubber moves both linkages through their samples, and the frames are different pictures
    scrub(page, 0)
    label0, picture0 = page.inner_text("#frame-label"), page.eval_on_selector("#planned-canvas", "c => c.toDataURL()")
    assert label0.startswith(f"planned 1/{len(planned)}") and f"refined 1/{len(refined)}" in label0
    scrub(page, 1000)
    assert page.inner_text("#frame-label").startswith(f"planned {len(planned)}/{len(planned)}")
    assert page.eval_on_selector("#planned-canvas", "c => c.toDataURL()") != picture0

    # play: frames are drawn by requestAnimationFrame until the end, then the button says Play again
    scrub(page, 0)
    before = frames(page)
    page.click("#play-btn")
    page.wait_for_function("n => window.nbarViewer.framesDrawn > n + 20", arg=before, timeout=30_000)
    page.wait_for_function("!window.nbarViewer.playing", timeout=30_000)
    assert page.inner_text("#play-btn") == "Play" and page.input_value("#scrubber") == "1000"

    scrub(page, 300)
    screenshot = Path(request.config.getoption("--screenshot") or tmp_path / "viewer.png")
    screenshot.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(screenshot), full_page=True)
    assert screenshot.stat().st_size > 20_000


def test_bad_input_shows_the_api_message(page):
    p = problem(page)
    page.fill("#problem", json.dumps({**p, "start": [p["start"][0] + 0.0, *[a + 0.3 for a in p["start"][1:]]]}))
    page.click("#plan-btn")
    message = wait_error(page)
    assert "422:" in message and "start: `start` does not close: relative closure residual" in message

    page.fill("#problem", json.dumps({**p, "lengths": [-1.0, *p["lengths"][1:]]}))
    page.click("#plan-btn")
    assert "422: lengths: `lengths[0]` is -1.0: lengths must be positive" in wait_error(page)

    page.fill("#problem", '{"lengths": [1, 2')
    page.click("#plan-btn")
    assert "the problem box is not valid JSON" in wait_error(page)

    page.fill("#random-n", "6")
    page.select_option("#random-family", "grashof")
    page.click("#random-btn")
    assert "n: `n` = 6 does not fit family 'grashof'" in wait_error(page)

    page.select_option("#preset", "fig1_connected")  # a good problem clears the message on the next call
    page.click("#plan-btn")
    wait_status(page, "planned")
    assert page.is_hidden("#error")


def test_no_path_is_shown_with_its_reason_and_the_components_in_two_colours(page):
    page.select_option("#preset", "fig1_two_components")
    page.click("#plan-btn")
    status = wait_status(page, "no path")
    assert "different components" in status and "Kapovich-Millson" in status
    topo = page.inner_text("#topology")
    assert "two_components: 2 components, dimension 3" in topo and "long links: 0, 1, 2" in topo
    assert "start: component +1; goal: component −1" in topo
    assert coloured(page, "planned-canvas", (31, 111, 235)) > 200  # start: component +1, blue
    assert coloured(page, "planned-canvas", (209, 36, 47)) > 100  # goal: component -1, red
    assert page.is_disabled("#play-btn") and page.is_disabled("#plan-csv")


def test_downloads_are_the_api_exports(page):
    p = problem(page)
    page.click("#refine-btn")  # plans first, then refines
    wait_status(page, "refined")
    with page.expect_download() as d:
        page.click("#plan-csv")
    rows = list(csv.reader(io.StringIO(Path(d.value.path()).read_text())))
    assert rows[0] == ["s"] + [f"theta_{i}" for i in range(6)] and float(rows[-1][0]) == 1.0
    check_path(p["lengths"], p["start"], p["goal"], np.array(rows[1:], float)[:, 1:], 0.05)
    with page.expect_download() as d:
        page.click("#refine-jt")
    assert d.value.suggested_filename == "nbar-refined.joint_trajectory.json"
    traj = json.loads(Path(d.value.path()).read_text())
    assert traj["joint_names"] == [f"J{i}" for i in range(6)]
    assert len(traj["points"]) == page.evaluate("window.nbarViewer.refined.path.length")
    with page.expect_download() as d:
        page.click("#refine-csv")
    assert Path(d.value.path()).read_text().startswith("t,theta_0,")


#: A main-thread task this long is a freeze (the page measured at most 189 ms while a plan's JSON
#: arrives, and a few ms per frame while it plays).
FREEZE_MS = 1000


def long_tasks_since(pg, since: float) -> list[float]:
    """Durations (ms) of the main thread's long tasks that began at or after `since` (page time)."""
    return pg.evaluate("t => window.longTasks.filter(e => e.start >= t).map(e => e.duration)", since)


def test_a_thousand_link_path_animates_without_freezing_the_page(page, record_property):
    page.evaluate("""() => { window.longTasks = []; new PerformanceObserver(l => { for (const e of l.getEntries())
        window.longTasks.push({ start: e.startTime, duration: e.duration }); }).observe({ type: 'longtask', buffered: true }); }""")
    page.fill("#random-n", "1000")
    page.select_option("#random-family", "connected")
    page.click("#random-btn")
    wait_status(page, "drew a random connected problem")
    page.click("#plan-btn")
    wait_status(page, "planned", timeout=120_000)
    samples = page.evaluate("window.nbarViewer.plan.path.length")
    assert page.evaluate("window.nbarViewer.plan.path[0].length") == 1000 and samples > 100
    before = frames(page)
    playing_since = page.evaluate("performance.now()")
    page.click("#play-btn")
    page.wait_for_function("n => window.nbarViewer.framesDrawn > n + 30", arg=before, timeout=30_000)
    page.click("#play-btn")  # the page still takes a click while it animates: pause
    assert not page.evaluate("window.nbarViewer.playing")
    scrub(page, 250)
    assert page.inner_text("#frame-label").startswith("planned ")
    assert inked(page, "planned-canvas") > 1000
    everything, playing = long_tasks_since(page, 0), long_tasks_since(page, playing_since)
    record_property("longest_task_ms", max(everything or [0]))
    assert max(everything or [0]) < FREEZE_MS, everything
    assert max(playing or [0]) < FREEZE_MS, playing
    # the measurement sees a freeze when there is one: block the main thread past the bound
    blocked_since = page.evaluate("performance.now()")
    page.evaluate(f"() => setTimeout(() => {{ const t = performance.now(); while (performance.now() - t < {FREEZE_MS + 200}); }})")
    page.wait_for_function("t => window.longTasks.some(e => e.start >= t)", arg=blocked_since, timeout=10_000)
    assert max(long_tasks_since(page, blocked_since)) >= FREEZE_MS


def test_a_service_with_an_api_key_asks_for_it_and_works_once_given(browser):
    port = free_port()
    proc = start([nbar(), "serve", "--host", "127.0.0.1", "--port", str(port), "--workers", "1"], port,
                 env={"NBAR_API_KEY": "s3cret"})
    try:
        pg = browser.new_page()
        pg.goto(f"http://127.0.0.1:{port}/")
        message = wait_error(pg)
        assert message.startswith("401: missing or wrong API key") and "enter the service's API key above" in message
        pg.fill("#api-key", "s3cret")
        pg.dispatch_event("#api-key", "change")
        wait_status(pg, "ready")
        assert pg.is_hidden("#error")
        pg.click("#plan-btn")
        wait_status(pg, "planned")
        pg.close()
    finally:
        stop(proc)


def test_refine_after_changing_an_option_plans_again_with_it(page):
    page.click("#plan-btn")
    wait_status(page, "planned")
    fast = page.evaluate("window.nbarViewer.plan.moves.map(m => m.kind)")
    page.select_option("#strategy", "paper")
    page.click("#refine-btn")
    wait_status(page, "refined")
    paper = page.evaluate("window.nbarViewer.plan.moves.map(m => m.kind)")
    assert paper != fast and "accordion" in paper and "accordion" not in fast


def test_past_the_drawing_cap_the_page_says_so_and_topology_still_works(page):
    page.fill("#random-n", "2500")
    page.select_option("#random-family", "connected")
    page.click("#random-btn")
    wait_status(page, "drew a random connected problem")
    page.click("#plan-btn")
    assert "planning failed: this page draws motions of up to 2000 links and the problem has 2500" in wait_error(page)
    page.click("#topology-btn")
    wait_status(page, "topology: connected")
    assert "dimension 2497" in page.inner_text("#topology")


def _pivot_pixel(pg, index: int) -> tuple[float, float]:
    """Where pivot `index` of the box's mechanism is drawn, in page coordinates (the editor's map)."""
    return tuple(pg.evaluate("""i => { const c = document.getElementById('planned-canvas');
        const box = JSON.parse(document.getElementById('problem').value);
        const r = c.getBoundingClientRect(); const p = box.mechanism.pivots[i];
        const pts = box.mechanism.pivots, xs = pts.map(q => q[0]), ys = pts.map(q => q[1]);
        const span = Math.max(Math.max(...xs) - Math.min(...xs), Math.max(...ys) - Math.min(...ys), 1e-9), pad = 0.35 * span;
        const b = {xmin: Math.min(...xs) - pad, xmax: Math.max(...xs) + pad, ymin: Math.min(...ys) - pad, ymax: Math.max(...ys) + pad};
        const s = Math.min(c.width / (b.xmax - b.xmin), c.height / (b.ymax - b.ymin));
        const ox = (c.width - s * (b.xmax - b.xmin)) / 2 - s * b.xmin, oy = (c.height + s * (b.ymax - b.ymin)) / 2 + s * b.ymin;
        return [r.left + (ox + s * p[0]) * r.width / c.width, r.top + (oy - s * p[1]) * r.height / c.height]; }""", index))


def test_a_designer_drags_pivots_drives_the_crank_and_sees_the_coupler_curve(page):
    page.click("#mech-new")
    box = problem(page)
    assert box["mechanism"]["joint_names"] == ["crank", "O2", "B", "A"] and box["units"] == "deg"
    assert page.eval_on_selector_all("#drive-joint option", "os => os.map(o => o.value)") == ["crank", "O2", "B", "A"]
    # drag pivot B (index 2) by some pixels: the box's pivots follow, the others stay
    page.check("#mech-edit")
    before = box["mechanism"]["pivots"]
    x, y = _pivot_pixel(page, 2)
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 12, y - 9, steps=4)
    page.mouse.up()
    after = problem(page)["mechanism"]["pivots"]
    assert after[2] != before[2] and after[2][0] > before[2][0] and after[2][1] > before[2][1]
    assert [after[i] for i in (0, 1, 3)] == [before[i] for i in (0, 1, 3)]
    page.uncheck("#mech-edit")
    # drive the crank to -60 degrees, plan: the crank moves monotonically to it, the coupler curve is drawn
    page.select_option("#drive-joint", "crank")
    page.fill("#drive-target", "-60")
    page.click("#drive-btn")
    assert problem(page)["goal"] == {"joints": {"crank": -60}}
    page.click("#plan-btn")
    assert "planned" in wait_status(page, "planned")
    plan = page.evaluate("window.nbarViewer.plan")
    crank = np.array([row[3] for row in plan["path"]]) + np.pi  # link 3 runs A -> O1: the crank's direction + pi
    assert np.all(np.diff(crank) > 0) or np.all(np.diff(crank) < 0)
    joint = planner.Mechanism.from_pivots(after).joint_angles(np.array(plan["path"]))[:, 0]
    assert np.degrees(joint[-1]) == pytest.approx(-60.0, abs=1e-6)
    assert list(plan["coupler"]) == ["P"] and len(plan["coupler"]["P"]) == len(plan["path"])
    assert coloured(page, "planned-canvas", (0x82, 0x50, 0xDF)) > 50  # the coupler curve, in purple
    assert page.inner_text("#limits-note") == "joint limits kept"
    # a limit on joint B that the motion leaves: the page says which joint and where
    box = problem(page)
    q = planner.Mechanism.from_pivots(box["mechanism"]["pivots"]).joint_angles(np.array(plan["path"]))
    lo = float(np.degrees(q[:, 2].min()) + 5)
    box["mechanism"]["joint_limits"] = [None, None, [lo, 179.0], None]
    page.fill("#problem", json.dumps(box))
    page.dispatch_event("#problem", "change")
    page.click("#refine-btn")
    wait_status(page, "refined")
    note = page.inner_text("#limits-note")
    assert note.startswith("joint limits broken: B at sample") and str(int(lo)) in note
    assert page.evaluate("window.nbarViewer.refined.status") == "fallback"


def _obstacle_pixel(pg, index: int) -> tuple[float, float]:
    """Where obstacle `index` of the box is drawn on the planned canvas, in page coordinates."""
    return tuple(pg.evaluate("""i => { const c = document.getElementById('planned-canvas');
        const box = JSON.parse(document.getElementById('problem').value); const o = box.obstacles[i];
        const [x, y] = o.disc ? o.disc.center : o.point; const [cx, cy] = window.nbarViewer.idleMap(x, y);
        const r = c.getBoundingClientRect(); return [r.left + cx * r.width / c.width, r.top + cy * r.height / c.height]; }""",
                             index))


def test_obstacles_are_drawn_added_dragged_resized_and_planned_around(page):
    from planner.random import blocking_obstacles, random_problem

    rng = np.random.default_rng(0)
    p = random_problem(6, "connected", rng)
    specs = blocking_obstacles(p, 3, rng)
    box = {"lengths": p.lengths.tolist(), "start": p.start.tolist(), "goal": p.goal.tolist(), "obstacles": specs}
    page.fill("#problem", json.dumps(box))
    page.dispatch_event("#problem", "change")
    fill = page.evaluate("""() => { const c = document.getElementById('planned-canvas');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let k = 0;
        for (let i = 3; i < d.length; i += 4) if (d[i] > 60 && d[i] < 130) k++; return k; }""")  # the translucent fills
    page.click("#plan-btn")
    assert "planned" in wait_status(page, "planned")
    caption = page.inner_text("#planned-caption")
    assert "certified clearance" in caption, caption
    plan = page.evaluate("window.nbarViewer.plan")
    assert plan["clearance"]["obstacle"] in {s["name"] for s in specs}
    path = np.array(plan["path"])
    check_path(p.lengths, p.start, p.goal, path, planner.DEFAULT_MAX_STEP)
    from tests import truth

    assert truth.least_distance(p.lengths, truth.resampled(p.lengths, path), specs) > 0
    assert coloured(page, "planned-canvas", (0xD1, 0x24, 0x2F)) > 20  # the obstacle where clearance is least, in red
    assert fill > 50
    # add a disc, drag it, then shift-drag to resize it: the box follows
    page.click("#add-disc")
    box = problem(page)
    disc = box["obstacles"][-1]["disc"]
    page.check("#obstacle-edit")
    x, y = _obstacle_pixel(page, len(box["obstacles"]) - 1)
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 15, y - 10, steps=4)
    page.mouse.up()
    moved = problem(page)["obstacles"][-1]["disc"]
    assert moved["center"][0] > disc["center"][0] and moved["center"][1] > disc["center"][1]
    assert moved["radius"] == disc["radius"]
    x, y = _obstacle_pixel(page, len(box["obstacles"]) - 1)
    page.keyboard.down("Shift")
    page.mouse.move(x + 3, y)
    page.mouse.down()
    page.mouse.move(x + 12, y, steps=4)
    page.mouse.up()
    page.keyboard.up("Shift")
    assert problem(page)["obstacles"][-1]["disc"]["radius"] > moved["radius"]
    page.uncheck("#obstacle-edit")


def test_a_no_path_among_obstacles_shows_its_winding_certificate(page, pinned):
    box = pinned
    page.fill("#problem", json.dumps(box))
    page.dispatch_event("#problem", "change")
    page.click("#plan-btn")
    status = wait_status(page, "no path")
    assert "winds" in status and "'pin'" in status
    assert page.evaluate("window.nbarViewer.noPath.certificate.kind") == "winding"
    assert "among obstacles: clearance" in page.inner_text("#topology")


def test_a_driven_crank_into_obstacles_shows_the_first_contact(page):
    page.click("#mech-new")
    box = problem(page)
    o1, a = np.array(box["mechanism"]["pivots"][0]), np.array(box["mechanism"]["pivots"][3])
    crank = np.linalg.norm(a - o1)
    heading = np.degrees(np.arctan2(*(a - o1)[::-1]))
    box["obstacles"] = [{"point": (o1 + crank * np.array([np.cos(np.radians(d)), np.sin(np.radians(d))])).tolist(),
                         "name": f"post{k}"} for k, d in enumerate((heading - 20, heading + 20))]
    page.fill("#problem", json.dumps(box))
    page.dispatch_event("#problem", "change")
    page.click("#plan-btn")
    message = wait_error(page)
    assert "hits obstacle 'post" in message and "deg" in message, message


def test_a_mechanism_with_inertia_plots_named_joints_against_time_torques_and_pivot_forces(page):
    page.click("#mech-new")
    box = problem(page)
    box["mechanism"]["inertia"] = [{"mass": 0.0, "com": [0.5, 0.0], "inertia": 0.0},
                                   {"mass": 1.2, "com": [0.5, 0.0], "inertia": 0.9},
                                   {"mass": 2.0, "com": [0.5, 0.1], "inertia": 1.6},
                                   {"mass": 0.5, "com": [0.5, 0.0], "inertia": 0.04}]
    box["mechanism"]["gravity"] = [0.0, -9.81]
    box["mechanism"]["actuated"] = ["crank"]
    page.fill("#problem", json.dumps(box))
    page.dispatch_event("#problem", "change")
    page.fill("#velocity", "90")
    page.fill("#acceleration", "360")
    page.fill("#joints", "crank, B")
    page.click("#refine-btn")
    assert "refined" in wait_status(page, "refined")
    title = page.inner_text("#angles-title")
    assert title.startswith("Joint angles (°) against time"), title
    assert page.inner_text("#legend") == "joints plotted (of 4): crank B"
    assert page.is_visible("#torques-figure") and inked(page, "torques-canvas") > 500
    dynamics = page.evaluate("window.nbarViewer.refined.dynamics")
    assert dynamics["actuated"] == ["crank"] and len(dynamics["reactions"][0]) == 4
    scrub(page, 500)
    assert coloured(page, "refined-canvas", (0xBF, 0x87, 0x00)) > 20  # the pivot forces' arrows


def _joint_pixel(pg, name: str) -> tuple[float, float]:
    """Where joint `name` of the linkage panel's description is drawn, in page coordinates."""
    return tuple(pg.evaluate("""n => { const c = document.getElementById('linkage-canvas');
        const j = window.nbarLinkage.description.joints.find(j => j.name === n);
        const panel = window.nbarLinkagePanel; const [cx, cy] = panel.map.to(...j.at);
        const r = c.getBoundingClientRect(); return [r.left + cx * r.width / c.width, r.top + cy * r.height / c.height]; }""",
                             name))


def test_a_linkage_shows_its_circuits_plans_through_a_dead_point_and_is_redesigned_by_dragging(page):
    names = page.eval_on_selector_all("#linkage-example option", "os => os.map(o => o.value)")
    assert {"slider-crank", "watt-ii", "stephenson-iii", "jansen", "klann"} <= set(names)
    page.select_option("#linkage-example", "stephenson-iii")
    assert inked(page, "linkage-canvas") > 500  # the linkage drawn, its coupler plate filled
    page.click("#linkage-topology-btn")
    page.wait_for_function("document.getElementById('linkage-status').textContent.includes('circuits, certified')")
    report = page.inner_text("#linkage-report")
    assert report.startswith("mobility 1, 3 circuits") and "dead points" in report and "D: link5, output in line" in report
    assert inked(page, "linkage-ranges") > 500  # the circuits' ranges, coloured
    # a goal on the drawn circuit's other branch: the motion passes a dead point, which the page marks
    page.fill("#linkage-target", "100")
    page.select_option("#linkage-signs", label="D flipped")
    page.click("#linkage-plan-btn")
    page.wait_for_function("document.getElementById('linkage-status').textContent.startsWith('planned')")
    status = page.inner_text("#linkage-status")
    assert "through 1 dead point" in status
    plan = page.evaluate("window.nbarLinkage.plan")
    [dead] = plan["dead_points"]
    page.eval_on_selector("#linkage-scrubber", "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input')); }",
                          dead["sample"])
    assert page.evaluate("window.nbarLinkage.deadShown.joint") == "D"
    assert "dead point at crank" in page.inner_text("#linkage-frame")
    assert coloured(page, "linkage-canvas", (0xD1, 0x24, 0x2F)) > 30  # the links in line, drawn red
    page.click("#linkage-play")
    page.wait_for_function("window.nbarLinkage.frame > 20")
    # drag joint B: the description's drawing follows and the circuits are certified again
    page.check("#linkage-edit")
    before = page.evaluate("window.nbarLinkage.description.joints.find(j => j.name === 'B').at")
    x, y = _joint_pixel(page, "B")
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 10, y - 8, steps=4)
    page.mouse.up()
    after = page.evaluate("window.nbarLinkage.description.joints.find(j => j.name === 'B').at")
    assert after[0] > before[0] and after[1] > before[1]
    page.wait_for_function("document.getElementById('linkage-status').textContent.includes('circuits, certified')")
    assert page.evaluate("window.nbarLinkage.plan") is None


def test_a_linkage_motion_is_timed_with_its_torque_plotted_and_its_pin_forces_drawn(page):
    page.select_option("#linkage-example", "slider-crank")
    page.fill("#linkage-target", "160")
    page.click("#linkage-time-btn")
    page.wait_for_function("document.getElementById('linkage-status').textContent.startsWith('timed')", timeout=60_000)
    status = page.inner_text("#linkage-status")
    assert "crank peak" in status and "N·m" in status
    answer = page.evaluate("window.nbarLinkage.plan")
    assert page.evaluate("window.nbarLinkage.timed") is True
    dyn = answer["dynamics"]
    assert dyn["actuated"] == ["crank"] and len(dyn["torques"]) == len(answer["path"]) == len(answer["times"])
    assert [p[0] for p in dyn["pins"]] == ["O", "A", "A", "B"]
    assert inked(page, "linkage-torque") > 300  # the crank's torque over time, plotted
    assert "crank: torque or force over" in page.inner_text("#linkage-torque-caption")
    middle = len(answer["path"]) // 2
    page.eval_on_selector("#linkage-scrubber", "(el, v) => { el.value = String(v); el.dispatchEvent(new Event('input')); }",
                          middle)
    assert page.evaluate("window.nbarLinkage.arrows") == 3  # O, A and B: one arrow per pin
    assert coloured(page, "linkage-canvas", (0xBF, 0x87, 0x00)) > 20  # the pin forces' arrows
    assert " s, crank torque or force " in page.inner_text("#linkage-frame")
