"""``magloc view`` end to end in Debian's Chromium driven by Playwright (recipe: viewer-and-storage.md).

Also: the default bind is loopback only, and bad session files give a message on the page and one line
in the terminal while the server stays up.
"""

from __future__ import annotations

import io
import re
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sessions import save_survey, save_walk, synthetic

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]
CELLS, G = 30, 1.495

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def sessions(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("recordings")
    field = synthetic.make_corridor(CELLS * G, seed=5)
    save_survey(
        synthetic.simulate_survey(field, n_cells=CELLS, cell_length_m=G, samples=200, seed=5),
        folder / "survey.h5",
    )
    walk = synthetic.simulate_walk(
        field,
        synthetic.random_person(6, "P"),
        route=synthetic.parse_route("1-30,30-10"),
        cell_length_m=G,
        seed=6,
    )
    save_walk(walk, folder / "walk.h5")
    (folder / "broken.h5").write_bytes(b"this is not a session")
    return folder


class ViewProcess:
    """``magloc view`` in a subprocess; the port is read from its "serving" line."""

    def __init__(self, args: list[str]) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "magloc_cli", "view", *args, "--port", "0"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=ROOT,
        )
        assert self.proc.stdout is not None
        deadline = time.monotonic() + 60
        self.port = 0
        self.stderr = ""
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            m = re.search(r"serving http://127\.0\.0\.1:(\d+)/", line)
            if m:
                self.port = int(m.group(1))
                break
        if not self.port:
            self.stop()
            pytest.fail(f"magloc view did not start: {self.stderr}")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
        try:
            _, err = self.proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            _, err = self.proc.communicate()
        self.stderr = err or ""
        return self.stderr


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} not found (CI installs Debian's chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; never 'playwright install')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()


def _canvas_image(page: Any) -> np.ndarray:
    from PIL import Image

    png = page.locator("canvas").first.screenshot()
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _open(browser: Any, port: int, wait_text: str) -> Any:
    page = browser.new_page(viewport={"width": 1440, "height": 860})
    page.goto(f"http://127.0.0.1:{port}/")
    page.wait_for_selector("canvas", state="visible", timeout=30000)
    page.get_by_text(wait_text).first.wait_for(timeout=30000)
    return page


def _dismiss_notifications(page: Any) -> None:
    """Close the "Software WebGL rendering detected" toast (SwiftShader) so it covers nothing.

    It appears a moment after the first frame: wait for it briefly, press its close button, and hide
    the notification layer with CSS in this page only, in case another one arrives.
    """
    toast = page.locator(".mantine-Notification-root[role=alert]")
    try:
        toast.first.wait_for(state="visible", timeout=5000)
    except Exception:  # no toast on this renderer: nothing to close
        pass
    for i in range(toast.count()):
        close = toast.nth(i).locator("button.mantine-Notification-closeButton")
        if close.count():
            close.first.click()
    page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
    time.sleep(0.5)


def _screen_position(camera: Any, point: np.ndarray, box: dict[str, float]) -> tuple[float, float]:
    """Page pixels of the world ``point`` (nav frame, m) in a canvas ``box``, seen by a viser camera.

    viser's camera frame is OpenCV's (x right, y down, z forward); ``wxyz`` rotates it into the world.
    """
    from scipy.spatial.transform import Rotation

    w, x, y, z = np.asarray(camera.wxyz, dtype=np.float64)
    R_world_camera = Rotation.from_quat([x, y, z, w]).as_matrix()
    p = R_world_camera.T @ (np.asarray(point, dtype=np.float64) - np.asarray(camera.position))
    assert p[2] > 0, f"{point} is behind the camera"
    tan_half = np.tan(camera.fov / 2)  # vertical field of view
    u = 0.5 + p[0] / p[2] / (2 * tan_half * camera.aspect)
    v = 0.5 + p[1] / p[2] / (2 * tan_half)
    return box["x"] + u * box["width"], box["y"] + v * box["height"]


def test_clicking_a_segment_in_the_3d_view_selects_it(browser: Any, sessions: Path) -> None:
    """A real click at a segment bar's projected screen position selects it (server in this process)."""
    import viser

    from viewer.scene import ViewerState

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    state = ViewerState(server, sessions / "survey.h5", [sessions / "walk.h5"], folder=sessions)
    try:
        page = _open(browser, server.get_port(), "segments located")
        _dismiss_notifications(page)
        deadline = time.monotonic() + 20
        while not server.get_clients() and time.monotonic() < deadline:
            time.sleep(0.1)
        (client,) = server.get_clients().values()
        loc = state.localization()
        assert loc is not None
        by_index = {s.index: s for s in loc.segments}
        chosen = [t for t in state.segments.pick_targets if by_index[t.segment].located][-1]
        assert state.selected_segment is None
        box = page.locator("canvas").first.bounding_box()
        middle = 0.5 * (np.asarray(chosen.start) + np.asarray(chosen.end))
        page.mouse.click(*_screen_position(client.camera, middle, box))
        page.get_by_text(f"segment {chosen.segment}", exact=False).first.wait_for(timeout=15000)
        assert state.selected_segment == chosen.segment
        assert state.selection.box.visible
        seg = by_index[chosen.segment]
        combobox = page.get_by_role("combobox", name="Segment")
        assert combobox.input_value().startswith(f"{seg.index}: cells {seg.start_cell}")
        # a click on empty floor far from every bar changes nothing
        page.mouse.click(box["x"] + 20, box["y"] + box["height"] - 20)
        time.sleep(1.0)
        assert state.selected_segment == chosen.segment
    finally:
        state.close()
        server.stop()


def test_page_shows_scene_plots_selection_and_timeline(browser: Any, sessions: Path) -> None:
    pytest.importorskip("PIL", reason="Pillow is needed to read canvas screenshots")
    view = ViewProcess(
        [
            str(sessions / "survey.h5"),
            str(sessions / "walk.h5"),
            str(sessions / "broken.h5"),
            "--folder",
            str(sessions),
        ]
    )
    try:
        page = _open(browser, view.port, "segments located")
        time.sleep(2.0)  # let SwiftShader draw the scene
        before = _canvas_image(page)
        colours = np.unique(before.reshape(-1, 3) // 16, axis=0).shape[0]
        assert before.std() > 5.0 and colours >= 8, (before.std(), colours)
        assert page.get_by_text("broken.h5").count() >= 1  # the bad walk is explained on the page
        assert page.get_by_text(f"{CELLS} cells of {G} m").count() >= 1
        # fit, traces ×2, Fig. 8, components ×2, Fig. 9 vector fans ×2, α, ĥ
        assert page.locator(".uplot canvas").count() >= 10
        assert page.get_by_text("x–y plane (Fig. 9 left)").count() >= 1
        page.get_by_role("combobox", name="Segment").click()
        page.get_by_role("option", name=re.compile(r"^1: cells")).click()
        page.get_by_text("vs γ4").first.wait_for(timeout=15000)
        time.sleep(1.5)
        selected = _canvas_image(page)
        assert np.abs(selected - before).mean() > 0.05  # the highlight and the fit arrows appeared
        assert page.get_by_text("t = 0.0 s").count() >= 1
        slider_id = page.get_by_text("Time (s)", exact=True).first.get_attribute("for")
        number = page.locator(f"[id='{slider_id}']").locator("xpath=..").locator("input").last
        number.fill("40")
        number.press("Enter")
        page.get_by_text(re.compile(r"t = 40\.0 s · estimate")).first.wait_for(timeout=15000)
        time.sleep(1.0)
        moved = _canvas_image(page)
        assert np.abs(moved - selected).mean() > 0.01  # the walker moved
        # every plot draws its curves: uPlot's automatic range made a series with NaN gaps (the steps and
        # "now" markers, an unknown truth) blank the whole plot, so the viewer fixes each y range
        from PIL import Image

        drawn = {}
        plots = page.locator(".uplot")
        for i in range(plots.count()):
            title = plots.nth(i).locator(".u-title").inner_text()
            img = np.asarray(
                Image.open(io.BytesIO(plots.nth(i).locator("canvas").screenshot())).convert("RGB")
            )
            drawn[title] = int(((img.max(axis=2).astype(int) - img.min(axis=2)) > 80).sum())  # coloured ink
        for key in ("accelerometer norm", "magnetometer", "Fig. 8", "Fig. 12", "ĥ_k components", "fit"):
            title = next(t for t in drawn if key in t)
            assert drawn[title] > 150, drawn
        _dismiss_notifications(page)
        assert page.locator(".mantine-Notification-root").filter(visible=True).count() == 0
        ARTIFACTS.mkdir(exist_ok=True)
        page.screenshot(path=str(ARTIFACTS / "viewer.png"))
        assert view.alive()
    finally:
        err = view.stop()
    assert "broken.h5" in err  # one line in the terminal too


_UPLOTS_JS = """() => Object.values(window.__viserTestpoints?.uplots || {}).map(({chart}) => {
    const x = chart.data[0] || [];
    return {title: chart.root.querySelector('.u-title')?.innerText || '', n: x.length, x0: x[0],
            x1: x[x.length - 1], min: chart.scales.x.min, max: chart.scales.x.max};
})"""
"""Each uPlot chart's x data and x scale, from viser's own test hook (``window.__viserTestpoints``)."""


def _trace_plots(page: Any) -> list[dict[str, Any]]:
    plots = [p for p in page.evaluate(_UPLOTS_JS) if p["title"].startswith(("accelerometer", "magnetometer"))]
    assert len(plots) == 2, plots
    return plots


def _assert_traces_shown(page: Any, when: str) -> None:
    """Both trace plots have data and an x scale over it (what blanked them: a null or stale x scale)."""
    for p in _trace_plots(page):
        assert p["n"] >= 2 and p["min"] is not None and p["max"] is not None, (when, p)
        overlap = min(p["max"], p["x1"]) - max(p["min"], p["x0"])
        assert overlap >= 0.9 * (p["x1"] - p["x0"]), (when, p)


def test_play_keeps_the_timeline_plots_drawn(browser: Any, sessions: Path) -> None:
    """Play, then Pause, then a jump of the slider: the accelerometer and magnetometer plots keep their
    data in view all along (they went blank while playing and kept a stale x axis afterwards)."""
    import viser

    from viewer.scene import ViewerState

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    state = ViewerState(server, sessions / "survey.h5", [sessions / "walk.h5"], folder=sessions)
    page = None
    try:
        page = _open(browser, server.get_port(), "segments located")
        page.wait_for_function("Object.keys(window.__viserTestpoints?.uplots || {}).length >= 10")
        _assert_traces_shown(page, "before Play")
        state.timeline.speed_dropdown.value = "2x"  # type: ignore[misc]
        assert state.toggle_play()
        seen: set[float] = set()
        deadline = time.monotonic() + 60
        while len(seen) < 4 and state.timeline.playing and time.monotonic() < deadline:
            time.sleep(0.3)
            seen.add(round(state.time_s, 1))
            _assert_traces_shown(page, f"playing, t = {state.time_s:.1f} s")
        assert len(seen) >= 4, seen  # the samples were taken while the time moved
        assert not state.toggle_play()
        assert state.timeline.player is not None
        state.timeline.player.join(timeout=5)
        page.wait_for_timeout(800)
        _assert_traces_shown(page, "paused")
        state.set_time(51.0)
        page.wait_for_function(
            """() => Object.values(window.__viserTestpoints.uplots).some(({chart}) =>
                (chart.root.querySelector('.u-title')?.innerText || '').startsWith('accelerometer')
                && chart.data[0][0] > 40)"""
        )
        page.wait_for_timeout(500)
        _assert_traces_shown(page, "after a jump to 51 s")
    finally:
        if page is not None:
            page.close()  # a page left open keeps SwiftShader drawing its scene: the next tests wait on it
        state.close()
        server.stop()


def test_label_widths_hold_the_browsers_text(browser: Any, sessions: Path) -> None:
    """The layout's text widths (viewer.layout.text_width_em) are at least what this browser's label font
    needs, and its line at most LINE_EM: label boxes computed on the server hold the drawn text."""
    import viser

    from viewer import layout
    from viewer.scene import ViewerState

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    state = ViewerState(server, sessions / "survey.h5", [sessions / "walk.h5"], folder=sessions)
    page = None
    try:
        loc = state.localization()
        assert loc is not None
        state.select_segment(loc.segments[0].index)
        texts = [
            h.text
            for h in state.segments.segment_labels + state.segments.row_labels + state.signature.cell_labels
        ]
        texts += [
            state.selection.label.text,
            "▶ 12: ? · g 1.59 vs γ4 1.5 → rejected: g = 1.587 > gamma4 = 1.5",
        ]
        page = _open(browser, server.get_port(), "segments located")
        measured = page.evaluate(
            """(texts) => { const c = document.createElement('canvas').getContext('2d');
                c.font = '100px -apple-system, BlinkMacSystemFont, "Segoe UI", "Roboto", "Helvetica Neue", '
                    + 'Arial, sans-serif';
                const m = c.measureText('Mgj');
                return {line: (m.fontBoundingBoxAscent + m.fontBoundingBoxDescent) / 100,
                        widths: texts.map((t) => c.measureText(t).width / 100)}; }""",
            texts,
        )
        assert measured["line"] <= layout.LINE_EM, measured["line"]
        for text, width in zip(texts, measured["widths"], strict=True):
            assert layout.text_width_em(text) >= width, (text, width)
    finally:
        if page is not None:
            page.close()
        state.close()
        server.stop()


def test_bad_survey_keeps_the_server_up_with_the_error_on_the_page(browser: Any, sessions: Path) -> None:
    view = ViewProcess([str(sessions / "broken.h5"), "--folder", str(sessions)])
    try:
        page = _open(browser, view.port, "open survey")
        assert page.get_by_text("broken.h5").count() >= 1
        assert view.alive()
    finally:
        err = view.stop()
    lines = [ln for ln in err.splitlines() if "broken.h5" in ln]
    assert len(lines) == 1, err


def _non_loopback_address() -> str | None:
    candidates = set()
    try:
        candidates.add(socket.gethostbyname(socket.gethostname()))
    except OSError:
        pass
    if shutil.which("ip"):
        out = subprocess.run(["ip", "-4", "-o", "addr"], capture_output=True, text=True).stdout
        candidates.update(re.findall(r"inet (\d+\.\d+\.\d+\.\d+)", out))
    usable = sorted(a for a in candidates if not a.startswith("127."))
    return usable[0] if usable else None


def test_default_bind_is_loopback_only(sessions: Path) -> None:
    address = _non_loopback_address()
    if address is None:
        pytest.skip("this machine has no non-loopback IPv4 address to test the bind against")
    view = ViewProcess([str(sessions / "survey.h5")])
    try:
        with socket.create_connection(("127.0.0.1", view.port), timeout=5):
            pass
        with pytest.raises(OSError):
            with socket.create_connection((address, view.port), timeout=5):
                pass
    finally:
        view.stop()


def test_a_floor_page_loads_and_shows_its_corridors(browser: Any, tmp_path: Path) -> None:
    """``magloc view FLOOR.h5``: the floor's page (its title, the *Floor* panel with every corridor in its
    picker), the plan drawn (not blank); a screenshot in test-artifacts/viewer-floor.png."""
    pytest.importorskip("PIL", reason="Pillow is needed to read canvas screenshots")
    from sessions import save_floor
    from viewer.floor_bench import loop_floor

    floor = loop_floor()
    save_floor(floor, tmp_path / "loop.h5")
    view = ViewProcess([str(tmp_path / "loop.h5"), "--folder", str(tmp_path)])
    page = None
    try:
        page = _open(browser, view.port, f"{len(floor.corridors)} corridors")
        assert page.get_by_text("floor", exact=True).count() >= 1
        page.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
        corridor = page.get_by_role("combobox", name="Corridor")
        assert corridor.input_value() == floor.names[0]
        text = page.locator("body").inner_text()
        assert f"corridor 1 of {len(floor.corridors)}" in text, text[:2000]
        time.sleep(3.0)  # let SwiftShader draw the plan
        from PIL import Image

        ARTIFACTS.mkdir(exist_ok=True)
        shot = ARTIFACTS / "viewer-floor.png"
        page.screenshot(path=str(shot), timeout=180000)  # the page, not the canvas: no wait for "stable"
        box = page.locator("canvas").first.bounding_box()
        image = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int16)
        image = image[
            int(box["y"]) : int(box["y"] + box["height"]), int(box["x"]) : int(box["x"] + 0.7 * box["width"])
        ]
        colours = np.unique(image.reshape(-1, 3) // 16, axis=0).shape[0]
        assert image.std() > 5.0 and colours >= 6, (image.std(), colours)
        assert view.alive()
    finally:
        if page is not None:
            page.close()
        view.stop()
