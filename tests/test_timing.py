"""PassTimer: a pass run once per light frustum reports the sum of its runs, on either clock."""

from __future__ import annotations

import itertools

from izbshadow.gl.timing import PassTimer


class FakeQuery:
    """A time-elapsed query whose every use takes the next of ``durations_ns``."""

    def __init__(self, durations_ns: itertools.count) -> None:
        self._durations = durations_ns
        self.elapsed = 0

    def __enter__(self) -> FakeQuery:
        return self

    def __exit__(self, *exc: object) -> None:
        self.elapsed = next(self._durations)


class FakeContext:
    supports_debug_scopes = False

    def __init__(self) -> None:
        self.durations = itertools.count(1_000_000, 1_000_000)  # 1 ms, 2 ms, 3 ms, ...
        self.made = 0

    def query(self, time: bool) -> FakeQuery:
        assert time
        self.made += 1
        return FakeQuery(self.durations)

    def finish(self) -> None:
        """Nothing runs on this context, so nothing to wait for."""


def run_frame(timer: PassTimer) -> dict[str, float]:
    with timer.measure("bounds"):
        ...  # the pass's work would run here
    for _ in range(4):  # one light raster per cascade
        with timer.measure("light_raster"):
            ...
    return timer.results()


def test_gpu_clock_sums_every_run_of_a_pass() -> None:
    ctx = FakeContext()
    pool: dict = {}
    first = run_frame(PassTimer(ctx, "gpu", pool))  # type: ignore[arg-type]
    assert first["bounds"] == 1.0
    assert first["light_raster"] == 2.0 + 3.0 + 4.0 + 5.0
    assert first["total"] == 15.0
    # The next frame reuses the five queries instead of making new ones.
    second = run_frame(PassTimer(ctx, "gpu", pool))  # type: ignore[arg-type]
    assert ctx.made == 5
    assert second["light_raster"] == 7.0 + 8.0 + 9.0 + 10.0


def test_wall_clock_sums_every_run_of_a_pass() -> None:
    times = run_frame(PassTimer(FakeContext(), "wall"))  # type: ignore[arg-type]
    assert set(times) == {"bounds", "light_raster", "total"}
    assert times["total"] >= times["light_raster"] >= 0.0
