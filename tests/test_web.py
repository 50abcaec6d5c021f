"""The live view in a real browser: Debian's chromium driven by Playwright, against a real
`exogait serve` process (REST API, job runner and viser live view on one SQLite database).

Chromium must be installed (`make test` installs Debian's package when it runs as root); a
missing browser fails these tests rather than skipping them.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
import viser
import websockets.exceptions
import websockets.sync.client
import zstandard
from playwright.sync_api import Browser, Locator, Page, expect, sync_playwright
from playwright.sync_api import TimeoutError as PlaywrightTimeout
from serving import Server, add_user, free_port

from exogait.models.learning import LearnSpec
from exogait.models.patient import Patient
from exogait.server.bench.web import (
    CHROMIUM,
    CHROMIUM_ARGS,
    camera_message,
    labelled,
    sign_in,
    slider_thumb,
)
from exogait.sessions import Database, audit
from exogait.sessions import jobs as job_store
from exogait.sessions import profiles as profile_store
from exogait.sessions import users as user_store
from exogait.sessions.runner import Cancelled, EpisodePool, LearningJob
from exogait.web.panels.gait import SEND_BACK_QUIET_S
from exogait.web.proxy import COOKIE

API = "/api/v1"
ARTIFACTS = Path(__file__).resolve().parent.parent / "test-artifacts"
SLOW_MS = 90_000


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    """A running server with two clinicians, alice (one patient) and bob (one patient)."""
    db_url = f"sqlite:///{tmp_path_factory.mktemp('live') / 'live.sqlite3'}"
    tokens = {name: add_user(db_url, name, "clinician") for name in ("alice", "bob")}
    live_port = free_port()
    server = Server(db_url, extra_args=("--live-port", str(live_port)))
    server.start()
    patients = {}
    for name, code in (("alice", "A001"), ("bob", "B001")):
        r = httpx.post(
            f"{server.url}{API}/patients",
            json={"code": code, "mass_kg": 75, "height_m": 1.75},
            headers={"Authorization": f"Bearer {tokens[name]}"},
        )
        assert r.status_code == 201, r.text
        patients[name] = r.json()["id"]
    try:
        yield {
            "server": server,
            "url": server.url,
            "tokens": tokens,
            "patients": patients,
            "live_port": live_port,
            "db_url": db_url,
        }
    finally:
        server.stop()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not Path(CHROMIUM).exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (make test does, as root)")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield b
        b.close()


def open_page(
    browser: Browser, url: str, token: str | None, watch: Callable[[Page], None] | None = None
) -> Page:
    """A new browser context (its own cookies), signed in with ``token`` if given; ``watch``
    is given the page before it loads (to follow its websockets, say)."""
    context = browser.new_context(viewport={"width": 1000, "height": 700})
    page = context.new_page()
    if watch is not None:
        watch(page)
    if token is None:
        page.goto(f"{url}/live/")
    else:
        sign_in(page, url, token)
        expect(page.get_by_text("signed in as")).to_be_visible(timeout=SLOW_MS)
    return page


def status_text(page: Page) -> str:
    return page.get_by_text(re.compile(r"^Cost R = ")).inner_text(timeout=SLOW_MS)


def wait_for_episode(page: Page, previous: str | None = None) -> str:
    """The episode summary once an episode has finished (and differs from ``previous``)."""
    deadline = time.monotonic() + SLOW_MS / 1000
    while time.monotonic() < deadline:
        try:
            text = page.get_by_text(re.compile(r"^Cost R = ")).inner_text(timeout=1000)
        except PlaywrightTimeout:
            continue
        if text != previous:
            return text
        page.wait_for_timeout(100)
    raise AssertionError("no new episode finished")


def text_box(page: Page, label: str) -> Locator:
    """The text input of the row labelled ``label`` (viser's label names another id)."""
    row = "xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input"
    return page.locator("label", has_text=re.compile(f"^{re.escape(label)}$")).first.locator(row)


def step_table(page: Page) -> str:
    return page.locator("table").first.inner_text()


# -- sign-in -----------------------------------------------------------------------------------


def test_nothing_is_served_without_signing_in(live: dict) -> None:
    url = live["url"]
    page = httpx.get(f"{url}/live/")
    assert page.status_code == 200 and 'name="token"' in page.text
    assert "viser" not in page.text.lower()
    assert httpx.get(f"{url}/live/index.html").status_code == 200  # the sign-in form again
    assert httpx.get(f"{url}/live/hdri/x.jpg").status_code == 401
    with pytest.raises(websockets.exceptions.InvalidStatus) as refused:
        websockets.sync.client.connect(f"ws://127.0.0.1:{live['server'].port}/live")
    assert refused.value.response.status_code == 403
    bad = httpx.post(f"{url}/live/signin", data={"token": "not-a-token"})
    assert bad.status_code == 401 and "not valid" in bad.text and "set-cookie" not in bad.headers
    good = httpx.post(f"{url}/live/signin", data={"token": live["tokens"]["alice"]})
    assert good.status_code == 303
    cookie = good.headers["set-cookie"]
    assert "HttpOnly" in cookie and "SameSite=strict" in cookie and "Path=/live" in cookie
    # The cookie holds a sign-in of its own, never the API token, and signing out ends it
    # on the server: a copy of the cookie opens nothing afterwards.
    secret = good.cookies[COOKIE]
    assert secret != live["tokens"]["alice"]
    rest = httpx.get(f"{url}{API}/patients", headers={"Authorization": f"Bearer {secret}"})
    assert rest.status_code == 401
    copied = {"Cookie": f"{COOKIE}={secret}"}
    assert "viser" in httpx.get(f"{url}/live/", headers=copied).text.lower()
    out = httpx.post(f"{url}/live/signout", headers=copied)
    assert out.status_code == 303 and "HttpOnly" in out.headers["set-cookie"]
    assert 'name="token"' in httpx.get(f"{url}/live/", headers=copied).text
    with pytest.raises(websockets.exceptions.InvalidStatus) as ended:
        websockets.sync.client.connect(f"ws://127.0.0.1:{live['server'].port}/live",
                                       additional_headers=copied)  # fmt: skip
    assert ended.value.response.status_code == 403


def test_the_cookie_is_secure_behind_a_trusted_tls_proxy_only(live: dict, tmp_path) -> None:
    """The sign-in cookie is Secure when the request came over HTTPS, as the TLS proxy in
    front says (X-Forwarded-Proto), believed only from ``--forwarded-allow-ips``."""
    over_tls = {"X-Forwarded-Proto": "https"}
    token = live["tokens"]["alice"]

    def cookie(url: str, headers: dict[str, str]) -> str:
        r = httpx.post(f"{url}/live/signin", data={"token": token}, headers=headers)
        assert r.status_code == 303, r.text
        return r.headers["set-cookie"]

    # The default trusts a proxy on this machine (127.0.0.1), as the tests' requests come.
    assert "Secure" in cookie(live["url"], over_tls)
    assert "Secure" not in cookie(live["url"], {})
    db_url = f"sqlite:///{tmp_path / 'proxied.sqlite3'}"  # (one server per database)
    token = add_user(db_url, "alice", "clinician")
    elsewhere = Server(db_url, extra_args=("--no-live", "--forwarded-allow-ips", "10.9.8.0/24"))
    elsewhere.start()
    try:  # the header from a client that is not the named proxy is not believed
        assert "Secure" not in cookie(elsewhere.url, over_tls)
    finally:
        elsewhere.stop()


def viser_payload(message: bytes) -> bytes:
    """The msgpack payload of one viser websocket frame: 8 bytes of its size, 8 of its
    compressed size, then the zstd-compressed msgpack (viser/infra/_infra.py)."""
    size = int.from_bytes(message[0:8], "little")
    compressed = int.from_bytes(message[8:16], "little")
    return zstandard.ZstdDecompressor().decompress(
        message[16 : 16 + compressed], max_output_size=size
    )


def test_bypassing_the_proxy_shows_nothing(live: dict) -> None:
    """viser itself listens on 127.0.0.1; a local connection that skips /live/ carries no
    ticket and is shown only the sign-in notice, never a patient or the gait controls."""
    received = b""
    with websockets.sync.client.connect(
        f"ws://127.0.0.1:{live['live_port']}", subprotocols=[f"viser-v{viser.__version__}"]
    ) as ws:
        # viser counts a client as connected once it reports its camera, as a browser does.
        ws.send(camera_message())
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and b"Sign in first" not in received:
            try:
                message = ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            received += viser_payload(message)
    assert b"Sign in first" in received
    assert b"A001" not in received and b"B001" not in received and b"Cost R" not in received


def test_sign_in_in_the_browser(live: dict, browser: Browser) -> None:
    page = open_page(browser, live["url"], None)
    expect(page.get_by_label("API token")).to_be_visible()
    page.fill("#token", "wrong")
    page.click("button[type=submit]")
    expect(page.get_by_role("alert")).to_contain_text("not valid")
    page.fill("#token", live["tokens"]["alice"])
    page.click("button[type=submit]")
    expect(page.get_by_text("signed in as")).to_contain_text("alice", timeout=SLOW_MS)
    expect(page.get_by_text("Connected")).to_be_visible(timeout=SLOW_MS)
    # Only alice's own patient is offered.
    patient = labelled(page, "Patient")
    assert patient.input_value().startswith("A001")
    patient.click()
    options = page.get_by_role("option").all_inner_texts()
    assert options and all(o.startswith("A001") for o in options), options
    patient.press("Escape")
    # A patient added over REST appears after "Refresh patient list".
    r = httpx.post(
        f"{live['url']}{API}/patients",
        json={"code": "A002", "mass_kg": 60, "height_m": 1.6},
        headers={"Authorization": f"Bearer {live['tokens']['alice']}"},
    )
    assert r.status_code == 201, r.text
    page.get_by_role("button", name="Refresh patient list").click()
    patient.click()
    expect(page.get_by_role("option", name=re.compile("^A002"))).to_be_visible(timeout=SLOW_MS)
    patient.press("Escape")
    assert patient.input_value().startswith("A001")  # the patient shown stays selected
    page.click("#exogait-signout")
    expect(page.get_by_label("API token")).to_be_visible()
    expect(page.get_by_role("status")).to_have_text("You have signed out.")
    page.context.close()


# -- episodes and playback ---------------------------------------------------------------------


def test_moving_k_walks_a_new_episode_and_playback_streams(live: dict, browser: Browser) -> None:
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    frames: list[float] = []
    page.on("websocket", lambda ws: ws.on("framereceived", lambda _f: frames.append(time.time())))
    page.reload()  # so the websocket opened after the listener
    expect(page.get_by_text("signed in as")).to_be_visible(timeout=SLOW_MS)
    first = wait_for_episode(page)
    assert "6/6 stable steps" in first, first
    table = step_table(page)
    assert table.count("yes") == 6

    k = slider_thumb(page, "k")
    assert k.get_attribute("aria-valuenow") == "1.53"
    k.focus()
    for _ in range(20):
        k.press("ArrowRight")
    expect(k).to_have_attribute("aria-valuenow", "1.73")
    second = wait_for_episode(page, first)
    assert second != first
    # The summary names what the newest episode walked: the k the slider shows.
    assert "Walked: k 1.53, t 0.070 m, 12 deg, weights 0.25 / 0.25 / 0.25 / 0.25" in first, first
    expect(page.get_by_text(re.compile(r"^Cost R = .*Walked: k 1\.73,"))).to_be_visible(
        timeout=SLOW_MS
    )
    expect(page.locator("table").first).not_to_have_text(table, timeout=SLOW_MS)

    # Playback keeps streaming poses at (or near) the 50 Hz of the recorded motion.
    page.wait_for_timeout(1000)
    start = time.time()
    page.wait_for_timeout(3000)
    rate = sum(1 for t in frames if t >= start) / (time.time() - start)
    assert rate >= 20, f"{rate:.1f} websocket frames per second"

    for close in page.locator(".mantine-Notification-closeButton").all():
        close.click()  # viser's "software WebGL" notice, true here but noise in a picture
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "live_view.png"))
    assert (ARTIFACTS / "live_view.png").stat().st_size > 10_000
    page.context.close()


