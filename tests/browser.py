"""A real headless browser for tests: opens a local HTML file in Debian's `chromium`, driven over the
Chrome DevTools Protocol on a pipe (`--remote-debugging-pipe`: the browser reads commands, JSON
terminated by NUL, on its fd 3 and writes replies and events the same way on its fd 4), and reports
what a person opening the page would see go wrong: console errors and uncaught exceptions, failed
loads, images that did not decode, videos that cannot play, and a screenshot.

No packages beyond the standard library. The browser always dies at the end, on success, on error
and on timeout (its whole process group is killed), and `open_page` has a hard overall deadline, so
it cannot hang a test.

    report = open_page(Path("report.html"))
    assert not report.problems(), report.problems()
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import queue
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CHROMIUM = "/usr/bin/chromium"
MISSING = (
    f"chromium is not installed ({CHROMIUM} not found): `make setup` installs it (Debian package "
    "`chromium`); set PISTE_NO_BROWSER=1 to skip the browser tests instead"
)

#: The state of every <img> and <video> on the page, as JSON (evaluated in the page).
_MEDIA_STATE = """JSON.stringify({
  images: Array.from(document.images).map(i => ({src: i.currentSrc || i.src, complete: i.complete,
                                                 naturalWidth: i.naturalWidth, naturalHeight: i.naturalHeight})),
  videos: Array.from(document.querySelectorAll('video')).map(v => ({src: v.currentSrc || v.src,
      readyState: v.readyState, error: v.error ? ('MediaError ' + v.error.code + ' ' + (v.error.message || '')).trim() : null,
      videoWidth: v.videoWidth, videoHeight: v.videoHeight, duration: isFinite(v.duration) ? v.duration : null})),
  readyState: document.readyState,
})"""


class BrowserError(RuntimeError):
    """The browser could not be started, died, or did not answer in time."""


def find_chromium() -> str | None:
    """The chromium executable, or None when it is not installed."""
    if os.access(CHROMIUM, os.X_OK):
        return CHROMIUM
    return shutil.which("chromium")


@dataclass
class PageReport:
    """What opening a page produced. `problems()` lists everything that went wrong, one line each."""

    url: str
    loaded: bool = False
    console_errors: list[str] = field(default_factory=list)
    failed_loads: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)
    images: list[dict[str, Any]] = field(default_factory=list)
    videos: list[dict[str, Any]] = field(default_factory=list)
    media_settled: bool = False
    screenshot: bytes = b""
    title: str = ""

    @property
    def failed_images(self) -> list[str]:
        return [i["src"] for i in self.images if not i["complete"] or i["naturalWidth"] == 0]

    @property
    def failed_videos(self) -> list[str]:
        return [
            f"{v['src']} (readyState {v['readyState']}, error {v['error']})"
            for v in self.videos
            if v["error"] is not None or v["readyState"] < 2
        ]

    def problems(self) -> list[str]:
        out = [] if self.loaded else [f"{self.url}: the load event never fired"]
        out += [f"console: {m}" for m in self.console_errors]
        out += [f"failed load: {m}" for m in self.failed_loads]
        out += [f"image did not load: {m}" for m in self.failed_images]
        out += [f"video cannot play: {m}" for m in self.failed_videos]
        if not self.media_settled:
            out.append("images and videos were still loading at the deadline")
        return out


def is_blank(png: bytes, min_colours: int = 16, min_stddev: float = 2.0) -> bool:
    """Whether a screenshot shows (next to) nothing: fewer than `min_colours` distinct colours, or a
    standard deviation of the pixel values under `min_stddev` in every channel."""
    import io

    from PIL import Image, ImageStat

    img = Image.open(io.BytesIO(png)).convert("RGB")
    colours = img.getcolors(maxcolors=min_colours)  # None when there are more than min_colours
    if colours is not None:
        return True
    return max(ImageStat.Stat(img).stddev) < min_stddev


class _Pipe:
    """The CDP connection: a reader thread splits the browser's fd 4 stream at NUL bytes."""

    def __init__(self, write_fd: int, read_fd: int) -> None:
        self.w, self.r = write_fd, read_fd
        self.next_id = 0
        self.messages: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self.events: list[dict[str, Any]] = []
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        buf = b""
        try:
            while True:
                chunk = os.read(self.r, 1 << 16)
                if not chunk:
                    break
                buf += chunk
                while b"\0" in buf:
                    msg, buf = buf.split(b"\0", 1)
                    self.messages.put(json.loads(msg))
        except (OSError, ValueError):
            pass
        finally:
            self.messages.put(None)  # end of stream

    def call(self, method: str, deadline: float, session: str | None = None, **params: Any) -> dict[str, Any]:
        """Sends one command and waits for its reply (keeping the events that arrive meanwhile)."""
        self.next_id += 1
        mid = self.next_id
        msg: dict[str, Any] = {"id": mid, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        data = json.dumps(msg).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self.w, data) :]
        except OSError as e:
            raise BrowserError(f"the browser stopped reading commands ({e})") from e
        while True:
            m = self.get(deadline, f"the reply to {method}")
            if m.get("id") == mid:
                if "error" in m:
                    raise BrowserError(f"{method} failed: {m['error']}")
                return m.get("result", {})

    def get(self, deadline: float, what: str) -> dict[str, Any]:
        """The next message (an event is also kept in `events`)."""
        left = deadline - time.monotonic()
        if left <= 0:
            raise BrowserError(f"timed out waiting for {what}")
        try:
            m = self.messages.get(timeout=left)
        except queue.Empty:
            raise BrowserError(f"timed out waiting for {what}") from None
        if m is None:
            self.messages.put(None)
            raise BrowserError(f"the browser closed the connection while waiting for {what}")
        if "method" in m:
            self.events.append(m)
        return m

    def pump(self, deadline: float) -> None:
        """Takes every message already queued (events), without waiting past `deadline`."""
        while time.monotonic() < deadline:
            try:
                m = self.messages.get_nowait()
            except queue.Empty:
                return
            if m is None:
                self.messages.put(None)
                return
            if "method" in m:
                self.events.append(m)


