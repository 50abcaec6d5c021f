"""The live view's parts without a browser: streamed episodes, playback, support polygon and
the cost landscape on the real job runner."""

from __future__ import annotations

import threading
import time
from concurrent.futures import CancelledError
from concurrent.futures.process import BrokenProcessPool
from types import SimpleNamespace

import numpy as np
import pytest
from serving import until

from exogait.models.episode import EpisodeSpec, run_episode
from exogait.models.landscape import LandscapeSpec
from exogait.sessions.landscape_cache import LandscapeCache
from exogait.sessions.queue import JobQueue
from exogait.web.background import TabWalk, failure_text
from exogait.web.episodes import EpisodeWorker
from exogait.web.playback import Player, Track
from exogait.web.plots import landscape_image, landscape_title
from exogait.web.scene import Pose, _convex_hull

SHORT = EpisodeSpec(k=1.53, t=0.13, slope_deg=6.0, n_steps=2)


def test_convex_hull_of_feet_and_tips() -> None:
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.2, 0.7]])
    hull = _convex_hull(square)
    assert {tuple(p) for p in hull} == {(0, 0), (1, 0), (1, 1), (0, 1)}
    # Collinear points keep only the ends; fewer than three come back as they are.
    assert len(_convex_hull(np.array([[0, 0], [1, 1], [2, 2]]))) == 2
    assert len(_convex_hull(np.array([[3, 4]]))) == 1


def test_streamed_frames_are_the_recorded_motion() -> None:
    """What playback shows while the physics runs is what the finished episode recorded."""
    started: list[Track] = []
    done: list[tuple[EpisodeSpec, object]] = []
    worker = EpisodeWorker(
        lambda spec, track: started.append(track),
        lambda spec, result: done.append((spec, result)),
        lambda spec, message: pytest.fail(message),
    )
    try:
        worker.request(SHORT)
        until(lambda: done, 60, "the episode did not finish")
    finally:
        worker.close()
    (track,) = started
    spec, result = done[0]
    assert spec == SHORT
    recorded = Track.of(result)
    assert len(track.times) == len(recorded.times) > 50
    np.testing.assert_allclose(track.times, recorded.times, atol=1e-9)
    np.testing.assert_array_equal(
        np.array([p.qpos for p in track.poses]), np.array([p.qpos for p in recorded.poses])
    )
    np.testing.assert_array_equal(
        np.array([p.crutch_force for p in track.poses]),
        np.array([p.crutch_force for p in recorded.poses]),
    )
    assert [p.step for p in recorded.poses][0] == 0 and recorded.poses[-1].step == 1
    assert recorded.step_start(1) is not None and recorded.step_start(1) > 0


def test_a_newer_request_supersedes_the_running_episode() -> None:
    done: list[EpisodeSpec] = []
    started: list[EpisodeSpec] = []
    long = EpisodeSpec(k=1.53, t=0.13, slope_deg=12.0, n_steps=10)
    newest = EpisodeSpec(k=1.6, t=0.13, slope_deg=12.0, n_steps=1)
    worker = EpisodeWorker(
        lambda spec, track: started.append(spec),
        lambda spec, result: done.append(spec),
        lambda spec, message: pytest.fail(message),
    )
    try:
        worker.request(long)
        until(lambda: started, 60, "the episode did not start")
        worker.request(newest)
        until(lambda: done, 60, "the episode did not finish")
        time.sleep(0.2)
    finally:
        worker.close()
    assert done == [newest]  # the 10-step episode was abandoned, never reported
    assert started == [long, newest]


def test_player_plays_in_order_loops_and_pauses() -> None:
    result = run_episode(EpisodeSpec(k=1.53, t=0.13, slope_deg=0.0, n_steps=1))
    track = Track.of(result)
    shown: list[int] = []
    lock = threading.Lock()

    def show(t: Track, frame: int) -> None:
        with lock:
            shown.append(frame)

    player = Player(show)
    try:
        player.set_speed(4.0)  # the 1-step episode in well under a second
        player.play(track)
        last = len(track.times) - 1
        until(lambda: last in shown, 30, "the last frame was not shown")
        with lock:
            first_pass = list(shown)
        # In order, starting within the first player tick (4 frames at 4x speed).
        assert first_pass == sorted(first_pass) and first_pass[0] <= 4
        until(lambda: shown[-1] < last, 30, "playback did not loop")  # looped back to the start
        player.set_paused(True)
        time.sleep(0.1)
        with lock:
            count = len(shown)
        time.sleep(0.3)
        assert len(shown) == count  # nothing new while paused
        player.set_paused(False)
        until(lambda: len(shown) > count, 30, "playback did not resume")
        t1 = track.step_start(0)
        assert t1 == pytest.approx(track.times[0])
    finally:
        player.close()


