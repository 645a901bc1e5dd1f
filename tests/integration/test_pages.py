"""Playback pages: an index of the runs, one shared viewer script, and controls a user
drives in the browser (headless Chromium, through the DevTools protocol)."""

from __future__ import annotations

import asyncio
import itertools
import json
import re
import subprocess
import time
import urllib.request

import pytest

from pathtrack import runs
from pathtrack._cli_play import export_runs_html
from pathtrack.viewer.page import VIEWER_SCRIPT
from tests._experiments import planned
from tests.integration.test_play import CHROMIUM, CHROMIUM_FLAGS, _http_server


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """The paper's friction case, both controllers, as a folder of pages."""
    experiment, dynamics, plan = planned("paper", 300)
    specs = [s for s in runs.paper_runs(cases=("friction",)) if s.gains.kp == 1e4]
    results = [runs.run(spec, dynamics, plan) for spec in specs]
    folder = tmp_path_factory.mktemp("pages")
    written = export_runs_html(results, dynamics, plan, folder, loop=False)
    return folder, written, results


def test_a_folder_of_pages_has_an_index_and_one_viewer_script(pages):
    folder, written, results = pages
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted([VIEWER_SCRIPT, "index.html", "friction_conventional_kp10000.html",
                            "friction_proposed_kp10000.html"])
    script = (folder / VIEWER_SCRIPT).read_text()
    assert len(script) > 500_000 and "MeshCat" in script
    for page in folder.glob("friction_*.html"):
        text = page.read_text()
        assert f'<script src="{VIEWER_SCRIPT}"></script>' in text and script not in text
        assert page.stat().st_size < 0.7e6  # the script was 0.85 MB of every page
    index = (folder / "index.html").read_text()
    for result in results:
        row = re.search(rf'<a href="friction_{result.spec.controller.value}_kp10000.html">'
                        rf'friction</a></td><td>{result.spec.controller.value}</td>'
                        rf'<td>Kp 10000, Kv 200</td><td[^>]*>([\d.]+)</td>', index)
        assert row, index
        assert float(row[1]) == pytest.approx(result.summary.max_path_error_mm, abs=1e-3)


class _DevTools:
    """The DevTools protocol of one headless Chromium page, over its websocket."""

    def __init__(self, url: str) -> None:
        self.url, self.ids = url, itertools.count(1)

    async def __aenter__(self) -> _DevTools:
        from tornado.websocket import websocket_connect

        self.socket = await websocket_connect(self.url, max_message_size=64 << 20)
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.socket.close()

    async def call(self, method: str, **params: object) -> dict:
        ident = next(self.ids)
        await self.socket.write_message(json.dumps({"id": ident, "method": method,
                                                    "params": params}))
        while True:
            message = json.loads(await asyncio.wait_for(self.socket.read_message(), 30))
            if message.get("id") == ident:
                assert "error" not in message, message
                return message["result"]

    async def evaluate(self, expression: str) -> object:
        result = await self.call("Runtime.evaluate", expression=expression,
                                 awaitPromise=True, returnByValue=True)
        assert "exceptionDetails" not in result, result
        return result["result"].get("value")

    async def until(self, expression: str, timeout: float = 30.0) -> object:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with_value = await self.evaluate(f"(() => {{ try {{ return !!({expression}); }} "
                                             "catch (e) { return null; } })()")
            if with_value:
                return with_value
            await asyncio.sleep(0.1)
        pytest.fail(f"{expression!r} did not hold within {timeout} s")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_a_user_opens_a_run_from_the_index_and_scrubs_it(pages, tmp_path):
    folder, _, results = pages
    proposed = next(r for r in results if r.spec.controller.value == "proposed")
    flags = [f for f in CHROMIUM_FLAGS if not f.startswith("--virtual-time-budget")]
    with _http_server(folder) as base:
        browser = subprocess.Popen(
            [CHROMIUM, *flags, f"--user-data-dir={tmp_path / 'profile'}",
             "--remote-debugging-port=0", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            start_new_session=True)
        try:
            for line in browser.stderr:  # "DevTools listening on ws://127.0.0.1:P/..."
                match = re.search(r"ws://127\.0\.0\.1:(\d+)/", line)
                if match:
                    break
            else:
                pytest.fail("chromium printed no DevTools address")
            with urllib.request.urlopen(f"http://127.0.0.1:{match[1]}/json/list",
                                        timeout=10) as response:
                target = next(t for t in json.load(response) if t["type"] == "page")
            readout, value = asyncio.run(_scrub(target["webSocketDebuggerUrl"],
                                                f"{base}/index.html"))
        finally:
            browser.kill()
            browser.wait()
    # The readout shows the rollout at the slider's time: t, lambda and the path error.
    match = re.fullmatch(r"t = (\d\.\d{3}) s\s+\u03bb = (\d\.\d{3})\s+path error "
                         r"(\d+\.\d{2}) mm", readout)
    assert match, readout
    t, lam = float(match[1]), float(match[2])
    assert value == pytest.approx(0.3)
    assert t == pytest.approx(0.3, abs=0.02)  # speed 1: page time is rollout time
    k = int(abs(proposed.rollout.t - t).argmin())
    assert lam == pytest.approx(proposed.rollout.progress[k], abs=0.02)


async def _scrub(url: str, index: str) -> tuple[str, float]:
    async with _DevTools(url) as page:
        await page.call("Page.enable")
        await page.call("Page.navigate", url=index)
        await page.until("document.querySelectorAll('a').length === 2")
        # click the proposed run's row
        await page.evaluate("[...document.querySelectorAll('a')].find(a => "
                            "a.href.includes('proposed')).click()")
        await page.until("window.viewer && window.viewer.animator.actions.length > 0 "
                         "&& document.getElementById('pt-time')")
        await page.evaluate("(() => { const s = document.getElementById('pt-time'); "
                            "s.value = '0.3'; s.dispatchEvent(new Event('input')); })()")
        await asyncio.sleep(0.3)  # a few animation frames
        readout = await page.evaluate("document.getElementById('pt-readout').textContent")
        value = await page.evaluate("parseFloat(document.getElementById('pt-time').value)")
        playing = await page.evaluate("window.viewer.animator.playing")
        assert playing is False  # scrubbing pauses
        return str(readout), float(value)