def _args(chromium: str, profile: str, width: int, height: int) -> list[str]:
    args = [
        chromium,
        "--headless=new",
        "--disable-gpu",
        "--no-first-run",
        "--no-default-browser-check",
        f"--user-data-dir={profile}",
        "--remote-debugging-pipe",
        "--autoplay-policy=no-user-gesture-required",
        "--disable-dev-shm-usage",
        "--disable-extensions",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--mute-audio",
        "--hide-scrollbars",
        "--password-store=basic",
        "--disable-crash-reporter",
        "--disable-breakpad",
        f"--window-size={width},{height}",
    ]
    if os.geteuid() == 0:
        args.append("--no-sandbox")  # chromium refuses to run as root with its sandbox
    return args


def _message(e: dict[str, Any]) -> str | None:
    """The text of a console error, uncaught exception or error log entry; None for anything else."""
    method, p = e["method"], e.get("params", {})
    if method == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
        parts = [str(a.get("value", a.get("description", a.get("type")))) for a in p.get("args", [])]
        return f"console.{p['type']}: {' '.join(parts)}"
    if method == "Runtime.exceptionThrown":
        d = p.get("exceptionDetails", {})
        desc = d.get("exception", {}).get("description") or d.get("text", "")
        return f"uncaught exception: {desc} ({d.get('url', '')}:{d.get('lineNumber', '?')})"
    if method == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
        en = p["entry"]
        return f"log ({en.get('source')}): {en.get('text')} {en.get('url', '')}".rstrip()
    return None


def open_page(
    path: Path,
    timeout: float = 60.0,
    width: int = 1280,
    height: int = 2000,
    full_page: bool = True,
    media_timeout: float = 20.0,
) -> PageReport:
    """Opens `path` (a local file) in headless chromium and reports what happened.

    Waits for the load event, then (at most `media_timeout` seconds) until every <img> is complete
    and every <video> has data for its current frame (readyState >= 2) or an error; then takes a PNG
    screenshot at `width` pixels wide (of the whole page when `full_page`, at least `height` tall).
    Raises BrowserError when chromium is missing, dies, or does not answer within `timeout` seconds
    all told; the browser is killed in every case.
    """
    chromium = find_chromium()
    if chromium is None:
        raise BrowserError(MISSING)
    path = Path(path).resolve()
    url = path.as_uri()
    report = PageReport(url=url)
    deadline = time.monotonic() + timeout
    profile = tempfile.mkdtemp(prefix="piste-chromium-")
    # Every pipe end at fd 10 or above, so that putting two of them at fds 3 and 4 clobbers neither.
    to_browser_r, to_browser_w, from_browser_r, from_browser_w = _high_fds(*os.pipe(), *os.pipe())
    log = tempfile.TemporaryFile()
    proc = None
    try:
        # fd 3 and fd 4 of the browser are the pipe ends; bash puts them there (no preexec_fn; dash
        # takes no fd numbers above 9).
        cmd = [
            "/bin/bash",
            "-c",
            f'exec "$0" "$@" 3<&{to_browser_r} 4>&{from_browser_w}',
            *_args(chromium, profile, width, height),
        ]
        proc = subprocess.Popen(
            cmd,
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            pass_fds=(to_browser_r, from_browser_w),
            start_new_session=True,
        )
        os.close(to_browser_r)
        os.close(from_browser_w)
        to_browser_r = from_browser_w = -1
        cdp = _Pipe(to_browser_w, from_browser_r)
        try:
            _drive(cdp, report, url, deadline, width, height, full_page, media_timeout)
        except BrowserError as e:
            log.seek(0)
            tail = log.read()[-3000:].decode(errors="replace")
            raise BrowserError(f"{e}\nchromium's output:\n{tail}") from None
        _close(cdp, proc)
    finally:
        if proc is not None:
            _kill(proc)
        for fd in (to_browser_r, to_browser_w, from_browser_r, from_browser_w):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        log.close()
        shutil.rmtree(profile, ignore_errors=True)
    return report