def test_player_waits_for_frames_still_being_simulated() -> None:
    track = Track()
    shown: list[int] = []
    player = Player(lambda t, frame: shown.append(frame))
    pose = Pose(qpos=np.zeros(3), com=np.zeros(3), crutch_force=(0.0, 0.0))
    try:
        track.add(0.0, pose)
        player.play(track)
        until(lambda: shown == [0], 60, "the first frame was not shown")
        time.sleep(0.2)  # the clock passed the newest frame: it holds, no loop, no error
        track.add(0.02, pose)
        until(lambda: shown == [0, 1], 60, "the new frame was not shown")
    finally:
        player.close()


class _NoStore:
    def started(self, job_id: int) -> None: ...

    def updated(self, job_id: int, update: dict, checkpoint: dict) -> None: ...

    def finished(self, job_id: int, status: str, result, error) -> None: ...

    def stored_end(self, job_id: int) -> dict: ...


@pytest.mark.slow
def test_landscape_walks_every_cell_on_the_job_runner_and_is_cached() -> None:
    jobs = JobQueue(_NoStore(), workers=1)
    try:
        cache = LandscapeCache(jobs.walk)
        spec = LandscapeSpec(
            EpisodeSpec(k=9.0, t=9.0, slope_deg=6.0, n_steps=1, fixed_step_m=0.2),
            ks=(1.0, 2.0),
            ts=(-0.3, 0.1),
        )
        # k, t, the fixed step and recording of the base are not the grid's.
        assert spec.base.fixed_step_m is None and not spec.base.record
        progress: list[tuple[int, int]] = []
        land = cache.get(spec, lambda done, total: progress.append((done, total)))
        assert progress[-1] == (4, 4)
        assert land.cost.shape == land.m.shape == (2, 2)
        for i, t in enumerate(spec.ts):
            for j, k in enumerate(spec.ks):
                direct = run_episode(EpisodeSpec(k=k, t=t, slope_deg=6.0, n_steps=1, record=False))
                assert land.cost[i, j] == direct.cost and land.m[i, j] == direct.m
        # t = -0.3 is a backward step: it does not walk; t = 0.1 does.
        assert not land.completed[0].any() and land.completed[1].all()
        assert cache.get(spec) is land and cache.cached(spec) is land
        assert landscape_title(spec) == "cost, 1 step on 6 deg (grey: fell, darker grey: costlier)"
        picture = landscape_image(land, [(1.2, 0.0), (1.5, 0.1)], (2.0, 0.1), best=(1.5, 0.1))
        assert picture.shape == (440, 560, 3) and picture.dtype == np.uint8
        # A computation that fails (its caller gave up) is not cached and leaves nothing held.
        other = LandscapeSpec(spec.base, ks=(1.0, 1.5), ts=(0.0, 0.1))

        def give_up(done: int, total: int) -> None:
            raise RuntimeError("the page closed")

        with pytest.raises(RuntimeError, match="page closed"):
            cache.get(other, give_up)
        assert cache.cached(other) is None and not cache._busy
        assert cache.get(other).cost.shape == (2, 2)
        with pytest.raises(ValueError, match="at least 2"):
            LandscapeSpec(spec.base, ks=(1.0,))
    finally:
        jobs.close()


class _CountingQueue(JobQueue):
    """The real job queue, counting the episodes it walks for landscapes."""

    walked = 0

    def walk(self, specs):
        self.walked += len(specs)
        return super().walk(specs)