def test_a_number_typed_beyond_a_sliders_range_is_refused_not_walked(
    live: dict, browser: Browser
) -> None:
    """The box beside a slider sends what is typed, 5 for k whose slider ends at 3, until it
    loses focus (then the browser clamps it): that is not walked, and the page says why."""
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    first = wait_for_episode(page)
    box = text_box(page, "k").and_(page.locator(".mantine-NumberInput-input"))
    box.fill("5")
    box.press("Enter")
    expect(page.get_by_text("Cannot walk: k must be in [0.5, 3], got 5")).to_be_visible(
        timeout=SLOW_MS
    )
    box.fill("1.6")
    box.press("Enter")
    expect(page.get_by_text(re.compile(r"^Cost R = .*Walked: k 1\.60,"))).to_be_visible(
        timeout=SLOW_MS
    )
    assert "Walked: k 1.53," in first, first
    page.context.close()


def test_the_certification_counts_the_runs_that_walk_and_goes_stale_with_the_controls(
    live: dict, browser: Browser
) -> None:
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    wait_for_episode(page)
    page.get_by_role("button", name="Certify").click()
    # How many of the 20 walk is the physics' answer (``exogait certify`` says the same).
    checked = (
        re.escape("[k, t] = [1.53, 0.07] on 12 deg: ")
        + (r"\d+ of 20 walked 10 of 10, 95 % interval \d+\.\d-\d+\.\d % ")
        + re.escape(
            "(crutch jitter 0.01 m SD, slope error +-2 deg, friction 0.7-0.9, mass +-10 %; "
            "seeds 0-19)"
        )
        + r"(; \d+ stopped short)?"  # (bold in the markdown)
    )
    patient = r"^[A-Za-z0-9][A-Za-z0-9._-]*: "  # the code of the patient shown
    expect(page.get_by_text(re.compile(patient + checked + "$"))).to_be_visible(timeout=SLOW_MS)
    w1 = slider_thumb(page, "w1 falls")
    w1.focus()
    w1.press("ArrowRight")  # a weight changes the cost, not whether a run walks: still current
    expect(page.get_by_text(re.compile(r"Walked: .*weights 0\.26 / "))).to_be_visible(
        timeout=SLOW_MS
    )
    expect(page.get_by_text(re.compile(patient + checked + "$"))).to_be_visible()
    # Two controls changed: once they are left alone for SEND_BACK_QUIET_S, the server sends
    # the values walked back to the browser, and a k change still on its way then would be
    # shown its older value (the race ``GaitPanel.show_as_used`` names): a slider moved
    # within that half second can jump back (a known limit, reported). The test waits.
    page.wait_for_timeout(1000 * SEND_BACK_QUIET_S + 500)
    k = slider_thumb(page, "k")
    k.focus()
    k.press("ArrowRight")  # another gait: the certification shown is no longer of the controls
    stale = re.escape(". Certified for other settings: certify again")
    expect(page.get_by_text(re.compile(patient + checked + stale + "$"))).to_be_visible(
        timeout=SLOW_MS
    )
    k.press("ArrowLeft")  # back to the gait certified
    expect(page.get_by_text(re.compile(patient + checked + "$"))).to_be_visible(timeout=SLOW_MS)
    page.context.close()


