"""`softrigid view` in a real browser: headless Chromium (Debian's ``chromium``) driven by
Playwright, WebGL rendered in software (SwiftShader).

The test starts the command on the loopback address, opens the page, waits for the scene
and the readout, moves the tension slider, and checks that the fingertip readout and the
rendered image change, that the travel slider follows the solved travel, that nothing was fetched from anywhere but the server, that a bad
modulus typed in the page is refused with the command line's field-named message, and
that Ctrl-C ends the server cleanly. A page opened while a viewer computes its first shape
says it is loading. Screenshots go to the test's output folder
(``tmp_path``). Skipped, with the reason, only where chromium or Playwright is absent.
"""

from __future__ import annotations

import io
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=swiftshader", "--enable-unsafe-swiftshader"]
TIP = re.compile(r"left fingertip: \[([-\d.]+), ([-\d.]+), ([-\d.]+)\] mm; tension ([-\d.]+) N")

pytestmark = [
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install -y chromium)"),
]
playwright_api = pytest.importorskip("playwright.sync_api", reason="Playwright for Python is not installed "
                                                                   "(pip install playwright)")
pytest.importorskip("viser", reason="viser is not installed (pip install 'softrigid[view]')")


def _same_package_env() -> dict:
    """The environment of a child process that imports the softrigid this test imports (the installed
    one under CI: its numba cache is the one the suite warmed, where a fresh ``src`` would compile
    every kernel again, ~95 s on 2 cores)."""
    import softrigid

    root = str(Path(softrigid.__file__).resolve().parents[1])
    return dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")])))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server():
    """`softrigid view paper_power` on 127.0.0.1; yields (process, url); Ctrl-C at the end."""
    env = _same_package_env()
    proc = subprocess.Popen([sys.executable, "-m", "softrigid.app.cli", "view", "paper_power", "--host", "127.0.0.1",
                             "--port", str(_free_port()), "--no-browser"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = proc.stdout.readline().strip()  # the first line of stdout (blocks until the server is up)
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", url), (url, proc.stderr.read() if proc.poll() else "")
        yield proc, url
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)  # Ctrl-C
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)


SLOW_START = r"""
import os, socket, sys, threading, time
from softrigid.app.view_model import ViewModel
from softrigid.app.viewer import Viewer
from softrigid.io.design import load_design

port, release = int(sys.argv[1]), sys.argv[2]
model = ViewModel(load_design("paper_power"))
update, first = model.update, [True]

def slow(controls):  # the first solve waits for the test (at most 300 s): a page opened meanwhile sees it load
    if first[0]:
        first[0] = False
        end = time.monotonic() + 300.0
        while not os.path.exists(release) and time.monotonic() < end:
            time.sleep(0.05)
    return update(controls)

model.update = slow
threading.Thread(target=Viewer, args=(model, "127.0.0.1", port, "paper-power"), daemon=True).start()
while True:  # until the server listens: its port can no longer be bound
    try:
        with socket.socket() as s:
            s.bind(("127.0.0.1", port))
        time.sleep(0.05)
    except OSError:
        break
# the viewer sends viser's banner to stderr by redirecting sys.stdout meanwhile: the real stdout
sys.__stdout__.write(f"http://127.0.0.1:{port}/\n")
sys.__stdout__.flush()
try:
    while True:
        time.sleep(3600.0)
except KeyboardInterrupt:
    os._exit(0)
"""
"""A viewer whose first solve waits until a file exists (the test creates it once the page said it is
loading), on 127.0.0.1 (argv: port, that file's path)."""

PAGE_SECONDS = 120.0
"""s: the longest wait for the page to show a state (2-5 s in software WebGL on 2 quiet cores, 14 s seen
beside four other jobs)."""


def _launch(p, tmp_path):
    return p.chromium.launch_persistent_context(str(tmp_path / "profile"), executable_path=CHROMIUM, args=FLAGS,
                                                headless=True, viewport={"width": 1200, "height": 800})


def _page_text(page) -> str:
    return page.evaluate("document.body ? document.body.innerText : ''")


def test_a_page_opened_while_the_viewer_starts_says_it_is_loading(tmp_path):
    env = _same_package_env()
    release = tmp_path / "release"
    proc = subprocess.Popen([sys.executable, "-c", SLOW_START, str(_free_port()), str(release)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        url = proc.stdout.readline().strip()
        assert re.fullmatch(r"http://127\.0\.0\.1:\d+/", url), (url, proc.stderr.read() if proc.poll() else "")
        with playwright_api.sync_playwright() as p:
            context = _launch(p, tmp_path)
            try:
                page = context.new_page()
                page.goto(url)
                # before the first shape: the control panel says it is loading (not an empty panel)
                text = _wait(lambda: (lambda t: t if "loading" in t else None)(_page_text(page)),
                             PAGE_SECONDS, "the loading state")
                assert "status: loading" in text and "converged" not in text, text
                page.screenshot(path=str(tmp_path / "loading.png"))
                release.write_text("")  # the first solve may now run: the readout replaces the loading state
                _wait(lambda: page.get_by_text("status: converged").count() > 0, PAGE_SECONDS, "the first equilibrium")
                assert "loading" not in _page_text(page)
                page.screenshot(path=str(tmp_path / "loaded.png"))
            finally:
                context.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


def _motor_travel(page) -> float:
    """mm: the motor travel of the readout."""
    m = re.search(r"motor travel ([-\d.]+) mm", page.get_by_text("motor travel").first.inner_text())
    assert m
    return float(m.group(1))


def _slider_value(page, label: str) -> float:
    """The value shown by the slider labelled ``label`` (its thumb's aria-valuenow)."""
    return float(_control(page, label).locator('[role="slider"]').first.get_attribute("aria-valuenow"))


def _readout(page) -> tuple[np.ndarray, float]:
    text = page.get_by_text("left fingertip:").first.inner_text()
    m = TIP.search(text)
    assert m, text
    return np.array([float(m.group(i)) for i in (1, 2, 3)]), float(m.group(4))


def _wait(predicate, seconds: float, what: str):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"timed out after {seconds:g} s waiting for {what}")


def _control(page, label: str):
    """The input element of the control labelled ``label`` (viser labels point at it)."""
    target = page.locator("label", has_text=label).first.get_attribute("for")
    return page.locator(f'[id="{target}"]')


def _image(path: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(path.read_bytes())).convert("RGB"), dtype=float)


