"""Open a validation report in headless Chromium and check it as a reader's browser sees it.

Drives the system Chromium (``/usr/bin/chromium``, installed by scripts/setup.sh) through the
Chrome DevTools Protocol over ``--remote-debugging-pipe`` (commands on fd 3, replies and events
on fd 4, NUL-separated JSON): no network port, no browser download, no extra package. It loads
``index.html`` at a 1280x800 viewport and records

* every ``<img>``: its natural size once decoded (0 x 0: it did not decode);
* every ``<video>``: its duration in Chromium's own decoder after ``loadedmetadata``, and
  whether ``play()`` advanced ``currentTime`` (so the codec really decodes, not just parses);
* every request that failed (a missing file: ``net::ERR_FILE_NOT_FOUND``) or answered >= 400;

and saves a screenshot of the first screen and one of each walker card (``.card``).
"""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
VIEWPORT = (1280, 800)  # the first screen of the issue (px)

# Runs in the page: waits for every image and video, plays each video for a moment.
_PROBE_JS = """
(async () => {
  const wait = (ms) => new Promise(r => setTimeout(r, ms));
  const images = [];
  for (const img of document.images) {
    try { await img.decode(); } catch (e) {}
    images.push({src: img.getAttribute('src').slice(0, 200), width: img.naturalWidth,
                 height: img.naturalHeight});
  }
  const videos = [];
  for (const v of document.querySelectorAll('video')) {
    const src = v.currentSrc || (v.querySelector('source') || {}).src || '';
    if (v.readyState < 1 && !v.error) {
      v.preload = 'auto';
      v.load();
      await Promise.race([
        new Promise(r => v.addEventListener('loadedmetadata', r, {once: true})),
        new Promise(r => v.addEventListener('error', r, {once: true})),
        new Promise(r => (v.querySelector('source') || v)
                          .addEventListener('error', r, {once: true})),
        wait(15000)]);
    }
    let played = 0, playError = null;
    if (!v.error && v.readyState >= 1) {
      v.muted = true;
      try {
        await v.play();
        await wait(400);
        played = v.currentTime;
      } catch (e) { playError = String(e); }
      v.pause();
      v.currentTime = 0;
    }
    videos.push({src: src.split('/').slice(-2).join('/'), duration: v.duration,
                 width: v.videoWidth, height: v.videoHeight, played: played,
                 error: v.error ? v.error.code : null, play_error: playError});
  }
  window.scrollTo(0, 0);
  await wait(200);
  const cards = [...document.querySelectorAll('.card')].map(c => {
    const b = c.getBoundingClientRect();
    const inside = (sel) => [...c.querySelectorAll(sel)].every(e => {
      const r = e.getBoundingClientRect();
      return r.height > 0 && r.bottom <= window.innerHeight && r.right <= window.innerWidth;
    });
    return {id: c.id, x: b.left + window.scrollX, y: b.top + window.scrollY,
            width: b.width, height: b.height,
            verdict_on_first_screen: inside('p.v'), figure_on_first_screen: inside('img'),
            video_on_first_screen: inside('video'),
            has_figure: !!c.querySelector('img'), has_video: !!c.querySelector('video')};
  });
  const first_table = document.querySelector('table');
  return {images, videos, cards,
          first_table_top: first_table ? first_table.getBoundingClientRect().top : null,
          viewport: [window.innerWidth, window.innerHeight]};
})()
"""


class BrowserError(RuntimeError):
    """Chromium could not be started or did not answer."""


@dataclass
class PageCheck:
    """What Chromium saw of one page (see the module docstring)."""

    url: str
    images: list[dict[str, Any]] = field(default_factory=list)
    videos: list[dict[str, Any]] = field(default_factory=list)
    cards: list[dict[str, Any]] = field(default_factory=list)
    failed_requests: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    first_table_top: float | None = None
    screenshots: list[Path] = field(default_factory=list)

    @property
    def broken_images(self) -> list[str]:
        return [i["src"] for i in self.images if not (i["width"] > 0 and i["height"] > 0)]

    @property
    def unplayable_videos(self) -> list[str]:
        return [
            v["src"]
            for v in self.videos
            if v["error"] is not None or not (v["duration"] or 0) > 0 or not v["played"] > 0
        ]

    def problems(self) -> list[str]:
        """One line per failure of the report's browser contract (empty: the page is fine)."""
        out = [f"image did not decode: {s}" for s in self.broken_images]
        out += [f"video does not play in Chromium: {s}" for s in self.unplayable_videos]
        out += [f"request failed: {u}" for u in self.failed_requests]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "url": self.url,
            "images": self.images,
            "videos": self.videos,
            "cards": self.cards,
            "failed_requests": self.failed_requests,
            "console_errors": self.console_errors,
            "first_table_top": self.first_table_top,
            "screenshots": [str(p) for p in self.screenshots],
            "problems": self.problems(),
        }