def test_a_tab_walks_one_certification_at_a_time_whichever_patient_it_shows(
    live: dict, browser: Browser
) -> None:
    """A certification still walking when another patient is chosen keeps its button disabled
    (none queued beside it on the shared pool) and says so; its result is not shown."""
    headers = {"Authorization": f"Bearer {live['tokens']['alice']}"}
    r = httpx.post(f"{live['url']}{API}/patients", headers=headers,
                   json={"code": "A0J1", "mass_kg": 70, "height_m": 1.7})  # fmt: skip
    assert r.status_code == 201, r.text
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    wait_for_episode(page)
    certify = page.get_by_role("button", name="Certify")
    certify.click()  # 20 runs of 10 steps walk for seconds, choosing a patient does not
    walking = re.compile(r"^walking 20 perturbed runs on the job runner… \(\d+ done\)$")
    expect(page.get_by_text(walking)).to_be_visible(timeout=SLOW_MS)
    labelled(page, "Patient").click()
    page.get_by_role("option", name=re.compile(r"^A0J1 ")).click()
    still = page.get_by_text(
        "the last patient's certification is still walking; Certify comes back when it ends"
    )
    expect(still).to_be_visible(timeout=SLOW_MS)
    expect(certify).to_be_disabled()
    expect(certify).to_be_enabled(timeout=SLOW_MS)
    expect(still).to_be_hidden()
    expect(page.get_by_text(re.compile(r"of 20 walked 10 of 10"))).to_have_count(0)
    page.context.close()


