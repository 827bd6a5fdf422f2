"""The GL side of ``Settings(method="rays")``, the ray-traced peer of the IZB: the pipeline's
G-buffer and sample passes, the surface read back for a caller to cast shadow rays from, and
the caller's masks shaded by the pipeline's own shade pass.

The rays themselves are cast by the user surface that registers the method
(:mod:`izbshadow.rays`, over Embree): this layer knows nothing of how. Each frame runs

1. ``gbuffer``: the G-buffer pass, then the IZB's sample pass without its lists (the pixel
   kinds: surface, and valid where it faces the light and lies inside a spot cone);
2. ``rays``: the surface read back (:class:`Surface`) and handed to the caster, which
   returns the (H, W) uint32 visibility masks;
3. ``shade``: the masks written where the IZB's light-space pass leaves its occlusion masks,
   and the shade pass run over them, so ``color`` is shaded exactly as the IZB's is;

and reads its results back as an IZB frame's are. An image too large for one storage block
renders in bands (:mod:`izbshadow.pipeline.bands`): the surface of every band first, then the
rays over the whole image, then each band again to shade it.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from izbshadow.camera import Camera
from izbshadow.errors import IzbError, IzbValueError
from izbshadow.gl.timing import PassTimer
from izbshadow.lights import Light
from izbshadow.pipeline.bands import stitch
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.passes.bounds import frustum_uniforms
from izbshadow.pipeline.pipeline import Pipeline
from izbshadow.pipeline.plan import Band, FramePlan, band_rows, band_windows
from izbshadow.pipeline.readback import assemble_result, read_counters
from izbshadow.result import RenderResult
from izbshadow.scene import Scene
from izbshadow.settings import Settings

METHOD = "rays"
#: Counters only the IZB's lists and light-space pass do work for: 0 for rays.
IZB_ONLY_COUNTERS = (
    "izb_nodes",
    "light_fragments",
    "nodes_removed",
    "mask_updates",
    "max_list_length",
    "overflow",
    "coarse_footprints",
    "light_triangles",
    "light_resolution",
)
# encode.glsl's SAMPLE_VALID: a surface facing the light, its visibility computed.
_SAMPLE_VALID = 2.0


@dataclass(frozen=True)
class Surface:
    """The surface a frame's shadow rays start from, row 0 = top: what
    :func:`izbshadow.reference.ray_origins` and ``sample_origins`` read of a RenderResult.

    ``position_local`` and ``normal`` are (H, W, 3) float32 (NaN where background), ``valid``
    (H, W) bool; ``view``, ``proj`` and ``origin`` as in :class:`RenderResult`.
    """

    position_local: np.ndarray
    normal: np.ndarray
    valid: np.ndarray
    view: np.ndarray
    proj: np.ndarray
    origin: np.ndarray
    settings: Settings


#: Casts a frame's shadow rays: the surface in; the (H, W) uint32 visibility masks (bit i set
#: = sample i lit; pixels that are not valid fully lit) and the number of rays cast out.
CastRays = Callable[[Surface], tuple[np.ndarray, int]]


def plan_rays(pipeline: Pipeline, width: int, height: int, settings: Settings, light: Light) -> FramePlan:
    """The plan of a rays frame: the IZB's (bands where the image's buffers pass a storage
    block), with no light-space pass to cap."""
    if settings.method != METHOD:
        raise IzbValueError(f"plan_rays plans method={METHOD!r} frames, got {settings.method!r}")
    settings = settings.for_image(width, height, pipeline.device_class)
    rows = band_rows(pipeline.limits, width, height, settings, light)
    bands = None if rows >= height else tuple(band_windows(height, rows))
    return FramePlan(settings, light, width, height, bands, None)


def render_rays(
    pipeline: Pipeline, plan: FramePlan, scene: Scene, camera: Camera, cast: CastRays
) -> RenderResult:
    """Render a rays frame (see the module's docstring); the caller makes the context current.

    ``timings_ms``: ``gbuffer`` (with the sample pass), ``rays`` (wall clock: the surface's
    readback and ``cast``), ``shade``, their sum ``total``, and ``readback``. ``counters``:
    ``visibility_tests`` = the rays cast; the IZB-only ones (:data:`IZB_ONLY_COUNTERS`) 0.
    """
    windows: tuple[Band | None, ...] = plan.bands if plan.bands is not None else (None,)
    clock = pipeline.clock(plan.settings)
    timers: list[PassTimer] = []
    parts: list[Surface] = []
    read_seconds = 0.0
    for band in windows:
        frame = pipeline.frame(plan, scene, camera, band)
        timers.append(pipeline.timer(clock))
        surface_pass(pipeline, frame, timers[-1])
        start = time.perf_counter()
        parts.append(read_surface(pipeline, frame))
        read_seconds += time.perf_counter() - start
    start = time.perf_counter()
    surface = _stacked(parts, plan.height)
    mask, rays = cast(surface)
    rays_ms = (time.perf_counter() - start + read_seconds) * 1e3
    if mask.shape != surface.valid.shape or mask.dtype != np.uint32:
        raise IzbError(
            f"the rays' masks must be {surface.valid.shape} uint32, got {mask.shape} {mask.dtype}; "
            "please report this bug"
        )
    # The bands share one set of screen targets, which hold the last band's surface: shade
    # that band first, then the others over their surfaces drawn again.
    last = len(windows) - 1
    results: dict[int, RenderResult] = {}
    for index in (last, *range(last)):  # ``frame`` is the last band's
        band, timer = windows[index], timers[index]
        if index != last:
            frame = pipeline.frame(plan, scene, camera, band)
            surface_pass(pipeline, frame, timer)
        first = band[0] if band is not None else 0
        shade_masks(pipeline, frame, mask[first : first + frame.height], timer)
        timings = timer.results()
        counters = read_counters(pipeline.fixed.counters)
        results[index] = assemble_result(frame, counters, timings, clock, pipeline.staging)
        error = pipeline.ctx.error
        if error != "GL_NO_ERROR":
            raise IzbError(f"OpenGL reported {error} during a rays render; please report this bug")
    ordered = [results[index] for index in range(len(windows))]
    result = ordered[0] if plan.bands is None else stitch(ordered, plan.height)
    if plan.bands is not None:
        result.extra["bands"] = list(plan.bands)
    result.counters.update({name: 0 for name in IZB_ONLY_COUNTERS})
    result.counters["visibility_tests"] = int(rays)
    result.timings_ms["rays"] = rays_ms
    result.timings_ms["total"] += rays_ms
    return result


def surface_pass(pipeline: Pipeline, frame: Frame, timer: PassTimer) -> None:
    """The G-buffer and the sample pass without lists (pixel kinds, counters)."""
    pipeline.fixed.clear_counters()
    frame.uniforms.update(frustum_uniforms(None))
    frame.uniforms["u_light_res"] = frame.light_resolution
    with timer.measure("gbuffer"):
        pipeline.gbuffer.execute(frame)
        pipeline.gbuffer.write_normals(frame)  # read back before the shade pass runs
        pipeline.build_izb.execute(frame)  # no lists: method != "izb"


def read_surface(pipeline: Pipeline, frame: Frame) -> Surface:
    """The frame's surface on the host (the rows of its band)."""
    screen = frame.screen
    staging = pipeline.staging
    # Position and normal share one staging buffer: copy each out.
    position = np.array(staging.read(screen.position, 4, np.float32)[..., :3])
    normal = np.array(staging.read(screen.normal, 4, np.float32)[..., :3])
    kinds = np.frombuffer(screen.samples.read(), np.float32).reshape(frame.height, frame.width, 4)
    valid = kinds[::-1, :, 3] == _SAMPLE_VALID
    return Surface(
        position,
        normal,
        valid,
        frame.view,
        frame.proj,
        np.array(frame.scene.origin, np.float64),
        frame.settings,
    )


def _stacked(parts: list[Surface], height: int) -> Surface:
    """One surface of ``height`` rows from its bands', top first."""
    if len(parts) == 1:
        return parts[0]
    first = parts[0]

    def stack(name: str) -> np.ndarray:
        return np.concatenate([getattr(p, name) for p in parts], axis=0)[:height]

    return Surface(
        stack("position_local"),
        stack("normal"),
        stack("valid"),
        first.view,
        first.proj,
        first.origin,
        first.settings,
    )


def shade_masks(pipeline: Pipeline, frame: Frame, mask: np.ndarray, timer: PassTimer) -> None:
    """Shade the frame with its (rows, W) masks (row 0 = top): the shade pass reads the
    occlusion masks the IZB's light-space pass leaves (one uint32 per pixel, GL rows
    bottom-up), lit where a bit is clear."""
    rows = frame.height
    occluded = np.zeros((rows, frame.width), np.uint32)  # a last band past the image: lit
    occluded[: len(mask)] = ~mask
    frame.screen.occluded.write(np.ascontiguousarray(occluded[::-1]).tobytes())
    with timer.measure("shade"):
        pipeline.shade.execute(frame)
