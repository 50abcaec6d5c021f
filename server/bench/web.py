"""``exogait bench web``: the live view's latency and pose rate, in real browsers.

The API server (with its live view) runs in this process on a fresh SQLite database, so the
sessions' own clocks can be read; the browsers are Debian's chromium driven by Playwright,
signed in through ``/live/`` like a clinician. Two figures:

- slider change to first frame: from the moment the server receives a changed k (the slider's
  update message) until the first pose of the new episode is sent to that browser;
- pose updates per second: websocket frames each browser receives during playback, with 1
  and with 5 browsers connected at once (counted in the browsers), the poses the server
  sent each of them, and the animation frames each browser drew (how often its 3-D view was
  redrawn; a browser draws at most one frame per screen refresh, merging the poses between).
  Every browser renders the 3-D view in software (SwiftShader) on the same cores as the
  server. viser sends a browser what it can take (a slow reader's updates are merged, not
  queued), so a browser short of CPU receives, and is sent, fewer poses. With several
  browsers the count is made twice: first as they start, then with every browser process
  given only the CPU the server leaves (``lower_browser_priority``), which is how they stand
  to the server on the clinicians' own machines. The same count for websocket clients that
  sign in alike but render nothing shows the server's side alone.
"""

from __future__ import annotations

import re
import statistics
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from exogait.server.bench.browsers import idle_cpu_group, lower_browser_priority
from exogait.server.bench.learning import free_port

CHROMIUM = "/usr/bin/chromium"
"""Debian's chromium (a browser download does not work here); the browser tests use it too."""
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
TIMEOUT_MS = 90_000
DRAWN_FRAMES_SCRIPT = """
window.__drawn = [];
const count = () => { window.__drawn.push(Date.now()); requestAnimationFrame(count); };
requestAnimationFrame(count);
"""
"""Records the time of every animation frame the page draws (epoch ms)."""


def sign_in(page: Any, base_url: str, token: str) -> None:
    """Open ``/live/`` in a Playwright page and sign in with an API token, as a clinician does."""
    page.goto(f"{base_url}/live/")
    page.fill("#token", token)
    page.click("button[type=submit]")


def signed_in_cookie(base_url: str, token: str) -> str:
    """The live-view cookie (``proxy.COOKIE``) of a new sign-in with an API token, for a
    client that is not a browser."""
    import httpx

    from exogait.web.proxy import COOKIE

    response = httpx.post(f"{base_url}/live/signin", data={"token": token})
    if response.status_code != 303:
        raise RuntimeError(f"signing in failed: {response.status_code} {response.text[:200]}")
    return f"{COOKIE}={response.cookies[COOKIE]}"


def labelled(page: Any, label: str) -> Any:
    """The viser control whose label reads exactly ``label`` (its number box, dropdown...)."""
    target = page.locator("label", has_text=re.compile(f"^{re.escape(label)}$")).first
    return page.locator(f"[id='{target.get_attribute('for')}']")


def slider_thumb(page: Any, label: str) -> Any:
    """The draggable, keyboard-operable thumb of the slider labelled ``label``."""
    return labelled(page, label).locator("[role=slider]")


def camera_message() -> bytes:
    """The camera report a viser client sends first (viser counts a client as connected once
    it has one), msgpack-encoded as viser's client does."""
    import msgspec

    return msgspec.msgpack.encode(
        {
            "type": "ViewerCameraMessage",
            "wxyz": (1.0, 0.0, 0.0, 0.0),
            "position": (0.0, -3.0, 1.0),
            "fov": 1.0,
            "near": 0.01,
            "far": 100.0,
            "image_height": 480,
            "image_width": 640,
            "look_at": (0.0, 0.0, 0.0),
            "up_direction": (0.0, 0.0, 1.0),
        }
    )