def test_view_in_chromium(server, tmp_path):
    proc, url = server
    outside = []
    with playwright_api.sync_playwright() as p:
        context = p.chromium.launch_persistent_context(str(tmp_path / "profile"), executable_path=CHROMIUM,
                                                       args=FLAGS, headless=True,
                                                       viewport={"width": 1200, "height": 800})
        try:
            page = context.new_page()
            own = (url.rstrip("/"), url.replace("http", "ws", 1).rstrip("/"), "data:", "blob:")
            page.on("request", lambda r: None if r.url.startswith(own) else outside.append(r.url))
            page.goto(url)
            page.wait_for_selector("canvas", timeout=60_000)
            _wait(lambda: page.get_by_text("status: converged").count() > 0, 60, "the first equilibrium")
            tip0, tension0 = _readout(page)
            assert tension0 == 0.0
            # at zero tension the fingertip hangs at the rest height under gravity alone: within
            # 1 mm of the rest position (105 mm up, the fingers 45 mm off the middle)
            assert abs(abs(tip0[0]) - 45.0) < 1.0 and abs(tip0[1] - 105.0) < 1.0, tip0
            time.sleep(2.0)  # let the renderer settle (software WebGL)
            before = tmp_path / "before.png"
            page.screenshot(path=str(before))

            # move the tension slider: click its track at 40 % (12 N on its 0..30 N range)
            slider = _control(page, "tension (N)")
            box = slider.bounding_box()
            page.mouse.click(box["x"] + 0.4 * box["width"], box["y"] + box["height"] / 2)
            tip1, tension1 = _wait(lambda: (lambda r: r if r[1] > 1.0 else None)(_readout(page)), 60,
                                   "the fingertip readout to follow the tension")
            assert page.get_by_text("status: converged").count() > 0
            # the click lands within a few % of the track (thumb width): 12 N +- 3 N; the
            # fingertip closes by millimetres there (about 45 mm at 12 N in the design's sweep)
            assert 9.0 < tension1 < 15.0, tension1
            assert np.linalg.norm(tip1 - tip0) > 5.0, (tip0, tip1)
            # the travel slider follows the solved state: the readout's motor travel (3 decimals,
            # the slider's 0.001 mm step), and that update asked for no solve of its own (the
            # tension stays the clicked one and the readout's travel does not move)
            def followed():
                travel = _motor_travel(page)
                return travel if abs(_slider_value(page, "travel (mm)") - travel) <= 1.5e-3 else None

            travel = _wait(followed, 10, "the travel slider to follow the readout")
            assert travel > 5.0, travel  # millimetres of travel at 12 N
            time.sleep(1.0)
            assert _readout(page)[1] == tension1 and _motor_travel(page) == travel
            time.sleep(2.0)
            after = tmp_path / "after.png"
            page.screenshot(path=str(after))
            a, b = _image(before), _image(after)
            changed = np.mean(np.any(np.abs(a - b) > 30, axis=-1))
            # the fingers curl: a visible share of the 1200 x 800 pixels changes (> 0.5 %)
            assert changed > 0.005, changed

            # a design closes with contact by default (the readout says so); unchecked, the
            # fingers are solved alone, the page says they may pass through each other, and
            # the fingertips move on (they no longer press on each other)
            assert "with contact" in _page_text(page) and "contact off" not in _page_text(page)
            target = page.locator("label", has_text=re.compile(r"^\s*contact\s*$")).first.get_attribute("for")
            page.locator(f'[id="{target}"]').click()
            _wait(lambda: "contact off" in _page_text(page), 60, "the contact-off notice")
            def moved_on():
                r = _readout(page)
                return r if np.linalg.norm(r[0] - tip1) > 1.0 else None

            tip1b, tension1b = _wait(moved_on, 30, "the fingertips to move on without contact")
            assert tension1b == tension1
            tip1 = tip1b

            # a bad modulus typed in the page is refused with the command line's message
            page.locator("text=Joints").first.click()
            field = _control(page, "left joint 1 E (MPa)")
            field.fill("-3")
            field.press("Enter")
            _wait(lambda: page.get_by_text("refused").count() > 0, 30, "the refusal")
            text = page.locator("p", has_text="refused").first.inner_text()
            assert "fingers[0].modules[1].joint.youngs_modulus: must be positive" in text, text
            tip2, _ = _readout(page)
            assert np.allclose(tip2, tip1), (tip1, tip2)  # the last good shape stays
            page.screenshot(path=str(tmp_path / "refused.png"))
        finally:
            context.close()
    assert not outside, f"the page fetched from elsewhere than the server: {outside[:5]}"
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=20) == 0  # Ctrl-C ends the server cleanly