def test_the_sliders_show_what_was_walked_after_quick_changes(live: dict, browser: Browser) -> None:
    """viser's client drops a slider's last change when another control changes within
    50 ms (one throttled sender keeps only the newest message): the page then sends the
    sliders their values as walked, so that the page never shows one gait and uses another.
    One of k's changes is let through first: a control none of whose changes arrive is not
    corrected (``GaitPanel.show_as_used`` says so), and on a quiet machine four presses fit
    in one 50 ms window."""
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    previous = wait_for_episode(page)
    k, slope = slider_thumb(page, "k"), slider_thumb(page, "slope (deg)")
    for _ in range(3):
        k.focus()
        k.press("ArrowRight")
        page.wait_for_timeout(150)  # beyond the 50 ms throttle: the server sees k change
        for _ in range(2):
            k.press("ArrowRight")
        slope.focus()
        slope.press("ArrowLeft")  # at once: the k slider's last change may be dropped

        def agree() -> bool:
            walked = re.search(r"Walked: k ([0-9.]+),.*?, ([0-9.]+) deg", status_text(page))
            return walked is not None and (
                float(walked[1]) == float(k.get_attribute("aria-valuenow") or "nan")
                and float(walked[2]) == float(slope.get_attribute("aria-valuenow") or "nan")
            )

        deadline = time.monotonic() + SLOW_MS / 1000
        while not agree():
            assert time.monotonic() < deadline, (
                status_text(page),
                k.get_attribute("aria-valuenow"),
            )
            page.wait_for_timeout(200)
    # ... and sending them back starts nothing: no episode walks without a change (each
    # walk shows "simulating…" while it runs; a browser echoing the values would walk on).
    wait_for_episode(page, previous)
    page.wait_for_timeout(500)
    walking = 0
    for _ in range(30):
        walking += page.get_by_text("simulating…").count()
        page.wait_for_timeout(100)
    assert walking == 0, "episodes walk on with no change"
    page.context.close()


def gui_updates_into(updates: list[dict]) -> Callable[[Page], None]:
    """A ``watch`` for ``open_page`` that appends to ``updates`` every GuiUpdateMessage the
    page receives, as decoded from its websocket."""
    import msgspec

    def collect(item: object) -> None:
        if isinstance(item, dict):
            if item.get("type") == "GuiUpdateMessage":
                updates.append(item)
            for value in item.values():
                collect(value)
        elif isinstance(item, list):
            for value in item:
                collect(value)

    def frame(payload: str | bytes) -> None:
        if isinstance(payload, bytes) and len(payload) > 16:
            collect(msgspec.msgpack.decode(viser_payload(payload)))

    return lambda page: page.on("websocket", lambda ws: ws.on("framereceived", frame))


def test_one_slider_changed_quickly_is_left_as_the_browser_has_it(
    live: dict, browser: Browser
) -> None:
    """A slider's values are sent back only when two controls changed at once: one control's
    newest change always arrives, and a value sent back while the browser was still sending
    its own made the slider jump back (to 2 after 1, in 1 of 5 quick changes)."""
    updates: list[dict] = []
    page = open_page(browser, live["url"], live["tokens"]["bob"], gui_updates_into(updates))
    first = wait_for_episode(page)
    steps = slider_thumb(page, "steps N")
    uuid = labelled(page, "steps N").get_attribute("id")
    steps.focus()
    for key in ("ArrowLeft",) * 5 + ("ArrowRight",) * 2:
        steps.press(key)  # 6 -> 1 -> 3 steps
    expect(steps).to_have_attribute("aria-valuenow", "3")
    wait_for_episode(page, first)
    rows = page.locator("table").first.locator("tbody tr")
    expect(rows).to_have_count(3, timeout=SLOW_MS)  # the 3-step episode has finished
    page.wait_for_timeout(1500)  # beyond SEND_BACK_QUIET_S: nothing is sent back late
    assert [u for u in updates if u.get("uuid") == uuid and "value" in u["updates"]] == []
    assert len(updates) > 3  # the summary's and table's updates were read off the websocket
    expect(steps).to_have_attribute("aria-valuenow", "3")
    page.context.close()


def test_two_pages_keep_their_own_parameters(live: dict, browser: Browser) -> None:
    a = open_page(browser, live["url"], live["tokens"]["alice"])
    b = open_page(browser, live["url"], live["tokens"]["bob"])
    b_first = wait_for_episode(b)
    wait_for_episode(a)
    slope = slider_thumb(a, "slope (deg)")
    slope.focus()
    for _ in range(4):
        slope.press("ArrowLeft")  # 12 -> 10 degrees
    expect(slope).to_have_attribute("aria-valuenow", "10")
    expect(slider_thumb(b, "slope (deg)")).to_have_attribute("aria-valuenow", "12")
    expect(slider_thumb(b, "k")).to_have_attribute("aria-valuenow", "1.53")
    b.wait_for_timeout(1500)
    assert status_text(b) == b_first  # b walked nothing new
    a.context.close()
    b.context.close()


