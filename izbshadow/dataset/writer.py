"""Write a dataset's files on a background thread while the caller renders the next frame.

Encoding a frame's PNG and EXR and syncing them is CPU and I/O work the GL driver does not
share: on its own thread it runs while the next frame renders (on a GPU, or in the time an
llvmpipe render leaves a core idle) instead of between renders, and the image libraries'
first import (colour-science's is slow) happens while the renderer starts. Frames are
written one at a time, in the order given; a frame's records reach ``done`` (on the caller's
thread) only once all its files are in place, so the index never lists a missing file.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from izbshadow.dataset.frames import RenderedView, write_views
from izbshadow.dataset.spec import DatasetSpec
from izbshadow.dataset.storage import Storage

Records = list[dict[str, Any]]
# Frames handed over and not yet written, at most (each holds its RenderResults): enough to
# ride out a slow write without holding many frames' images.
DEPTH = 2


def _load_encoders() -> None:
    """Import the image writers and run the sRGB encoding once, so the first frame's write
    does not wait for them."""
    import numpy as np

    from izbshadow import image_io

    image_io.linear_to_srgb8(np.zeros((1, 1, 3), np.float32))


class FrameWriter:
    """Writes rendered frames' files on one background thread, at most ``depth`` frames
    behind the caller; calls ``done(records)`` for each written frame, in order, on the
    caller's thread (in :meth:`submit`, :meth:`drain` and on leaving the ``with`` block).

    Leaving the block with an error still waits for the frames already handed over and
    records those that were written, so an interrupted run keeps every finished frame.
    """

    def __init__(
        self, spec: DatasetSpec, storage: Storage, done: Callable[[Records], None], depth: int = DEPTH
    ) -> None:
        self.spec, self.storage, self.done, self.depth = spec, storage, done, depth
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="izbshadow-writer")
        # Its error, if any, comes again from the first write.
        self._pool.submit(_load_encoders)
        self._pending: deque[Future[Records]] = deque()

    def submit(self, index: int, views: list[RenderedView]) -> None:
        """Hand over frame ``index``'s renders; waits while ``depth`` frames are pending."""
        self._pending.append(self._pool.submit(write_views, self.spec, index, views, self.storage))
        while len(self._pending) > self.depth:
            self._finish_oldest()

    def drain(self) -> None:
        """Wait until every frame handed over is written (and recorded)."""
        while self._pending:
            self._finish_oldest()

    def _finish_oldest(self) -> None:
        self.done(self._pending.popleft().result())

    def __enter__(self) -> FrameWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        try:
            if exc_type is None:
                try:
                    self.drain()
                except BaseException:
                    self._record_written()  # the frames after a failed one may be on disk
                    raise
                return
            self._record_written()
        finally:
            self._pool.shutdown(wait=True)

    def _record_written(self) -> None:
        """Already failing: record the pending frames that were written; the first error is
        the one reported."""
        while self._pending:
            future = self._pending.popleft()
            if future.exception() is None:
                self.done(future.result())
