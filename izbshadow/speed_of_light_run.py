"""ShadowRenderer.speed_of_light's body: one recorded frame, then its tests one per thread.

Kept apart from renderer.py, which holds the chain of passes; this module drives that chain
once more with a recording buffer (izbshadow.passes.speed_of_light) and times the replay.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .bands import band_rows
from .errors import IzbLimitError, IzbValueError
from .passes.speed_of_light import check_scene_fits, speed_of_light_summary
from .timing import PassTimer

if TYPE_CHECKING:
    from .camera import Camera
    from .lights import Light
    from .renderer import ShadowRenderer
    from .scene import Scene
    from .settings import Settings


def measure_speed_of_light(
    renderer: ShadowRenderer,
    scene: Scene,
    camera: Camera,
    light: Light,
    settings: Settings,
    repeats: int,
) -> dict[str, Any]:
    """See :meth:`ShadowRenderer.speed_of_light`; ``settings`` are checked and sized already."""
    if settings.method != "izb":
        raise IzbValueError("speed_of_light measures the IZB; use method='izb'")
    limits = renderer._limits
    width, height = renderer.width, renderer.height
    if band_rows(limits, width, height, settings, light) < height:
        raise IzbLimitError(
            f"speed_of_light records one whole {width}x{height} frame, which passes this "
            "GL's storage-block limit (render() would split it into bands); lower width/height"
        )
    max_block = int(limits["max_ssbo_block_size"])
    check_scene_fits(scene, max_block)
    frames = [renderer.render(scene, camera, light, settings) for _ in range(max(1, repeats) + 1)][1:]
    raster_ms = float(np.median([f.timings_ms.get("light_raster", 0.0) for f in frames]))
    walk_tests = frames[-1].counters["visibility_tests"]
    capacity = min(int(walk_tests * 1.1) + 1024, max_block // 8 - 1)
    renderer._alive()
    ctx, sol, queries = renderer.ctx, renderer.sol, renderer._timer_queries
    with ctx:
        caller_fbo = ctx.fbo
        try:
            frame = renderer._frame(scene, camera, light, settings)
            record = sol.record_buffer(capacity)
            renderer.buffers.clear_counters()
            renderer._run_passes(frame, PassTimer(ctx, "wall", queries), record)
            listed = sol.recorded()
            recorded = min(listed, capacity)
            walk_masks = np.frombuffer(frame.screen.occluded.read(), np.uint32)
            sol_times = []
            for _ in range(max(1, repeats)):
                frame.screen.occluded.clear()
                timer = PassTimer(ctx, settings.clock, queries)
                sol.execute(frame, recorded, renderer.light_raster, timer)
                sol_times.append(timer.results()[sol.name])
            sol_masks = np.frombuffer(frame.screen.occluded.read(), np.uint32)
        finally:
            (caller_fbo or renderer._parking_fbo).use()
    # The same tests with the same mask update must give the same masks.
    mismatches = int(np.count_nonzero(walk_masks != sol_masks)) if recorded == listed else None
    return speed_of_light_summary(
        walk_tests, raster_ms, recorded, listed, float(np.median(sol_times)), settings.clock, mismatches
    )