class Chromium:
    """A headless Chromium driven over the DevTools pipe; use as a context manager."""

    def __init__(self, executable: str = CHROMIUM, timeout_s: float = 60.0) -> None:
        if not Path(executable).exists():
            raise BrowserError(f"no Chromium at {executable} (scripts/setup.sh installs it)")
        self.timeout_s = timeout_s
        self._profile = tempfile.TemporaryDirectory(prefix="ballwalk-chromium-")
        cmd_r, self._cmd_w = os.pipe()  # we write commands, Chromium reads fd 3
        self._evt_r, evt_w = os.pipe()  # Chromium writes fd 4, we read

        def child_fds() -> None:  # fd 3 and 4 in the child, inheritable
            a, b = os.dup(cmd_r), os.dup(evt_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self._proc = subprocess.Popen(
            [
                executable,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--remote-debugging-pipe",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--mute-audio",
                "--hide-scrollbars",
                "--autoplay-policy=no-user-gesture-required",
                f"--user-data-dir={self._profile.name}",
                "about:blank",
            ],
            preexec_fn=child_fds,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(cmd_r)
        os.close(evt_w)
        self._buf = b""
        self._next_id = 0
        self.events: list[dict[str, Any]] = []

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                self.send("Browser.close", timeout_s=5.0)
            except BrowserError:
                pass
            try:
                self._proc.wait(5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(5)
        for fd in (self._cmd_w, self._evt_r):
            try:
                os.close(fd)
            except OSError:
                pass
        self._profile.cleanup()

    def _read_message(self, deadline: float) -> dict[str, Any]:
        while b"\0" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not select.select([self._evt_r], [], [], left)[0]:
                raise BrowserError("Chromium did not answer in time")
            chunk = os.read(self._evt_r, 1 << 20)
            if not chunk:
                raise BrowserError("Chromium closed the DevTools pipe")
            self._buf += chunk
        raw, self._buf = self._buf.split(b"\0", 1)
        return json.loads(raw)

    def send(
        self,
        method: str,
        params: dict[str, Any] | None = None,
        session: str | None = None,
        timeout_s: float | None = None,
    ) -> dict[str, Any]:
        """Send one command and return its result (events that arrive meanwhile are kept)."""
        self._next_id += 1
        msg: dict[str, Any] = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        try:
            os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        except OSError as exc:
            raise BrowserError(f"Chromium is not running: {exc}") from None
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise BrowserError(f"{method}: {reply['error'].get('message')}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append(reply)

    def wait_event(self, method: str, timeout_s: float | None = None) -> dict[str, Any]:
        """The first event ``method`` (already received or arriving within the timeout)."""
        deadline = time.monotonic() + (timeout_s or self.timeout_s)
        for e in self.events:
            if e.get("method") == method:
                return e
        while True:
            msg = self._read_message(deadline)
            if "method" in msg:
                self.events.append(msg)
                if msg["method"] == method:
                    return msg

    def check_page(
        self, page: Path, shots_dir: Path | None = None, viewport: tuple[int, int] = VIEWPORT
    ) -> PageCheck:
        """Load ``page`` (a file) and record what it shows; screenshots into ``shots_dir``."""
        url = Path(page).resolve().as_uri()
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})[
            "sessionId"
        ]
        for domain in ("Page", "Network", "Runtime", "Log"):
            self.send(f"{domain}.enable", session=session)
        width, height = viewport
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
            session,
        )
        self.events.clear()
        self.send("Page.navigate", {"url": url}, session)
        self.wait_event("Page.loadEventFired")
        probe = self.send(
            "Runtime.evaluate",
            {"expression": _PROBE_JS, "awaitPromise": True, "returnByValue": True},
            session,
            timeout_s=max(self.timeout_s, 120.0),
        )
        if "exceptionDetails" in probe:
            raise BrowserError(f"page probe failed: {probe['exceptionDetails'].get('text')}")
        seen = probe["result"]["value"]
        check = PageCheck(
            url,
            images=seen["images"],
            videos=seen["videos"],
            cards=seen["cards"],
            first_table_top=seen["first_table_top"],
        )
        check.failed_requests, check.console_errors = _failures(self.events)
        if shots_dir is not None:
            shots_dir = Path(shots_dir)
            shots_dir.mkdir(parents=True, exist_ok=True)
            check.screenshots.append(
                _screenshot(self, session, shots_dir / "first_screen.png", None)
            )
            for card in seen["cards"]:
                clip = {k: card[k] for k in ("x", "y", "width", "height")} | {"scale": 1}
                name = f"{card['id'] or 'card'}.png"
                check.screenshots.append(_screenshot(self, session, shots_dir / name, clip))
        self.send("Target.closeTarget", {"targetId": target})
        return check


def _failures(events: list[dict[str, Any]]) -> tuple[list[str], list[str]]:
    """(failed requests, console errors) among the DevTools events of a page load."""
    urls: dict[str, str] = {}
    failed, console = [], []
    for e in events:
        p = e.get("params", {})
        if e["method"] == "Network.requestWillBeSent":
            urls[p["requestId"]] = p["request"]["url"]
        elif e["method"] == "Network.loadingFailed" and not p.get("canceled"):
            failed.append(f"{urls.get(p['requestId'], '?')} ({p.get('errorText')})")
        elif e["method"] == "Network.responseReceived" and p["response"].get("status", 0) >= 400:
            failed.append(f"{p['response']['url']} (HTTP {p['response']['status']})")
        elif e["method"] == "Log.entryAdded" and p["entry"].get("level") == "error":
            console.append(p["entry"].get("text", ""))
    return list(dict.fromkeys(failed)), console  # a retried load fails once


def _screenshot(browser: Chromium, session: str, path: Path, clip: dict[str, float] | None) -> Path:
    import base64

    params: dict[str, Any] = {"format": "png"}
    if clip is not None:
        params |= {"clip": clip, "captureBeyondViewport": True}
    shot = browser.send("Page.captureScreenshot", params, session)
    path.write_bytes(base64.b64decode(shot["data"]))
    return path


def check_report(
    report_dir: Path, shots_dir: Path | None = None, executable: str = CHROMIUM
) -> PageCheck:
    """Open ``report_dir/index.html`` in a fresh headless Chromium and check it."""
    index = Path(report_dir) / "index.html"
    if not index.is_file():
        raise BrowserError(f"no report at {index}")
    with Chromium(executable) as browser:
        return browser.check_page(index, shots_dir)