def test_a_patient_added_on_the_page_comes_back_with_its_profile_and_saves_the_next(
    live: dict, browser: Browser
) -> None:
    """A clinician adds a patient on the page; coming back (a new page) after a profile was
    saved for it, finds that profile on the controls (and walked); the settings chosen then
    save as the profile's next version."""
    url, token = live["url"], add_user(live["db_url"], "carol", "clinician")
    headers = {"Authorization": f"Bearer {token}"}
    first = open_page(browser, url, token)
    first.get_by_text("New patient").click()
    text_box(first, "code").fill("C001")
    for typed, message in (("500", "mass (kg) must be in [35, 150], got 500"),
                           ("", "mass (kg): give a number"),
                           ("abc", "mass (kg): 'abc' is not a number")):  # fmt: skip
        set_number(first, "mass (kg)", typed)  # never clamped or kept from before: refused
        first.get_by_role("button", name="Add patient").click()
        expect(first.get_by_text(message)).to_be_visible(timeout=SLOW_MS)
    set_number(first, "height (m)", "2,5")  # both boxes wrong: both said at once
    first.get_by_role("button", name="Add patient").click()
    expect(first.get_by_text("mass (kg): 'abc' is not a number; height (m) must be in "
                             "[1.4, 2.1], got 2.5")).to_be_visible(timeout=SLOW_MS)  # fmt: skip
    set_number(first, "mass (kg)", "80")
    set_number(first, "height (m)", "1,75")  # a decimal comma
    first.get_by_role("button", name="Add patient").click()
    expect(labelled(first, "Patient")).to_have_value(re.compile(r"^C001 \(#\d+, 80 kg, 1.75 m\)"))
    expect(first.get_by_text("no saved profile")).to_be_visible(timeout=SLOW_MS)
    text_box(first, "code").fill("C001")
    first.get_by_role("button", name="Add patient").click()  # the code is taken now: refused
    expect(first.get_by_text("patient code 'C001' is already used", exact=False)).to_be_visible(
        timeout=SLOW_MS
    )
    first.context.close()
    (patient,) = httpx.get(f"{url}{API}/patients", headers=headers).json()
    assert (patient["code"], patient["mass_kg"], patient["height_m"]) == ("C001", 80, 1.75)
    base = f"{url}{API}/patients/{patient['id']}/profiles"
    saved = {"k": 1.7, "t": 0.05, "slope_deg": 6,
             "weights": {"w1": 2, "w2": 1, "w3": 1, "w4": 0}, "gait": {"n_steps": 4}}  # fmt: skip
    assert httpx.post(base, json=saved, headers=headers).status_code == 201
    page = open_page(browser, url, token)
    expect(page.get_by_text(re.compile(r"^profile version 1 \(active.*loaded"))).to_be_visible(
        timeout=SLOW_MS
    )
    for label, shown in (("k", "1.7"), ("t (m)", "0.05"), ("slope (deg)", "6"), ("steps N", "4"),
                         ("w1 falls", "1"), ("w2 crutches", "0.5")):  # fmt: skip
        expect(slider_thumb(page, label)).to_have_attribute("aria-valuenow", shown)
    assert re.search(r"\b\d+/4 stable steps", wait_for_episode(page))  # its 4 steps walked
    slope = slider_thumb(page, "slope (deg)")
    slope.focus()
    for _ in range(2):
        slope.press("ArrowRight")  # 6 -> 7 degrees
    expect(slope).to_have_attribute("aria-valuenow", "7")
    moved = re.escape(
        "; not certified (saved from settings, or by a job that certified none); weights "
        "scaled to the sliders (same ratios). The controls have moved from it: Download "
        "exports this version; Save settings saves the controls"
    )
    line = page.get_by_text(re.compile(r"^profile version 1 \(active.*loaded" + moved + "$"))
    expect(line).to_be_visible(timeout=SLOW_MS)
    page.get_by_role("button", name="Save settings as profile").click()
    expect(
        page.get_by_text(re.compile(r"^profile version 2 \(active.*these settings; not certified"))
    ).to_be_visible(timeout=SLOW_MS)
    v2 = httpx.get(f"{base}/2", headers=headers).json()
    assert (v2["k"], v2["t"], v2["slope_deg"], v2["gait"]) == (
        1.7, 0.05, 7.0, {"n_steps": 4, "fixed_step_m": None, "cost_form": "per_metre"}
    )  # fmt: skip
    assert v2["weights"] == {"w1": 1.0, "w2": 0.5, "w3": 0.5, "w4": 0.0} and v2["is_active"]
    # An uncertified gait: the first click only warns, the second exports.
    page.get_by_role("button", name="Download gait cycle (CSV)").click()
    expect(page.get_by_text("Not certified: not exported yet")).to_be_visible(timeout=SLOW_MS)
    with page.expect_download(timeout=SLOW_MS) as download:  # for the exoskeleton
        page.get_by_role("button", name="Download gait cycle (CSV)").click()
    assert download.value.suggested_filename == "C001_profile_v2_gait_cycle.csv"
    lines = Path(download.value.path()).read_text().splitlines()
    assert lines[0] == "t_s,hip_r_rad,knee_r_rad,hip_l_rad,knee_l_rad" and len(lines) > 300
    with Database(live["db_url"]) as db:  # the export is logged
        logged = audit.list_entries(db, entity="profile", entity_id=v2["id"])
    assert [(e.action, e.actor_id, e.new["format"]) for e in logged if e.action == "export"] == [
        ("export", logged[0].actor_id, "csv")
    ]
    assert [e.new["patient"]["mass_kg"] for e in logged if e.action == "export"] == [80.0]
    # Back to version 1: it is put on the controls, then made the active one again.
    versions = labelled(page, "profile")
    expect(versions).to_have_value(re.compile(r"^v2, active: k 1.70, t 0.050 m, 7 deg"))
    versions.click()
    page.get_by_role("option", name=re.compile(r"^v1: ")).click()
    expect(slider_thumb(page, "slope (deg)")).to_have_attribute("aria-valuenow", "6")
    expect(page.get_by_text(re.compile(r"^profile version 1 \(not the active one"))).to_be_visible(
        timeout=SLOW_MS
    )
    page.get_by_role("button", name="Make this version active").click()
    expect(versions).to_have_value(re.compile(r"^v1, active: "), timeout=SLOW_MS)
    assert httpx.get(f"{base}/1", headers=headers).json()["is_active"]
    # Her token revoked (`exogait users revoke carol`): the open tab can change nothing more.
    with Database(live["db_url"]) as db:
        user_store.revoke_token(db, "carol")
    try:  # (unless the tab was emptied already: the next check below)
        page.get_by_role("button", name="Save settings as profile").click(timeout=2000)
        # refused with a notice, or the tab emptied before the notice was seen (it goes too)
        refused = re.compile(r"(your|the) API token was revoked or replaced")
        expect(page.get_by_text(refused).first).to_be_visible(timeout=SLOW_MS)
    except PlaywrightTimeout:
        pass
    # Untouched, the tab is emptied within seconds: nothing of the patient stays on screen.
    expect(page.get_by_text(re.compile(r"^Signed out\. This sign-in has ended"))).to_be_visible(
        timeout=SLOW_MS
    )
    expect(page.locator("label", has_text=re.compile(r"^Patient$"))).to_have_count(0)
    with Database(live["db_url"]) as db:
        admin, _ = user_store.create_user(db, "auditor", "admin")
        assert len(profile_store.list_versions(db, admin, patient["id"])) == 2  # none added
    page.context.close()


