"""Viewport denoising on a background thread, so that view_draw never waits for it.

The session submits each newer published image; the worker denoises only the newest one
waiting (an image replaced before the worker reached it is dropped, never denoised) and only if
it still belongs to the current job, so no frame is denoised twice and no stale frame after an
edit. view_draw shows the newest denoised image of the current job, else the raw one.

Denoising a large view takes as long as several passes and uses every core, so within one job
the worker rests as long as its last denoise took (at most half the CPU goes to denoising); the
first image of a new job (after an edit or a view change) is denoised at once.
"""
from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from . import denoise

if TYPE_CHECKING:
    import numpy as np

    from .viewport import Frame


@dataclass(frozen=True)
class DenoiseOptions:
    input_passes: str = 'RGB_ALBEDO_NORMAL'
    prefilter: str = 'ACCURATE'
    quality: str = 'HIGH'
    start_sample: int = 1
    threads: int = 0

    @property
    def aux(self) -> bool:
        return self.input_passes != 'RGB'


class DenoisedFrame:
    """A Frame whose pixels were denoised (same fields; `denoised` distinguishes it when drawn)."""
    denoised = True

    def __init__(self, frame: Frame, pixels: np.ndarray) -> None:
        self.width, self.height = frame.width, frame.height
        self.version, self.samples, self.preview, self.job = frame.version, frame.samples, False, frame.job
        self.pixels = pixels


class ViewportDenoiser:
    def __init__(self) -> None:
        self._cv = threading.Condition()
        self._pending: tuple[Frame, DenoiseOptions] | None = None  # (frame, options): the newest image waiting
        self._job: int | None = None  # only images of this job are denoised or shown
        self._result: DenoisedFrame | None = None  # newest DenoisedFrame of the current job
        self._busy = False
        self._stop = False
        self._submitted = 0       # version of the newest image handed over
        self._rest_until = 0.0    # perf_counter() before which the same job's next image waits
        self._last_job: int | None = None  # job of the last image denoised
        self.error: str | None = None  # a DenoiseError's message: denoising stays off until reset()
        # versions denoised, in order (tests)
        self.denoised_versions: collections.deque[int] = collections.deque(maxlen=256)
        self._thread = threading.Thread(target=self._run, name="vxpg-viewport-denoise", daemon=True)
        self._thread.start()

    def set_job(self, job: int) -> None:
        """A new job started: forget waiting and finished images of older jobs."""
        with self._cv:
            if job != self._job:
                self._job, self._pending, self._result, self._submitted = job, None, None, 0

    def reset_error(self) -> None:
        with self._cv:
            self.error = None

    def submit(self, frame: Frame | None, options: DenoiseOptions) -> bool:
        """Hand over `frame` if it is newer than the last one; the worker takes the newest."""
        if frame is None or frame.preview or frame.samples < max(1, options.start_sample) or self.error:
            return False
        with self._cv:
            if frame.job != self._job or frame.version <= self._submitted:
                return False
            self._pending, self._submitted = (frame, options), frame.version
            self._cv.notify()
        return True

    def result(self) -> DenoisedFrame | None:
        with self._cv:
            return self._result

    def busy(self) -> bool:
        with self._cv:
            return self._busy or self._pending is not None

    def free(self) -> None:
        with self._cv:
            self._stop = True
            self._pending = None
            self._cv.notify()
        self._thread.join(timeout=30)

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._stop:
                    if self._pending is None:
                        self._cv.wait()
                        continue
                    rest = self._rest_until - time.perf_counter()
                    if self._pending[0].job != self._last_job or rest <= 0:
                        break
                    self._cv.wait(rest)
                if self._stop:
                    return
                (frame, opt), self._pending = self._pending, None
                if frame.job != self._job:
                    continue
                self._busy = True
            t0 = time.perf_counter()
            try:
                px = denoise.denoise_passes({"Combined": frame.pixels, "Denoising Albedo": frame.albedo,
                                             "Denoising Normal": frame.normal}, opt.input_passes, opt.prefilter,
                                            opt.quality, opt.threads)
                out, err = DenoisedFrame(frame, px), None
            except denoise.DenoiseError as e:
                out, err = None, str(e)
            except Exception as e:  # never let the worker die: the viewport would freeze on raw frames
                out, err = None, f"denoising failed: {e}"
            with self._cv:
                self._busy = False
                now = time.perf_counter()
                self._rest_until, self._last_job = now + (now - t0), frame.job
                if err is not None:
                    self.error = err
                elif frame.job == self._job:
                    self.denoised_versions.append(frame.version)
                    if self._result is None or frame.version > self._result.version:
                        self._result = out