def _high_fds(*fds: int) -> list[int]:
    out = []
    for fd in fds:
        out.append(fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10))
        os.close(fd)
    return out


def _close(cdp: _Pipe, proc: subprocess.Popen[bytes]) -> None:
    """Asks the browser to quit (it then reaps its own helpers), waiting at most a few seconds."""
    try:
        cdp.call("Browser.close", time.monotonic() + 3)
    except BrowserError:
        pass  # it may close the pipe before answering
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        pass


def _kill(proc: subprocess.Popen[bytes]) -> None:
    """Kills the browser's process group (the browser, its renderers and helpers) and reaps it."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


def _drive(
    cdp: _Pipe,
    report: PageReport,
    url: str,
    deadline: float,
    width: int,
    height: int,
    full_page: bool,
    media_timeout: float,
) -> None:
    target = cdp.call("Target.createTarget", deadline, url="about:blank")["targetId"]
    session = cdp.call("Target.attachToTarget", deadline, targetId=target, flatten=True)["sessionId"]

    def call(method: str, **params: Any) -> dict[str, Any]:
        return cdp.call(method, deadline, session, **params)

    for domain in ("Page", "Runtime", "Log", "Network"):
        call(f"{domain}.enable")
    call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)
    start = len(cdp.events)
    nav = call("Page.navigate", url=url)
    if nav.get("errorText"):
        report.failed_loads.append(f"{url}: {nav['errorText']}")
    seen = start
    while not report.loaded:
        try:
            cdp.get(deadline, "the load event")
        except BrowserError:
            if nav.get("errorText"):
                break
            raise
        for e in cdp.events[seen:]:
            if e["method"] == "Page.loadEventFired" and e.get("sessionId") == session:
                report.loaded = True
        seen = len(cdp.events)

    media_deadline = min(deadline - 5, time.monotonic() + media_timeout)
    state: dict[str, Any] = {"images": [], "videos": []}
    while True:
        r = call("Runtime.evaluate", expression=_MEDIA_STATE, returnByValue=True)
        state = json.loads(r["result"]["value"])
        settled = (
            state["readyState"] == "complete"
            and all(i["complete"] for i in state["images"])
            and all(v["error"] is not None or v["readyState"] >= 2 for v in state["videos"])
        )
        if settled or time.monotonic() > media_deadline:
            report.media_settled = settled
            break
        time.sleep(0.1)
    report.images, report.videos = state["images"], state["videos"]
    report.title = call("Runtime.evaluate", expression="document.title", returnByValue=True)["result"].get("value", "")

    if full_page:
        m = call("Page.getLayoutMetrics")
        size = m.get("cssContentSize") or m.get("contentSize") or {}
        full = min(16000, max(height, int(size.get("height", height) + 0.999)))
        if full != height:
            call("Emulation.setDeviceMetricsOverride", width=width, height=full, deviceScaleFactor=1, mobile=False)
            height = full
    shot = call(
        "Page.captureScreenshot",
        format="png",
        captureBeyondViewport=False,
        clip={"x": 0, "y": 0, "width": width, "height": height, "scale": 1},
    )
    report.screenshot = base64.b64decode(shot["data"])
    cdp.pump(deadline)

    urls = {
        e["params"]["requestId"]: e["params"]["request"]["url"]
        for e in cdp.events
        if e["method"] == "Network.requestWillBeSent"
    }
    report.requests = sorted(set(urls.values()))
    for e in cdp.events[start:]:
        p = e.get("params", {})
        if e["method"] == "Network.loadingFailed" and not p.get("canceled"):
            where = urls.get(p.get("requestId"), f"request {p.get('requestId')}")
            report.failed_loads.append(f"{where}: {p.get('errorText')} ({p.get('type')})")
        elif e["method"] == "Network.responseReceived":
            resp = p.get("response", {})
            if int(resp.get("status") or 0) >= 400:
                report.failed_loads.append(f"{resp.get('url')}: HTTP {resp.get('status')}")
        msg = _message(e)
        if msg:
            report.console_errors.append(msg)