# -- learning ----------------------------------------------------------------------------------


def set_number(page: Page, label: str, value: str) -> None:
    """Type ``value`` in the number box labelled ``label`` (a text box: web/panels/controls.py)."""
    box = text_box(page, label)
    box.fill(value)
    box.press("Enter")


def drawn_curves(page: Page) -> list[dict]:
    """Each uPlot chart's points and x range, from viser's own end-to-end test hook."""
    return page.evaluate(
        """() => Object.values(window.__viserTestpoints?.uplots ?? {}).map(({chart}) => ({
             n: chart.data[0].length, xmin: chart.scales.x.min, xmax: chart.scales.x.max }))"""
    )


def test_learning_from_the_page_shows_progress_and_curves_and_saves(
    live: dict, browser: Browser
) -> None:
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    wait_for_episode(page)
    set_number(page, "rollouts K", "2")
    set_number(page, "updates", "3")
    set_number(page, "robust runs M", "1")  # a job of seconds: ideal episodes, no certificate
    set_number(page, "certify runs", "0")
    # Every text the job line shows, as the page shows it (playback keeps running meanwhile).
    page.evaluate(
        """() => { window.jobTexts = []; window.notices = [];
        new MutationObserver(() => {
          for (const el of document.querySelectorAll('p')) {
            const s = el.innerText;
            if (/^job \\d+: /.test(s) && !window.jobTexts.includes(s)) window.jobTexts.push(s);
          }
          for (const el of document.querySelectorAll('.mantine-Notification-title')) {
            if (!window.notices.includes(el.innerText)) window.notices.push(el.innerText);
          }
        }).observe(document.body, {subtree: true, childList: true, characterData: true}); }"""
    )
    page.get_by_role("button", name="Start learning").click()
    job_text = page.get_by_text(re.compile(r"^job \d+: "))
    expect(job_text).to_contain_text("succeeded", timeout=2 * SLOW_MS)
    job_id = int(re.match(r"job (\d+)", job_text.inner_text()).group(1))
    progress = page.get_by_role("progressbar").first
    assert float(progress.get_attribute("aria-valuenow")) == pytest.approx(100.0)
    # Progress showed live, update by update, while the episode played: not only at the end.
    seen = page.evaluate("window.jobTexts")
    updates = [t for t in seen if re.match(rf"job {job_id}: update [0-3]/3, ", t)]
    assert len(updates) >= 2, seen  # of 4; two may land between the same two frames
    assert seen.index(updates[0]) < seen.index(next(t for t in seen if "succeeded" in t))
    assert "Another learning job" not in page.evaluate("window.notices")  # it is this tab's
    # Four curves (cost, pitch variance, stable steps, crutch load), each with the job's
    # points: hovering a plot shows the value under the cursor in its legend.
    plots = page.locator(".uplot")
    assert plots.count() >= 4
    for i in range(4):
        plots.nth(i).scroll_into_view_if_needed()
        plots.nth(i).locator(".u-over").hover()
        values = plots.nth(i).locator(".u-value").all_inner_texts()
        assert any(re.fullmatch(r"-?\d+(\.\d+)?", v.strip()) for v in values[1:]), values

    headers = {"Authorization": f"Bearer {live['tokens']['alice']}"}
    job = httpx.get(f"{live['url']}{API}/jobs/{job_id}", headers=headers).json()
    assert job["status"] == "succeeded" and job["patient_id"] == live["patients"]["alice"]
    assert job["spec"]["n_rollouts"] == 2 and job["spec"]["n_steps"] == 6
    assert job["spec"]["n_updates"] == 3
    # The curves are drawn: every update's point, on an x axis from 0 to the last update.
    last = len(job["history"]) - 1
    curves = drawn_curves(page)
    assert len(curves) == 4 and all(c["n"] == last + 1 for c in curves), curves
    assert all(c["xmin"] == 0 and c["xmax"] == last for c in curves), curves

    best = min(job["history"], key=lambda r: r["evaluation"]["cost"])["theta"]
    # The job line names the learned gait: the job's result, its best evaluated [k, t].
    expect(job_text).to_contain_text(f"learned [k, t] = [{best[0]:.3f}, {best[1]:.3f}]")
    page.get_by_role("button", name="Play best gait so far").click()
    k_thumb = slider_thumb(page, "k")
    expect(k_thumb).not_to_have_attribute("aria-valuenow", "1.53", timeout=SLOW_MS)
    assert float(k_thumb.get_attribute("aria-valuenow")) == pytest.approx(best[0], abs=0.006)

    page.get_by_role("button", name="Save as profile").click()
    expect(job_text).to_contain_text("saved as profile version", timeout=SLOW_MS)
    expect(page.get_by_role("button", name="Save as profile")).to_be_disabled()  # once
    profiles = httpx.get(
        f"{live['url']}{API}/patients/{live['patients']['alice']}/profiles", headers=headers
    ).json()
    assert [p["job_id"] for p in profiles] == [job_id]
    k, t = job["result"]["theta"]
    assert profiles[0]["k"] == pytest.approx(k) and profiles[0]["t"] == pytest.approx(t)
    assert [k, t] == list(best)  # what "Save as profile" stores is the gait just played
    # Another patient chosen: the panel is no longer this job's (nothing of it saves there).
    r = httpx.post(f"{live['url']}{API}/patients", headers=headers,
                   json={"code": "A003", "mass_kg": 60, "height_m": 1.6})  # fmt: skip
    assert r.status_code == 201, r.text
    page.get_by_role("button", name="Refresh patient list").click()
    labelled(page, "Patient").click()
    page.get_by_role("option", name=re.compile(r"^A003 ")).click()
    expect(page.get_by_text("no learning job")).to_be_visible(timeout=SLOW_MS)
    for button in ("Play best gait so far", "Save as profile", "Cancel"):
        expect(page.get_by_role("button", name=button)).to_be_disabled()
    # Reopened (or reconnected after a server restart), the page comes back to that patient.
    page.reload()
    expect(page.get_by_text("signed in as")).to_be_visible(timeout=SLOW_MS)
    expect(labelled(page, "Patient")).to_have_value(re.compile(r"^A003 "), timeout=SLOW_MS)
    page.context.close()


