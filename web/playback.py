"""Playback of an episode in one browser: a track of frames and a real-time player.

A track fills while its episode is still being simulated (the simulation runs faster than
real time, so playback starts with the first frames, not after the last), then is replaced
by the recorded motion of the finished episode, which also knows each frame's step and phase.
The player shows the frame due at (wall time since start) x speed; at the end it waits a
moment and loops. Pause, speed and seeking by step act on the same clock.
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from exogait.models.episode import EpisodeResult
from exogait.web.scene import Pose

FRAME_PERIOD_S = 0.02
"""The player's tick: 50 poses a second at most, the rate motion is recorded at."""
LOOP_PAUSE_S = 1.0


@dataclass
class Track:
    """The frames of one episode (times from the first step's start, s)."""

    times: list[float] = field(default_factory=list)
    poses: list[Pose] = field(default_factory=list)
    result: EpisodeResult | None = None

    @property
    def complete(self) -> bool:
        return self.result is not None

    def add(self, t: float, pose: Pose) -> None:
        self.times.append(t)
        self.poses.append(pose)

    @classmethod
    def of(cls, result: EpisodeResult) -> Track:
        """The finished episode's recorded motion, frame by frame."""
        track = cls(result=result)
        motion = result.motion
        if motion is not None:
            for i, t in enumerate(motion.t):
                track.add(
                    float(t),
                    Pose(
                        qpos=motion.qpos[i],
                        com=motion.com[i],
                        crutch_force=(float(motion.crutch_force[i, 0]),
                                      float(motion.crutch_force[i, 1])),
                        phase=int(motion.phase[i]),
                        step=int(motion.step[i]),
                    ),
                )  # fmt: skip
        return track

    def frame_at(self, t: float) -> int:
        """Index of the last frame at or before t."""
        return max(0, bisect.bisect_right(self.times, t) - 1)

    def step_start(self, step: int) -> float | None:
        """Time of the first frame of a step (complete tracks only)."""
        for t, pose in zip(self.times, self.poses, strict=True):
            if pose.step == step:
                return t
        return None

    @property
    def duration_s(self) -> float:
        return self.times[-1] if self.times else 0.0


Show = Callable[[Track, int], None]


class Player:
    """Plays tracks at real time on its own thread; ``show(track, frame)`` draws a frame."""

    def __init__(self, show: Show) -> None:
        self._show = show
        self._lock = threading.Lock()
        self._track: Track | None = None
        self._speed = 1.0
        self._paused = False
        self._origin = time.perf_counter()  # wall time at which track time 0 was due
        self._paused_at = 0.0
        self._end_since: float | None = None
        self._shown: tuple[int, int] | None = None
        self._stop = threading.Event()
        self.frames_shown = 0
        self.on_first_frame: Callable[[Track], None] | None = None
        self._thread = threading.Thread(target=self._run, name="exogait-player", daemon=True)
        self._thread.start()

    # -- controls ----------------------------------------------------------------------------

    def play(self, track: Track, at_s: float = 0.0) -> None:
        """Play ``track`` from ``at_s`` (a new episode, or the finished version of the one
        playing: then pass the current time so playback does not jump)."""
        with self._lock:
            self._track = track
            self._set_time(at_s)
            self._end_since = None

    def clear(self) -> None:
        """Stop playing: the scene keeps its last frame (an episode that no longer matches
        the controls must not go on playing as if it did)."""
        with self._lock:
            self._track = None
            self._end_since = None

    def now_s(self) -> float:
        with self._lock:
            return self._time()

    @property
    def track(self) -> Track | None:
        return self._track

    def seek(self, t: float) -> None:
        with self._lock:
            self._set_time(t)
            self._end_since = None

    def set_speed(self, speed: float) -> None:
        with self._lock:
            t = self._time()
            self._speed = speed
            self._set_time(t)

    def set_paused(self, paused: bool) -> None:
        with self._lock:
            if paused and not self._paused:
                self._paused_at = self._time()
            elif not paused and self._paused:
                self._origin = time.perf_counter() - self._paused_at / self._speed
            self._paused = paused

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)

    # -- the clock (caller holds the lock) -----------------------------------------------------

    def _time(self) -> float:
        if self._paused:
            return self._paused_at
        return (time.perf_counter() - self._origin) * self._speed

    def _set_time(self, t: float) -> None:
        if self._paused:
            self._paused_at = t
        self._origin = time.perf_counter() - t / self._speed

    # -- the thread --------------------------------------------------------------------------

    def _due(self) -> tuple[Track, int] | None:
        with self._lock:
            track = self._track
            if track is None or not track.times:
                return None
            t = self._time()
            if track.complete and t > track.duration_s:
                now = time.perf_counter()
                if self._end_since is None:
                    self._end_since = now
                elif now - self._end_since >= LOOP_PAUSE_S and not self._paused:
                    self._set_time(0.0)
                    self._end_since = None
                    t = 0.0
            elif not track.complete and t > track.duration_s:
                # The simulation is behind the clock: hold the clock at the newest frame.
                self._set_time(track.duration_s)
                t = track.duration_s
            return track, track.frame_at(t)

    def _run(self) -> None:
        # A full period's pause after each frame, not a fixed schedule: the pause is what
        # backs off when the cores are busy. Measured (Dec 2026, 5 websocket clients): a
        # fixed 50 Hz schedule sends one client 49 poses a second instead of 44, but five
        # only 24-33 each instead of 34-37: the players then leave viser's sender no time.
        while not self._stop.wait(FRAME_PERIOD_S):
            due = self._due()
            if due is None:
                continue
            track, frame = due
            key = (id(track), frame)
            if key == self._shown:
                continue
            first = self._shown is None or self._shown[0] != id(track)
            self._shown = key
            try:
                self._show(track, frame)
            except Exception:  # a client that went away; its session closes the player
                continue
            self.frames_shown += 1
            if first and self.on_first_frame is not None:
                self.on_first_frame(track)
