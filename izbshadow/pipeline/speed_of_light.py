"""The speed-of-light measurement (paper Table 2): frames rendered as usual, one more frame
with every test of its walk recorded, then exactly those tests one per thread."""

from __future__ import annotations

from typing import Any

import numpy as np

from izbshadow.camera import Camera
from izbshadow.errors import IzbLimitError, IzbValueError
from izbshadow.pipeline.layout import TEST_RECORD_BYTES, TEST_RECORD_HEADER_BYTES
from izbshadow.pipeline.passes.speed_of_light import check_scene_fits, speed_of_light_summary
from izbshadow.pipeline.pipeline import Pipeline
from izbshadow.pipeline.plan import FramePlan
from izbshadow.scene import Scene


def measure_speed_of_light(
    pipeline: Pipeline, plan: FramePlan, scene: Scene, camera: Camera, repeats: int
) -> dict[str, Any]:
    """See :meth:`izbshadow.ShadowRenderer.speed_of_light`; the plan's clock is resolved
    already, and the caller makes the context current."""
    settings = plan.settings
    if settings.method != "izb":
        raise IzbValueError("speed_of_light measures the IZB; use method='izb'")
    if plan.bands is not None:
        raise IzbLimitError(
            f"speed_of_light records one whole {plan.width}x{plan.height} frame, which passes this "
            "GL's storage-block limit (render() would split it into bands); lower width/height"
        )
    max_block = pipeline.limits.max_block_bytes
    check_scene_fits(scene, max_block)
    frames = [pipeline.render(plan, scene, camera) for _ in range(max(1, repeats) + 1)][1:]
    raster_ms = float(np.median([f.timings_ms.get("light_raster", 0.0) for f in frames]))
    walk_tests = frames[-1].counters["visibility_tests"]
    most = (max_block - TEST_RECORD_HEADER_BYTES) // TEST_RECORD_BYTES  # one storage block
    capacity = min(int(walk_tests * 1.1) + 1024, most)
    sol = pipeline.speed_of_light_pass
    frame = pipeline.frame(plan, scene, camera)
    frame.record = sol.record_buffer(capacity)
    pipeline.fixed.clear_counters()
    pipeline.run_passes(frame, pipeline.timer("wall"))
    listed = sol.recorded()
    recorded = min(listed, capacity)
    walk_masks = np.frombuffer(frame.screen.occluded.read(), np.uint32)
    sol_times = []
    for _ in range(max(1, repeats)):
        frame.screen.occluded.clear()
        timer = pipeline.timer(settings.clock)
        sol.replay(frame, recorded, timer)
        sol_times.append(timer.results()[sol.name])
    sol_masks = np.frombuffer(frame.screen.occluded.read(), np.uint32)
    # The same tests with the same mask update must give the same masks.
    mismatches = int(np.count_nonzero(walk_masks != sol_masks)) if recorded == listed else None
    return speed_of_light_summary(
        walk_tests, raster_ms, recorded, listed, float(np.median(sol_times)), settings.clock, mismatches
    )