def test_cancel_from_the_page_stops_the_job(live: dict, browser: Browser) -> None:
    """Cancel stops the page's job within an update; starting with the fixed-step baseline on
    says that the baseline takes no part in learning."""
    page = open_page(browser, live["url"], live["tokens"]["bob"])
    wait_for_episode(page)
    labelled(page, "fixed-step baseline").check()
    set_number(page, "rollouts K", "1000")  # refused, never clamped to 10
    page.get_by_role("button", name="Start learning").click()
    expect(page.get_by_text("rollouts K must be in [2, 10], got 1000")).to_be_visible(
        timeout=SLOW_MS
    )
    set_number(page, "rollouts K", "2")
    set_number(page, "updates", "50")
    set_number(page, "robust runs M", "1")
    set_number(page, "certify runs", "0")
    page.get_by_role("button", name="Start learning").click()
    expect(page.get_by_text("the fixed-step baseline takes no part")).to_be_visible(timeout=SLOW_MS)
    job_text = page.get_by_text(re.compile(r"^job \d+: "))
    # Whichever update shows first: two may land between the same two frames.
    expect(job_text).to_contain_text(re.compile(r"update \d+/50"), timeout=SLOW_MS)
    job_id = int(re.match(r"job (\d+)", job_text.inner_text()).group(1))
    start = page.get_by_role("button", name="Start learning")
    expect(start).to_be_disabled()  # a second job would leave this one without a page
    # Another patient and back: the running job is followed again, each update shown once.
    headers = {"Authorization": f"Bearer {live['tokens']['bob']}"}
    r = httpx.post(f"{live['url']}{API}/patients", headers=headers,
                   json={"code": "B002", "mass_kg": 80, "height_m": 1.8})  # fmt: skip
    assert r.status_code == 201, r.text
    page.get_by_role("button", name="Refresh patient list").click()
    for code in ("B002", "B001"):
        labelled(page, "Patient").click()
        page.get_by_role("option", name=re.compile(f"^{code} ")).click()
    expect(job_text).to_contain_text(re.compile(rf"^job {job_id}: update"), timeout=SLOW_MS)
    page.get_by_role("button", name="Cancel").click()
    expect(job_text).to_contain_text("cancelled", timeout=SLOW_MS)
    expect(start).to_be_enabled()
    job = httpx.get(f"{live['url']}{API}/jobs/{job_id}", headers=headers).json()
    assert job["status"] == "cancelled"
    assert 1 <= len(job["history"]) < 25
    x = list(range(len(job["history"])))
    assert [c["n"] for c in drawn_curves(page)] == [len(x)] * 4
    assert page.get_by_role("button", name="Cancel").is_disabled()
    # its best gait so far may still be kept, and the line says which it is
    expect(page.get_by_role("button", name="Save as profile")).to_be_enabled()
    expect(job_text).to_have_text(re.compile(
        rf"^job {job_id}: cancelled, best so far \[k, t\] = \[-?[0-9.]+, -?[0-9.]+\] "
        r"\(update \d+, cost [0-9.]+\): Save as profile stores it$"))  # fmt: skip
    page.context.close()


