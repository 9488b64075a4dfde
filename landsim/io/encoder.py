"""JPEG encoding of camera images for a recording, on a background thread, so
that encoding overlaps the simulation (:class:`ImageEncoder`).
"""

from __future__ import annotations

import queue
import threading

import numpy as np
import rerun as rr

from landsim.io.scene import TIMELINE

__all__ = ["ImageEncoder"]



class ImageEncoder:
    """JPEG-encodes camera images and logs them on one background thread, so
    that the encoding (OpenCV releases the GIL) overlaps the simulation.

    Images wait in a short queue (``put`` blocks when it is full, which bounds
    the memory held); each is logged at its own sim time. An error in the
    thread is raised by the next ``put`` or by ``finish``.
    """

    QUEUE_LENGTH = 4

    def __init__(self, rec: rr.RecordingStream, *, jpeg_quality: int | None):
        self._rec = rec
        self._quality = jpeg_quality
        self._queue: queue.Queue = queue.Queue(maxsize=self.QUEUE_LENGTH)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="landsim-record-images", daemon=True)
        self._thread.start()

    def put(self, t_s: float, image: np.ndarray) -> None:
        self._raise_error()
        self._queue.put((t_s, image))

    def finish(self) -> None:
        """Log every queued image, stop the thread; re-raise its error, if any."""
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()
        self._raise_error()

    def _raise_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise RuntimeError(f"logging a camera image failed: {type(error).__name__}: {error}") from error

    def _run(self) -> None:
        import cv2

        while (item := self._queue.get()) is not None:
            if self._error is not None:
                continue  # drain after a failure
            t_s, image = item
            try:
                self._rec.set_time(TIMELINE, duration=t_s)  # this thread's own time context
                if self._quality is None:
                    self._rec.log("world/camera/image", rr.Image(image, color_model="RGB"))
                    continue
                ok, jpeg = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR),
                                        [cv2.IMWRITE_JPEG_QUALITY, self._quality])
                if not ok:
                    raise RuntimeError("OpenCV could not encode the image as JPEG")
                self._rec.log("world/camera/image", rr.EncodedImage(contents=jpeg.tobytes(), media_type="image/jpeg"))
            except BaseException as exc:  # reported to the main thread
                self._error = exc
        self._rec.flush()


