"""Per-pass timing: wall clock after ``ctx.finish()``, or GL timer queries where they are real."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

import moderngl


class PassTimer:
    """Collects milliseconds per named pass.

    ``clock="wall"`` brackets each pass with ``ctx.finish()`` and ``time.perf_counter()``;
    ``clock="gpu"`` uses a GL time-elapsed query per pass (resolved at :meth:`results`).
    """

    def __init__(self, ctx: moderngl.Context, clock: str) -> None:
        if clock not in ("wall", "gpu"):
            raise ValueError(f"clock must be 'wall' or 'gpu', got {clock!r}")
        self.ctx = ctx
        self.clock = clock
        self._wall: dict[str, float] = {}
        self._queries: dict[str, moderngl.Query] = {}
        if clock == "wall":
            ctx.finish()

    @contextmanager
    def measure(self, name: str) -> Iterator[None]:
        scope = self.ctx.debug_scope(name) if self.ctx.supports_debug_scopes else None
        if scope is not None:
            scope.__enter__()
        try:
            if self.clock == "gpu":
                query = self._queries.setdefault(name, self.ctx.query(time=True))
                with query:
                    yield
            else:
                start = time.perf_counter()
                yield
                self.ctx.finish()
                self._wall[name] = self._wall.get(name, 0.0) + (time.perf_counter() - start) * 1e3
        finally:
            if scope is not None:
                scope.__exit__(None, None, None)

    def results(self) -> dict[str, float]:
        """Milliseconds per pass plus ``"total"`` (their sum); releases any queries."""
        if self.clock == "gpu":
            out = {name: q.elapsed / 1e6 for name, q in self._queries.items()}
            for q in self._queries.values():
                q.release()
            self._queries.clear()
        else:
            out = dict(self._wall)
        out["total"] = float(sum(out.values()))
        return out
