"""The live view's episodes: the latest requested episode runs, a newer request supersedes it.

Moving a slider asks for a new episode on every change; rather than waiting for the slider to
rest (a debounce delay), the running episode is abandoned at its next control tick and the
newest settings start at once. Frames stream into a ``Track`` while the physics runs, so
playback starts a few milliseconds after the change.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import mujoco

from exogait.models.controller import CONTROL_PERIOD_STEPS
from exogait.models.episode import EpisodeResult, EpisodeSpec, heha_of, run_episode
from exogait.web.playback import Track
from exogait.web.scene import Pose

log = logging.getLogger("exogait.web")


class _Superseded(Exception):
    pass


class EpisodeWorker:
    """One thread per browser session walking the newest requested ``EpisodeSpec``.

    ``on_start(spec, track)`` is called as an episode starts (its track still empty),
    ``on_done(spec, result)`` when it finishes, ``on_error(spec, message)`` if it fails.
    """

    def __init__(
        self,
        on_start: Callable[[EpisodeSpec, Track], None],
        on_done: Callable[[EpisodeSpec, EpisodeResult], None],
        on_error: Callable[[EpisodeSpec, str], None],
    ) -> None:
        self._on_start, self._on_done, self._on_error = on_start, on_done, on_error
        self._cond = threading.Condition()
        self._next: EpisodeSpec | None = None
        self._generation = 0
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="exogait-episodes", daemon=True)
        self._thread.start()

    def request(self, spec: EpisodeSpec) -> None:
        """Walk ``spec`` as soon as possible, abandoning any episode in progress."""
        with self._cond:
            self._next = spec
            self._generation += 1
            self._cond.notify()

    def abandon(self) -> None:
        """Stop the episode in progress and forget a waiting one: the controls describe none."""
        with self._cond:
            self._next = None
            self._generation += 1

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._generation += 1
            self._cond.notify()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._next is None and not self._closed:
                    self._cond.wait()
                if self._closed:
                    return
                spec, self._next = self._next, None
                generation = self._generation
            self._walk(spec, generation)

    def _walk(self, spec: EpisodeSpec, generation: int) -> None:
        heha = heha_of(spec)
        dt = CONTROL_PERIOD_STEPS * heha.model.opt.timestep
        com_adr = heha.sensor_adr["com"]
        force_adr = (heha.sensor_adr["crutch_force_r"], heha.sensor_adr["crutch_force_l"])
        track = Track()
        ticks = 0
        start: list[float] = []

        def on_tick(data: mujoco.MjData) -> None:
            nonlocal ticks
            if self._generation != generation:
                raise _Superseded()
            ticks += 1
            if not start:
                start.append(float(data.time) - dt)
            # The same ticks the episode records, so the finished motion lines up.
            if ticks % spec.record_every_ticks == 0:
                track.add(
                    float(data.time) - start[0],
                    Pose(
                        qpos=data.qpos.copy(),
                        com=data.sensordata[com_adr : com_adr + 3].copy(),
                        crutch_force=(float(data.sensordata[force_adr[0]]),
                                      float(data.sensordata[force_adr[1]])),
                    ),
                )  # fmt: skip

        try:
            self._on_start(spec, track)
            result = run_episode(spec, on_tick=on_tick)
        except _Superseded:
            return
        except Exception as exc:  # shown to the clinician, never a dead session
            log.exception("live episode failed")
            self._on_error(spec, f"{type(exc).__name__}: {exc}")
            return
        if self._generation == generation:
            self._on_done(spec, result)