def test_a_job_started_over_rest_shows_up_live(live: dict, browser: Browser) -> None:
    page = open_page(browser, live["url"], live["tokens"]["alice"])
    wait_for_episode(page)
    r = httpx.post(
        f"{live['url']}{API}/jobs",
        json={  # Table 2's backward step: its one update learns no gait that walks
            "patient_id": live["patients"]["alice"],
            "k0": 1.23,
            "t0": -0.2,
            "slope_deg": 12.0,
            "n_steps": 1,
            "n_rollouts": 2,
            "n_updates": 1,
        },
        headers={"Authorization": f"Bearer {live['tokens']['alice']}"},
    )
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    expect(page.get_by_text(re.compile(rf"^job {job_id}: .*succeeded"))).to_be_visible(
        timeout=SLOW_MS
    )
    fell = re.compile(rf"^job {job_id}: .*its best gait fell: nothing to save")
    expect(page.get_by_text(fell)).to_be_visible(timeout=SLOW_MS)
    expect(page.get_by_role("button", name="Save as profile")).to_be_disabled()
    page.context.close()


def test_a_page_opened_while_a_job_runs_follows_it(live: dict, browser: Browser) -> None:
    auth = {"Authorization": f"Bearer {live['tokens']['alice']}"}
    spec = {"patient_id": live["patients"]["alice"], "k0": 2.0, "t0": 0.1, "n_updates": 20}
    r = httpx.post(f"{live['url']}{API}/jobs", json=spec, headers=auth)
    assert r.status_code == 202, r.text
    job_id = r.json()["id"]
    try:  # 20 updates of 6 episodes: still running when the page has opened
        page = open_page(browser, live["url"], live["tokens"]["alice"])
        expect(page.get_by_text(re.compile(rf"^job {job_id}: "))).to_be_visible(timeout=SLOW_MS)
    finally:
        httpx.post(f"{live['url']}{API}/jobs/{job_id}/cancel", headers=auth)
    expect(page.get_by_text(re.compile(rf"^job {job_id}: .*cancelled"))).to_be_visible(
        timeout=SLOW_MS
    )
    page.context.close()


def test_cost_landscape_is_drawn(live: dict, browser: Browser) -> None:
    page = open_page(browser, live["url"], live["tokens"]["bob"])
    first = wait_for_episode(page)
    steps = slider_thumb(page, "steps N")
    steps.focus()
    for _ in range(5):
        steps.press("ArrowLeft")  # 6 -> 1 step: the 117 cells walk in seconds
    expect(steps).to_have_attribute("aria-valuenow", "1")
    wait_for_episode(page, first)
    page.get_by_text("Cost landscape").click()
    page.get_by_role("button", name="Compute landscape").click()
    caption = page.get_by_text(re.compile(r"^B001: 9 x 13 grid, 1 step on 12 deg"))
    expect(caption).to_be_visible(timeout=SLOW_MS * 2)
    image = page.locator("img").last
    expect(image).to_be_visible()
    assert image.bounding_box()["width"] > 200
    slope = slider_thumb(page, "slope (deg)")
    slope.focus()
    slope.press("ArrowRight")  # another slope: the landscape shown is not for it
    expect(caption).to_contain_text("Computed for other settings", timeout=SLOW_MS)
    page.context.close()


def test_a_job_a_server_stop_interrupted_is_resumed_from_the_page(
    live: dict, browser: Browser
) -> None:
    """The newest interrupted job of the patient is offered, and "Resume job" runs it on."""
    url, token = live["url"], add_user(live["db_url"], "erin", "clinician")
    headers = {"Authorization": f"Bearer {token}"}
    r = httpx.post(f"{url}{API}/patients", headers=headers,
                   json={"code": "E001", "mass_kg": 75, "height_m": 1.75})  # fmt: skip
    assert r.status_code == 201, r.text
    spec = LearnSpec(slope_deg=6.0, n_steps=1, n_rollouts=2, n_updates=2,
                     patient=Patient(75, 1.75))  # fmt: skip
    first: list[dict] = []  # the checkpoint of its first update, as the runner saves it

    def stop_after_first(_event: object) -> None:
        learning.cancel()

    learning = LearningJob(spec, EpisodePool(1), on_checkpoint=first.append,
                           on_update=stop_after_first)  # fmt: skip
    with pytest.raises(Cancelled):
        learning.run()
    with Database(live["db_url"]) as db:  # as a server stop leaves it: one update done
        erin = user_store.get_user_by_name(db, "erin")
        job = job_store.create_job(db, erin, spec, patient_id=r.json()["id"])
        job_store.set_status(db, job.id, "running")
        job_store.append_update(db, job.id, first[0]["history"][-1], first[0])
        job_store.set_status(db, job.id, "interrupted", error=job_store.SERVER_STOPPED)
    page = open_page(browser, url, token)
    job_text = page.get_by_text(re.compile(rf"^job {job.id}: "))
    expect(job_text).to_contain_text("interrupted", timeout=SLOW_MS)
    page.get_by_role("button", name="Resume job").click()
    expect(job_text).to_contain_text("succeeded", timeout=2 * SLOW_MS)
    stored = httpx.get(f"{url}{API}/jobs/{job.id}", headers=headers).json()
    kept = json.loads(json.dumps(first[0]["history"][0]))  # as JSON holds it
    assert stored["status"] == "succeeded" and stored["history"][0] == kept
    curves = drawn_curves(page)  # the update made before the stop is drawn too
    assert all(c["n"] == len(stored["history"]) and c["xmin"] == 0 for c in curves), curves
    expect(page.get_by_role("button", name="Resume job")).to_be_hidden()
    page.context.close()
