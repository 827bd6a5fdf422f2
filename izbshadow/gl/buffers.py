"""A GL buffer kept from frame to frame and made again only when a frame needs a size it
does not have."""

from __future__ import annotations

import moderngl


class ReusedBuffer:
    """One buffer and its owner's rule for when to remake it; :meth:`release` gives it back."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.buffer: moderngl.Buffer | None = None

    def at_least(self, nbytes: int) -> moderngl.Buffer:
        """The buffer, made again when it holds fewer than ``nbytes``."""
        if self.buffer is None or self.buffer.size < nbytes:
            return self._remake(nbytes)
        return self.buffer

    def exactly(self, nbytes: int) -> moderngl.Buffer:
        """The buffer, made again unless it holds exactly ``nbytes``."""
        if self.buffer is None or self.buffer.size != nbytes:
            return self._remake(nbytes)
        return self.buffer

    def held(self) -> moderngl.Buffer:
        """The buffer as last made (an error before the first)."""
        if self.buffer is None:
            raise RuntimeError("ReusedBuffer.held() before the buffer was first made")
        return self.buffer

    @property
    def nbytes(self) -> int:
        return self.buffer.size if self.buffer is not None else 0

    def _remake(self, nbytes: int) -> moderngl.Buffer:
        self.release()
        self.buffer = self.ctx.buffer(reserve=nbytes)
        return self.buffer

    def release(self) -> None:
        if self.buffer is not None:
            self.buffer.release()
            self.buffer = None
