"""A small driver of headless Chromium over the DevTools protocol, for the report tests.

Chromium is started with ``--remote-debugging-pipe``: the protocol runs over two pipes (file
descriptors 3 and 4 of the child, NUL-separated JSON), so no port, no websocket library and
no network is involved. The page is loaded from a ``file://`` URL with every network domain
event recorded; the browser has no proxy route and no host resolution, so a request could not
succeed even if the page made one (and the tests fail if it tries).
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["CHROMIUM", "chromium_available", "PageReport", "load_page"]

CHROMIUM = "/usr/bin/chromium"
TIMEOUT = 60.0   # seconds for one protocol reply (a cold Chromium start takes a few)

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--disable-extensions", "--disable-default-apps", "--mute-audio",
          "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9",
          "--proxy-bypass-list=<-loopback>", "--remote-debugging-pipe",
          "--enable-logging=stderr", "--v=0"]


def chromium_available() -> bool:
    return os.path.exists(CHROMIUM) or shutil.which("chromium") is not None


@dataclass
class PageReport:
    """What happened while the page loaded, and what it contains."""

    console: list[dict] = field(default_factory=list)      # Runtime.consoleAPICalled
    exceptions: list[dict] = field(default_factory=list)   # Runtime.exceptionThrown
    log_entries: list[dict] = field(default_factory=list)  # Log.entryAdded
    requests: list[str] = field(default_factory=list)      # URLs of Network.requestWillBeSent
    failed_requests: list[dict] = field(default_factory=list)
    dom: dict = field(default_factory=dict)                # result of the probe script
    screenshots: list[bytes] = field(default_factory=list)  # PNG, top to bottom
    stderr: str = ""
    seconds: float = 0.0

    @property
    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and error log entries, as text."""
        out = [f"console.{m.get('type')}: " + " ".join(str(a.get("value", a.get("description")))
                                                      for a in m.get("args", []))
               for m in self.console if m.get("type") in ("error", "assert")]
        out += [f"exception: {e.get('exceptionDetails', {}).get('text')}"
                for e in self.exceptions]
        out += [f"log {e['entry'].get('source')}: {e['entry'].get('text')}"
                for e in self.log_entries if e["entry"].get("level") == "error"]
        return out


