"""`rfpt app` in a real browser: Debian's headless Chromium driven by Playwright.

The test starts the command in a subprocess on a free loopback port, loads the page, drags the Λ
slider, checks that the plotted tracking error changes (in the Bokeh document's data and in the
page's max-error text, which must equal an in-process run with the slider's new value), clicks
"save scenario" and loads the downloaded TOML.  ``RFPT_UPDATE_SCREENSHOT=1`` also writes the
screenshot to docs/img/app.png.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = "/usr/bin/chromium"
ROOT = Path(__file__).resolve().parents[1]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync"]

pytestmark = pytest.mark.skipif(not Path(CHROMIUM).exists(),
                                reason=f"{CHROMIUM} is absent (Debian package chromium)")

# the plotted tracking error, read from the Bokeh document in the page
JS_ERROR = """() => {
  for (const doc of Bokeh.documents) {
    for (const m of doc._all_models.values()) {
      if (m.data != null && typeof m.data === "object" && m.data.error != null) {
        return Array.from(m.data.error, (x) => (x === null ? NaN : x));
      }
    }
  }
  return null;
}"""

# times from the slider's release (mouseup) to the new plot data in the browser's Bokeh
# document and to the first animation frame after it (the repaint) [ms]
JS_ARM = """() => {
  window.__rfpt = {t0: null, data: null, paint: null};
  document.addEventListener("mouseup", () => { window.__rfpt.t0 = performance.now(); },
                            {capture: true, once: true});
  for (const doc of Bokeh.documents) {
    for (const m of doc._all_models.values()) {
      if (m.data != null && typeof m.data === "object" && m.data.error != null) {
        m.connect(m.properties.data.change, () => {
          const r = window.__rfpt;
          if (r.t0 === null || r.data !== null) { return; }
          r.data = performance.now() - r.t0;
          requestAnimationFrame(() => { r.paint = performance.now() - r.t0; });
        });
      }
    }
  }
}"""
JS_TIMES = "() => (window.__rfpt.paint === null ? false : window.__rfpt)"

JS_TEXT_CHANGED = """(e0) => {
  const find = (root) => {
    const el = root.querySelector(".rfpt-max-error");
    if (el) { return el; }
    for (const host of root.querySelectorAll("*")) {
      if (host.shadowRoot) { const found = find(host.shadowRoot); if (found) { return found; } }
    }
    return null;
  };
  const el = find(document);
  return el !== null && parseFloat(el.textContent) !== e0;
}"""

# the value of the Λ slider as the browser holds it
JS_LAMBDA = """() => {
  for (const doc of Bokeh.documents) {
    for (const m of doc._all_models.values()) {
      if (m.type === "Slider" && String(m.title).startsWith("Λ")) { return m.value; }
    }
  }
  return null;
}"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def app_server(tmp_path):
    port = _free_port()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep
               + os.environ.get("PYTHONPATH", ""))
    log = tmp_path / "app.log"
    with open(log, "w") as out:  # a file, not a pipe: the server's output never blocks it
        proc = subprocess.Popen([sys.executable, "-m", "rfpt.cli", "app", "--port", str(port),
                                 "--no-browser"], env=env, stdout=out,
                                stderr=subprocess.STDOUT, text=True)
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 300  # a cold numba cache compiles the loop first
        while (url not in log.read_text() and proc.poll() is None
               and time.monotonic() < deadline):
            time.sleep(0.2)
        assert url in log.read_text(), f"rfpt app did not start:\n{log.read_text()[-2000:]}"
        yield url
    finally:
        proc.terminate()  # (SIGINT may be ignored when the tests run in the background)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _max_error(page) -> float:
    return float(page.locator(".rfpt-max-error").inner_text())


def test_app_in_headless_chromium(app_server, tmp_path):
    from playwright.sync_api import sync_playwright

    import rfpt
    from rfpt.app import TuningSession

    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=CHROMIUM, args=ARGS, headless=True,
            accept_downloads=True, viewport={"width": 1400, "height": 900})
        try:
            page = ctx.new_page()
            page.goto(app_server)
            page.locator(".rfpt-max-error").wait_for(timeout=30000)
            e0 = _max_error(page)
            plotted0 = page.evaluate(JS_ERROR)
            assert plotted0 is not None and len(plotted0) > 100

            # drag the Λ slider's handle to the right and release
            handle = page.locator(".rfpt-slider-lambda .noUi-handle")
            box = handle.bounding_box()
            x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
            page.mouse.move(x, y)
            page.mouse.down()
            page.mouse.move(x + 60, y, steps=6)
            page.evaluate(JS_ARM)
            page.mouse.up()
            seen = page.wait_for_function(JS_TIMES, timeout=20000).json_value()
            page.wait_for_function(JS_TEXT_CHANGED, arg=e0, timeout=20000)
            e1 = _max_error(page)
            assert e1 != e0, "the max error did not change after moving the slider"
            plotted1 = page.evaluate(JS_ERROR)
            assert len(plotted1) == len(plotted0) and plotted1 != plotted0

            # the page shows what the simulation with the slider's new value gives
            value = page.evaluate(JS_LAMBDA)
            assert value > 16.0  # moved right from the scenario's 16 1/s
            server_ms = float(page.locator(".rfpt-redraw-ms").inner_text())
            print(f"\nredraw: {server_ms:.1f} ms on the server; from the slider's release to "
                  f"the new data in the browser {seen['data']:.0f} ms, to its repaint "
                  f"{seen['paint']:.0f} ms")

            with page.expect_download() as dl_info:
                page.get_by_text("save scenario").click()
            saved = tmp_path / "saved.toml"
            dl_info.value.save_as(saved)
            sc = rfpt.load_scenario(saved)
            lam = sc.controller.lambda_
            assert lam == pytest.approx(value)
            session = TuningSession(rfpt.load_scenario("vdp_double_compartment_noisy"))
            expected = session.run(session.with_settings(session.defaults, lambda_=lam))
            assert float(f"{expected.metrics['max_error']:.6g}") == e1
            assert float(f"{sc.simulate().metrics().max_error:.6g}") == e1
            np.testing.assert_allclose(plotted1, expected.error, rtol=1e-12, atol=1e-15)

            shot = tmp_path / "app.png"
            page.screenshot(path=str(shot))
            assert shot.stat().st_size > 10000
            if os.environ.get("RFPT_UPDATE_SCREENSHOT"):
                shutil.copy(shot, ROOT / "docs" / "img" / "app.png")
        finally:
            ctx.close()
