"""Open the QC pages in headless Chromium and check what a reviewer would see.

Chromium is driven through the Chrome DevTools protocol over ``--remote-debugging-pipe``
(NUL-separated JSON on file descriptors 3 and 4), so no driver or Python dependency is needed.
Asserts: every image decoded (``complete`` and ``naturalWidth > 0``), no console error or
uncaught exception, the summary table has the expected rows, sorting by a column works.
Screenshots go to the test's temporary directory, or to ``$CORTICONF_SCREENSHOTS`` when set
(``CORTICONF_QC_SIZE`` sets the render size; the committed screenshots used 300).
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import threading
import time
from base64 import b64decode
from pathlib import Path

import pytest

from corticonf.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
BASH = shutil.which("bash") or "/bin/bash"
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
    "--remote-debugging-pipe",
]

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (CI installs it)"),
]


class DevTools:
    """Minimal CDP client over the debugging pipe: commands, events, one page session."""

    def __init__(self, user_data_dir: Path) -> None:
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()
        # the protocol wants the pipes on fds 3 (commands in) and 4 (replies out); bash, unlike
        # dash, redirects from file descriptors above 9
        cmd = [CHROMIUM, *FLAGS, f"--user-data-dir={user_data_dir}", "about:blank"]
        # chromium logs a lot (dbus); a file never fills up and blocks it like a pipe would
        self.log = open(Path(user_data_dir).parent / f"{Path(user_data_dir).name}.log", "wb")
        self.proc = subprocess.Popen(
            [BASH, "-c", f'exec "$@" 3<&{to_child_r} 4>&{from_child_w}', "bash", *cmd],
            pass_fds=(to_child_r, from_child_w),
            stdout=subprocess.DEVNULL,
            stderr=self.log,
        )
        os.close(to_child_r)
        os.close(from_child_w)
        self._id = 0
        self._replies: dict[int, dict] = {}
        self.events: queue.Queue = queue.Queue()
        self._lock = threading.Condition()
        threading.Thread(target=self._reader, daemon=True).start()
        self.session = None

    def _reader(self) -> None:
        buf = b""
        while True:
            chunk = os.read(self._r, 1 << 16)
            if not chunk:
                break
            buf += chunk
            *msgs, buf = buf.split(b"\0")
            for m in msgs:
                msg = json.loads(m)
                if "id" in msg:
                    with self._lock:
                        self._replies[msg["id"]] = msg
                        self._lock.notify_all()
                else:
                    self.events.put(msg)

    def send(self, method: str, params: dict | None = None, session: bool = True, timeout=60):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session and self.session:
            msg["sessionId"] = self.session
        try:
            os.write(self._w, json.dumps(msg).encode() + b"\0")
        except BrokenPipeError as exc:
            tail = Path(self.log.name).read_bytes()[-2000:].decode(errors="replace")
            raise RuntimeError(f"chromium exited ({self.proc.poll()}): {tail}") from exc
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._id not in self._replies:
                left = deadline - time.monotonic()
                if left <= 0 or self.proc.poll() is not None:
                    raise TimeoutError(f"no reply to {method}; chromium log: {self.log.name}")
                self._lock.wait(left)
            reply = self._replies.pop(self._id)
        if "error" in reply:
            raise RuntimeError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def open_page(self) -> None:
        target = self.send("Target.createTarget", {"url": "about:blank"}, session=False)
        self.session = self.send(
            "Target.attachToTarget",
            {"targetId": target["targetId"], "flatten": True},
            session=False,
        )["sessionId"]
        for m in ("Runtime.enable", "Log.enable", "Page.enable"):
            self.send(m)
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": 1280, "height": 900, "deviceScaleFactor": 1, "mobile": False},
        )

    def drain(self) -> list[dict]:
        out = []
        while True:
            try:
                out.append(self.events.get_nowait())
            except queue.Empty:
                return out

    def navigate(self, url: str, timeout: float = 60) -> list[dict]:
        """Load ``url``; return the events seen until the load event (console, log, ...)."""
        self.drain()
        self.send("Page.navigate", {"url": url})
        seen = []
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                ev = self.events.get(timeout=1)
            except queue.Empty:
                continue
            seen.append(ev)
            if ev.get("method") == "Page.loadEventFired":
                time.sleep(0.3)  # let late console messages arrive
                return seen + self.drain()
        raise TimeoutError(f"{url} did not load")

    def evaluate(self, expression: str):
        r = self.send(
            "Runtime.evaluate",
            {"expression": expression, "returnByValue": True, "awaitPromise": True},
        )
        if "exceptionDetails" in r:
            raise RuntimeError(f"page script failed: {r['exceptionDetails']}")
        return r["result"].get("value")

    def screenshot(self, path: Path, max_height: int = 3200) -> None:
        metrics = self.send("Page.getLayoutMetrics")
        h = int(min(metrics["cssContentSize"]["height"], max_height))
        shot = self.send(
            "Page.captureScreenshot",
            {
                "format": "png",
                "captureBeyondViewport": True,
                "clip": {"x": 0, "y": 0, "width": 1280, "height": h, "scale": 1},
            },
        )
        path.write_bytes(b64decode(shot["data"]))

    def close(self) -> None:
        try:
            self.send("Browser.close", session=False, timeout=10)
        except (RuntimeError, TimeoutError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        self.log.close()


def _errors(events: list[dict]) -> list[str]:
    out = []
    for ev in events:
        m, p = ev.get("method"), ev.get("params", {})
        if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
            out.append(json.dumps(p.get("args")))
        elif m == "Runtime.exceptionThrown":
            out.append(json.dumps(p.get("exceptionDetails")))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            out.append(p["entry"].get("text", ""))
    return out


IMAGES_JS = """
Promise.all(Array.from(document.images).map(function(img){
  return img.complete ? null : new Promise(function(r){ img.onload = img.onerror = r; });
})).then(function(){
  return Array.from(document.images).map(function(img){
    return {alt: img.alt, ok: img.complete && img.naturalWidth > 0, w: img.naturalWidth};
  });
})
"""


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    from test_qc import make_derivatives

    root = tmp_path_factory.mktemp("browser")
    deriv = make_derivatives(root / "derivatives", "01")
    make_derivatives(deriv, "02", hemis=("L",), skip=("param", "mask"))
    fails = root / "failures"
    fails.mkdir()
    (fails / "sub-03_hemi-R.error.txt").write_text("parametrize: genus 2 surface refused\n")
    reports = root / "reports"
    size = os.environ.get("CORTICONF_QC_SIZE", "150")
    for s in ("01", "02"):
        out = reports / f"sub-{s}.html"
        assert (
            main(
                ["qc", "--derivatives", str(deriv), "--subject", s, "-o", str(out), "--size", size]
            )
            == 0
        )
    summary = reports / "summary.html"
    assert (
        main(["summary", "--derivatives", str(deriv), "-o", str(summary), "--failures", str(fails)])
        == 0
    )
    return reports


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    dt = DevTools(tmp_path_factory.mktemp("chromium-profile"))
    try:
        dt.open_page()
        yield dt
    finally:
        dt.close()


def _shot_dir(tmp_path: Path) -> Path:
    d = Path(os.environ.get("CORTICONF_SCREENSHOTS", tmp_path))
    d.mkdir(parents=True, exist_ok=True)
    return d


def test_subject_page_in_browser(pages, browser, tmp_path):
    events = browser.navigate((pages / "sub-01.html").as_uri())
    assert _errors(events) == []
    imgs = browser.evaluate(IMAGES_JS)
    assert len(imgs) == 20 and all(i["ok"] for i in imgs), [i for i in imgs if not i["ok"]]
    text = browser.evaluate("document.body.innerText")
    assert "missing: " not in text
    shot = _shot_dir(tmp_path) / "screenshot_subject.png"
    browser.screenshot(shot)
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the page of a subject with missing stages also loads cleanly
    events = browser.navigate((pages / "sub-02.html").as_uri())
    assert _errors(events) == []
    assert all(i["ok"] for i in browser.evaluate(IMAGES_JS))
    text = browser.evaluate("document.body.innerText")
    assert "missing: sub-02_hemi-L_desc-conformal_param.npz" in text


def test_summary_page_in_browser(pages, browser, tmp_path):
    events = browser.navigate((pages / "summary.html").as_uri())
    assert _errors(events) == []
    rows = browser.evaluate(
        "Array.from(document.querySelectorAll('#summary tbody tr')).map(r => r.dataset.subject)"
    )
    assert rows == ["sub-01 hemi-L", "sub-01 hemi-R", "sub-02 hemi-L"]
    failed = browser.evaluate("document.querySelector('#failed').innerText")
    assert "sub-03" in failed and "genus 2" in failed
    # links resolve to the subject pages beside the summary
    hrefs = browser.evaluate("Array.from(document.querySelectorAll('#summary a')).map(a => a.href)")
    assert all(Path(h.split("#")[0].removeprefix("file://")).is_file() for h in hrefs)
    shot = _shot_dir(tmp_path) / "screenshot_summary.png"
    browser.screenshot(shot)
    assert shot.stat().st_size > 1000
    # sorting: clicking "sulcal fraction" twice gives descending order
    col = browser.evaluate(
        "Array.from(document.querySelectorAll('#summary th')).findIndex("
        "t => t.textContent.startsWith('sulcal fraction'))"
    )
    vals = browser.evaluate(
        f"(function(){{var th=document.querySelectorAll('#summary th')[{col}];"
        "th.click();th.click();"
        f"return Array.from(document.querySelectorAll('#summary tbody tr'))"
        f".map(r => r.cells[{col}].dataset.value);}})()"
    )
    nums = [float(v) for v in vals if v]
    assert len(nums) == 2 and nums == sorted(nums, reverse=True) and vals[-1] == ""


def test_harness_detects_broken_image_and_console_error(browser, tmp_path):
    page = tmp_path / "bad.html"
    page.write_text(
        '<!DOCTYPE html><html><body><img alt="bad" src="data:image/png;base64,AAAA">'
        "<script>console.error('boom')</script></body></html>"
    )
    events = browser.navigate(page.as_uri())
    assert any("boom" in e for e in _errors(events))
    assert [i["ok"] for i in browser.evaluate(IMAGES_JS)] == [False]