@pytest.mark.slow
def test_a_landscape_is_kept_in_the_database_for_the_same_science(
    db, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After a restart (a new cache on the same database) a landscape is read, not walked;
    under another version of the science it is walked afresh."""
    import exogait.sessions.landscape_cache as landscape_module

    spec = LandscapeSpec(EpisodeSpec(slope_deg=6.0, n_steps=1), ks=(1.0, 2.0), ts=(-0.3, 0.1))
    jobs = _CountingQueue(_NoStore(), workers=1)
    try:
        first = LandscapeCache(jobs.walk, db).get(spec)
        assert jobs.walked == 4
        again = LandscapeCache(jobs.walk, db).get(spec)  # the server restarted
        assert jobs.walked == 4
        assert np.array_equal(again.cost, first.cost) and np.array_equal(again.m, first.m)
        assert again.m.dtype.kind == "i" and again.spec == spec
        stamp = landscape_module.science_stamp()
        monkeypatch.setattr(landscape_module, "science_stamp", lambda: stamp + " (changed)")
        LandscapeCache(jobs.walk, db).get(spec)
        assert jobs.walked == 8
    finally:
        jobs.close()


def test_proxy_answers_503_when_the_live_view_is_unreachable(tmp_path) -> None:
    """A signed-in page request while viser's server is down is a clear 503, not a 500."""
    import httpx

    from exogait.server.bench.web import InProcessServer, signed_in_cookie
    from exogait.sessions import open_database
    from exogait.sessions import users as user_store

    db_url = f"sqlite:///{tmp_path / 'db.sqlite3'}"
    db = open_database(db_url)
    _, token = user_store.create_user(db, "ana", "clinician")
    db.close()
    server = InProcessServer(db_url)
    try:
        cookie = signed_in_cookie(server.url, token)
        with httpx.Client(base_url=server.url, headers={"Cookie": cookie}) as client:
            assert client.get("/live/").status_code == 200
            server.app.state.exogait.live.server.stop()
            response = client.get("/live/")
        assert response.status_code == 503
        assert response.text == "the live view is not reachable"
    finally:
        server.close()


def test_a_tab_walks_one_check_or_landscape_at_a_time() -> None:
    """A second walk is refused until the first ends, its button disabled meanwhile, and
    given back when the walk ends (after ``on_end``, which sees it ended), also when it
    raised; a closed tab's walk ends without a word."""
    button = SimpleNamespace(disabled=False)
    ended: list[bool] = []
    walk = TabWalk(button, "check", on_end=lambda: ended.append(walk.walking or button.disabled))
    release, ran = threading.Event(), []

    def blocked() -> None:
        release.wait(30)
        ran.append("first")

    assert walk.start(lambda: ran.append("prepared"), blocked)
    assert walk.walking and button.disabled
    assert not walk.start(lambda: ran.append("prepared again"), lambda: ran.append("second"))
    release.set()
    until(lambda: not walk.walking, 30, what="the walk ending")
    until(lambda: ended == [True], 30, what="on_end: the walk ended, the button not back yet")
    assert ran == ["prepared", "first"] and not button.disabled

    def fails() -> None:
        raise RuntimeError("boom")

    assert walk.start(lambda: None, fails)  # the last one ended: a new one may start
    until(lambda: len(ended) == 2, 30, what="on_end after a walk that raised")
    assert not walk.walking and not button.disabled

    def bad_prepare() -> None:
        raise ValueError("no state")

    with pytest.raises(ValueError):
        walk.start(bad_prepare, lambda: ran.append("never"))
    assert not walk.walking and not button.disabled and "never" not in ran
    assert len(ended) == 2  # nothing walked, nothing ended
    closed = TabWalk(button, "check", on_end=lambda: ended.append(True), closed=lambda: True)
    assert closed.start(lambda: None, fails)
    until(lambda: not closed.walking, 30, what="the closed tab's walk ending")
    assert len(ended) == 2  # no word to a tab that is gone


def test_a_failed_walk_says_what_happened_in_words() -> None:
    assert failure_text(RuntimeError("database away")) == "database away"
    assert "worker process died" in failure_text(BrokenProcessPool("terminated abruptly"))
    assert "stopping" in failure_text(CancelledError())
    assert failure_text(KeyError()) == "KeyError"