def _raw_clients(url: str, token: str, n: int, seconds: float) -> list[float]:
    """Frames per second each of ``n`` websocket clients receives through ``/live``: signed
    in like a browser (the cookie) but rendering nothing."""
    import viser
    import websockets.sync.client

    rates = [0.0] * n
    ready = threading.Barrier(n + 1)
    cookies = [signed_in_cookie(url, token) for _ in range(n)]

    def client(i: int) -> None:
        with websockets.sync.client.connect(
            url.replace("http://", "ws://") + "/live",
            subprotocols=[f"viser-v{viser.__version__}"],  # type: ignore[list-item]
            additional_headers={"Cookie": cookies[i]},
            max_size=None,
        ) as ws:
            ws.send(camera_message())
            settle = time.monotonic() + 4.0  # past the session's first episode
            while time.monotonic() < settle:
                ws.recv(timeout=5)
            ready.wait()
            count, end = 0, time.monotonic() + seconds
            while time.monotonic() < end:
                ws.recv(timeout=5)
                count += 1
            rates[i] = count / seconds

    threads = [threading.Thread(target=client, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    ready.wait()
    for t in threads:
        t.join()
    return rates


class InProcessServer:
    """``create_app`` under uvicorn on a thread, on 127.0.0.1 (stopped by ``close``)."""

    def __init__(self, db_url: str) -> None:
        import uvicorn

        from exogait.server.app import create_app

        self.app = create_app(db_url, workers=1)
        self.port = free_port()
        config = uvicorn.Config(self.app, host="127.0.0.1", port=self.port, log_level="error")
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            if time.monotonic() > deadline or not self.thread.is_alive():
                raise RuntimeError("the server did not start")
            time.sleep(0.05)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def sessions(self) -> list[Any]:
        return self.app.state.exogait.live.sessions

    def close(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=60)


def bench_web(seconds: float = 5.0, changes: int = 10, many: int = 5) -> Iterator[str]:
    """Yield the report lines (see the module docstring)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise RuntimeError("bench web needs Playwright: pip install -e '.[test]'") from None
    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"bench web needs Debian's chromium at {CHROMIUM}")
    from exogait.sessions import open_database
    from exogait.sessions import patients as patient_store
    from exogait.sessions import users as user_store

    with tempfile.TemporaryDirectory() as tmp:
        db_url = f"sqlite:///{Path(tmp) / 'bench.sqlite3'}"
        db = open_database(db_url)
        user, token = user_store.create_user(db, "bench", "clinician")
        patient_store.create_patient(db, user, code="B1", mass_kg=75.0, height_m=1.75)
        db.close()
        server = InProcessServer(db_url)
        try:
            # Entered first, left last: the group is removed once the browsers have closed.
            with idle_cpu_group() as idle_group, sync_playwright() as p:
                launched: list[Any] = []
                pages: list[Any] = []
                frames: list[list[float]] = []

                def open_page(width: int, height: int) -> Any:
                    # A browser process each: one shared GPU process would serialise the
                    # software rendering of every page.
                    browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
                    launched.append(browser)
                    page = browser.new_context(viewport={"width": width, "height": height})
                    page = page.new_page()
                    # The browser's own animation frames (epoch ms), to show how often the
                    # 3-D view is actually drawn beside how many poses it receives.
                    page.add_init_script(DRAWN_FRAMES_SCRIPT)
                    pages.append(page)
                    times: list[float] = []
                    frames.append(times)
                    page.on(
                        "websocket",
                        lambda ws: ws.on("framereceived", lambda _f: times.append(time.time())),
                    )
                    sign_in(page, server.url, token)
                    page.get_by_text("Cost R = ").first.wait_for(timeout=TIMEOUT_MS)
                    return page

                rates = _raw_clients(server.url, token, many, seconds)
                yield (
                    f"pose updates per second received, {many} websocket clients that render "
                    f"nothing: min {min(rates):.0f}, mean {statistics.mean(rates):.0f}"
                )
                first = open_page(1280, 800)
                yield from _latency(first, server.sessions[0], changes)
                for n in sorted({1, many}):  # --browsers 1 counts once
                    while len(frames) < n:
                        open_page(320, 240)
                    first.wait_for_timeout(2000)  # every page past its first episode
                    plural = "s" if n > 1 else ""
                    yield _pose_rates(f"{n} browser{plural}", first, pages, frames, server, seconds)
                    lowered, how = lower_browser_priority(idle_group) if n > 1 else (0, "")
                    if lowered:
                        first.wait_for_timeout(1000)
                        yield _pose_rates(
                            f"{n} browsers at {how}", first, pages, frames, server, seconds
                        )
                for browser in launched:
                    browser.close()
        finally:
            server.close()


def _pose_rates(
    label: str, clock: Any, pages: list[Any], frames: list[list[float]], server: Any,
    seconds: float,
) -> str:  # fmt: skip
    """Count, over ``seconds``, the poses each browser received and drew and each session sent."""
    shown = {id(s): s.player.frames_shown for s in server.sessions}
    start = time.time()
    clock.wait_for_timeout(seconds * 1000)
    end = time.time()
    sent = [s.player.frames_shown - shown.get(id(s), 0) for s in server.sessions]
    rates = [sum(start <= t < end for t in ts) / (end - start) for ts in frames]
    drawn = [
        sum(start <= t / 1000 < end for t in page.evaluate("window.__drawn")) / (end - start)
        for page in pages
    ]
    return (
        f"pose updates per second received, {label}: min {min(rates):.0f}, mean "
        f"{statistics.mean(rates):.0f} (goal >= 30 each); sent by the server: min "
        f"{min(sent) / (end - start):.0f}; frames drawn per second: min {min(drawn):.0f}, "
        f"mean {statistics.mean(drawn):.0f}"
    )


def _latency(page: Any, session: Any, changes: int) -> Iterator[str]:
    """Press the k slider ``changes`` times, each after the previous episode finished."""
    thumb = slider_thumb(page, "k")
    thumb.focus()
    for _ in range(changes):
        before = len(session.latencies_s)
        thumb.press("ArrowRight")
        k = float(thumb.get_attribute("aria-valuenow"))
        deadline = time.monotonic() + TIMEOUT_MS / 1000
        # Measured, then let the episode finish so the next change starts from rest.
        while len(session.latencies_s) == before or session.result.spec.k != k:
            if time.monotonic() > deadline:
                raise RuntimeError("a slider change produced no new episode")
            page.wait_for_timeout(20)
    ms = sorted(1000 * x for x in session.latencies_s[-changes:])
    yield (
        f"slider change to first frame of the new motion ({changes} changes): median "
        f"{statistics.median(ms):.0f} ms, max {ms[-1]:.0f} ms (goal < 200 ms)"
    )
