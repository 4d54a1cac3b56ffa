"""`softrigid view` in a real browser: headless Chromium (Debian's ``chromium``) driven by
Playwright, WebGL rendered in software (SwiftShader).

The test starts the command on the loopback address, opens the page, waits for the scene
and the readout, moves the tension slider, and checks that the fingertip readout and the
rendered image change, that nothing was fetched from anywhere but the server, that a bad
modulus typed in the page is refused with the command line's field-named message, and
that Ctrl-C ends the server cleanly. Screenshots go to the test's output folder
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


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def server():
    """`softrigid view paper_power` on 127.0.0.1; yields (process, url); Ctrl-C at the end."""
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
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
            time.sleep(2.0)
            after = tmp_path / "after.png"
            page.screenshot(path=str(after))
            a, b = _image(before), _image(after)
            changed = np.mean(np.any(np.abs(a - b) > 30, axis=-1))
            # the fingers curl: a visible share of the 1200 x 800 pixels changes (> 0.5 %)
            assert changed > 0.005, changed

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
