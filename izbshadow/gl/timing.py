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

    def __init__(
        self, ctx: moderngl.Context, clock: str, queries: dict[tuple[str, int], moderngl.Query] | None = None
    ) -> None:
        if clock not in ("wall", "gpu"):
            raise ValueError(f"clock must be 'wall' or 'gpu', got {clock!r}")
        self.ctx = ctx
        self.clock = clock
        self._wall: dict[str, float] = {}
        # Time-elapsed queries by (pass name, run within the frame), kept by the caller across
        # frames (moderngl cannot release a query, so they are reused rather than made per frame).
        self._pool = queries if queries is not None else {}
        self._used: list[tuple[str, int]] = []
        if clock == "wall":
            ctx.finish()

    @contextmanager
    def measure(self, name: str) -> Iterator[None]:
        """Time one run of pass ``name``; a pass run several times a frame (once per light
        frustum) reports the sum of its runs."""
        scope = self.ctx.debug_scope(name) if self.ctx.supports_debug_scopes else None
        if scope is not None:
            scope.__enter__()
        try:
            if self.clock == "gpu":
                # One query per run: a query reused within the frame would keep only its last run.
                key = (name, sum(1 for used, _ in self._used if used == name))
                if key not in self._pool:
                    self._pool[key] = self.ctx.query(time=True)
                query = self._pool[key]
                self._used.append(key)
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
        """Milliseconds per pass plus ``"total"`` (their sum)."""
        if self.clock == "gpu":
            out: dict[str, float] = {}
            for key in self._used:
                out[key[0]] = out.get(key[0], 0.0) + self._pool[key].elapsed / 1e6
        else:
            out = dict(self._wall)
        out["total"] = float(sum(out.values()))
        return out