class _Pipe:
    def __init__(self, proc: subprocess.Popen, to_child: int, from_child: int):
        self.proc, self.w, self.r = proc, to_child, from_child
        self.buf = b""
        self.next_id = 0
        self.events: list[dict] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None
             ) -> dict:
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        want = self.next_id
        while True:
            m = self._read(TIMEOUT)
            if m.get("id") == want:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def _read(self, timeout: float) -> dict:
        end = time.monotonic() + timeout
        while b"\0" not in self.buf:
            left = end - time.monotonic()
            ready, _, _ = select.select([self.r], [], [], max(0.0, left))
            if not ready:
                raise TimeoutError("no reply from Chromium")
            chunk = os.read(self.r, 1 << 20)
            if not chunk:
                raise EOFError("Chromium closed the protocol pipe")
            self.buf += chunk
        raw, self.buf = self.buf.split(b"\0", 1)
        return json.loads(raw)

    def drain(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                self.events.append(self._read(max(0.01, end - time.monotonic())))
            except TimeoutError:
                return

    def wait_event(self, method: str, timeout: float = TIMEOUT) -> dict:
        for e in self.events:
            if e.get("method") == method:
                return e
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = self._read(max(0.01, end - time.monotonic()))
            self.events.append(m)
            if m.get("method") == method:
                return m
        raise TimeoutError(f"no {method} event")


def _child_fds(read_end: int, write_end: int):
    def setup():  # runs in the child before exec: the protocol wants fds 3 (in) and 4 (out)
        a = fcntl.fcntl(read_end, fcntl.F_DUPFD, 100)
        b = fcntl.fcntl(write_end, fcntl.F_DUPFD, 100)
        os.dup2(a, 3)
        os.dup2(b, 4)
    return setup


_PROBE = """(() => {
  const imgs = Array.from(document.images).map(i => ({src: i.src.slice(0, 40),
      complete: i.complete, w: i.naturalWidth, h: i.naturalHeight,
      rw: i.getBoundingClientRect().width, rh: i.getBoundingClientRect().height}));
  const svgs = Array.from(document.querySelectorAll('svg')).map(s => ({
      rw: s.getBoundingClientRect().width, rh: s.getBoundingClientRect().height}));
  const refs = [];
  for (const el of document.querySelectorAll('[src],[href],[srcset],[action],[data],[poster]')) {
    for (const a of ['src', 'href', 'srcset', 'action', 'data', 'poster']) {
      const v = el.getAttribute(a);
      if (v !== null) refs.push({tag: el.tagName, attr: a, value: v.slice(0, 200)});
    }
  }
  const css = [];
  for (const sheet of document.styleSheets) {
    try {
      for (const r of sheet.cssRules) {
        if (/url\\(/.test(r.cssText)) css.push(r.cssText.slice(0, 80));
      }
    } catch (e) { css.push('unreadable sheet'); }
  }
  const box = el => el ? {top: el.getBoundingClientRect().top,
                          bottom: el.getBoundingClientRect().bottom, text: el.innerText} : null;
  const answer = Array.from(document.querySelectorAll('#answer-table tbody tr')).map(tr => ({
      top: tr.getBoundingClientRect().top, bottom: tr.getBoundingClientRect().bottom,
      cells: Array.from(tr.cells).map(td => td.innerText)}));
  const side = document.querySelector('nav.side');
  const sideStyle = side ? getComputedStyle(side).position : null;
  return {title: document.title, text: document.body.innerText, imgs, svgs, refs, css,
          answer, verdict: box(document.querySelector('#verdict-text')),
          summary: box(document.querySelector('#summary')), sidePosition: sideStyle,
          viewport: window.innerHeight,
          scripts: document.scripts.length, height: document.documentElement.scrollHeight,
          width: document.documentElement.scrollWidth};
})()"""


SEGMENT = 6000   # px per screenshot (one capture must stay below the GPU texture limit)


def load_page(path: Path, *, width: int = 1280, max_height: int = 60000,
              settle: float = 1.0) -> PageReport:
    """Open ``path`` in headless Chromium and report what the page did and holds."""
    report = PageReport()
    t0 = time.monotonic()
    profile = tempfile.mkdtemp(prefix="rnpid-chromium-")
    to_child_r, to_child_w = os.pipe()
    from_child_r, from_child_w = os.pipe()
    stderr_path = Path(profile) / "stderr.txt"
    with open(stderr_path, "wb") as err:
        proc = subprocess.Popen(
            [CHROMIUM, *_FLAGS, f"--user-data-dir={profile}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
            preexec_fn=_child_fds(to_child_r, from_child_w), pass_fds=(3, 4))
    os.close(to_child_r)
    os.close(from_child_w)
    pipe = _Pipe(proc, to_child_w, from_child_r)
    try:
        target = pipe.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = pipe.send("Target.attachToTarget", {"targetId": target,
                                                      "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            pipe.send(f"{domain}.enable", session=session)
        pipe.send("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": 900, "deviceScaleFactor": 1, "mobile": False},
                  session=session)
        pipe.send("Page.navigate", {"url": path.resolve().as_uri()}, session=session)
        pipe.wait_event("Page.loadEventFired")
        pipe.drain(settle)
        report.dom = pipe.send("Runtime.evaluate", {"expression": _PROBE, "returnByValue": True},
                               session=session)["result"]["value"]
        height = min(int(report.dom["height"]), max_height)
        for top in range(0, height, SEGMENT):
            shot = pipe.send("Page.captureScreenshot",
                             {"format": "png", "captureBeyondViewport": True,
                              "clip": {"x": 0, "y": top, "width": width,
                                       "height": min(SEGMENT, height - top), "scale": 1}},
                             session=session)
            report.screenshots.append(base64.b64decode(shot["data"]))
        pipe.drain(0.2)
        try:
            pipe.send("Browser.close")
        except (EOFError, RuntimeError, OSError):
            pass
    finally:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        os.close(to_child_w)
        os.close(from_child_r)
    for e in pipe.events:
        m, p = e.get("method"), e.get("params", {})
        if m == "Runtime.consoleAPICalled":
            report.console.append(p)
        elif m == "Runtime.exceptionThrown":
            report.exceptions.append(p)
        elif m == "Log.entryAdded":
            report.log_entries.append(p)
        elif m == "Network.requestWillBeSent":
            report.requests.append(p["request"]["url"])
        elif m == "Network.loadingFailed":
            report.failed_requests.append(p)
    report.stderr = stderr_path.read_text(errors="replace")
    shutil.rmtree(profile, ignore_errors=True)
    report.seconds = time.monotonic() - t0
    return report
