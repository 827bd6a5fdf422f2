"""ShadowRenderer: a fixed, readable chain of passes (paper section 5)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import moderngl
import numpy as np

from .animation import Keyframe, frame_times, interpolate
from .bands import Band, band_rows, band_windows, stitch
from .camera import Camera
from .context import GLContext, adopt_context, create_context, is_software, timers_meaningful
from .errors import IzbError, IzbLimitError, RendererReleasedError
from .frame import Frame, FrameBuffers, TargetCache, camera_light_uniforms, light_defines
from .gpu_scene import SceneCache
from .lights import Light, PointLight
from .loop_budget import (
    CANARY_LOOPS,
    SOFTWARE_WALK_LIMIT,
    ListTooLong,
    check_longest_list,
    check_loops_cut,
    walk_budget_advice,
)
from .passes import (
    BoundsPass,
    BuildIzbPass,
    GBufferPass,
    LightRasterPass,
    LightWalkPass,
    ShadePass,
    ShadowMapPass,
    ZCullPass,
)
from .passes.bounds import frustum_uniforms
from .passes.common import read_counters
from .passes.speed_of_light import SpeedOfLightPass
from .readback import Staging, assemble_result
from .result import RenderResult
from .scene import Scene
from .settings import Settings
from .shaders import ShaderLibrary
from .speed_of_light_run import measure_speed_of_light
from .timing import PassTimer
from .validation import check_inputs, check_size, finer_light_grid, frusta_for

SCENE_CACHE_SIZE = 4


class ShadowRenderer:
    """Renders exact hard shadows with an irregular z-buffer.

    Parameters
    ----------
    width, height
        Image size in pixels.
    ctx
        A moderngl context (OpenGL 4.3+) to render with; by default the renderer makes
        and owns a headless one (EGL, then OSMesa).
    backend
        ``"egl"``, ``"osmesa"`` or ``"auto"`` for the renderer's own context (default: the
        ``IZBSHADOW_BACKEND`` environment variable, else auto).
    settings
        Default settings for :meth:`render`.

    Use it as a context manager, or call :meth:`release` when done.
    """

    def __init__(
        self,
        width: int = 1920,
        height: int = 1080,
        ctx: moderngl.Context | None = None,
        backend: str | None = None,
        settings: Settings | None = None,
    ) -> None:
        check_size(width, height)
        self.width, self.height = int(width), int(height)
        self.settings = settings if settings is not None else Settings()
        self._gl: GLContext = adopt_context(ctx) if ctx is not None else create_context(backend)
        self.ctx = self._gl.ctx
        self._released = False
        with self.ctx:
            self.shaders = ShaderLibrary(self.ctx)
            self.gbuffer = GBufferPass(self.ctx, self.shaders)
            self.bounds = BoundsPass(self.ctx, self.shaders)
            self.build_izb = BuildIzbPass(self.ctx, self.shaders)
            self.zcull = ZCullPass(self.ctx, self.shaders)
            self.light_raster = LightRasterPass(self.ctx, self.shaders)
            self.light_walk = LightWalkPass(
                self.ctx, self.shaders, int(self.ctx.info["GL_MAX_SHADER_STORAGE_BLOCK_SIZE"])
            )
            self.shade = ShadePass(self.ctx, self.shaders)
            self.shadow_map = ShadowMapPass(self.ctx, self.shaders)
            self.sol = SpeedOfLightPass(self.ctx, self.shaders)
            self.buffers = FrameBuffers(self.ctx)
            self._limits = self._gl.device_info()["limits"]
            # Framebuffer 0, bound whenever our own framebuffers may be released: moderngl
            # re-binds the previous framebuffer after creating one, and a deleted one is an error.
            self._parking_fbo = self.ctx.detect_framebuffer(0)
        # The longest list one fragment may walk: software rasterisers stop loops early.
        self.walk_limit: int | None = SOFTWARE_WALK_LIMIT if is_software(self.ctx) else None
        self._targets = TargetCache(self.ctx)
        self._scenes = SceneCache(self.ctx, SCENE_CACHE_SIZE)
        self._staging = Staging()
        self._last_settings: Settings | None = None
        self._timer_queries: dict[tuple[str, int], moderngl.Query] = {}

    # -- lifecycle ---------------------------------------------------------------------------
    def __enter__(self) -> ShadowRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    def release(self) -> None:
        """Release every GL object and the context (if the renderer made it). Idempotent."""
        if self._released:
            return
        self._released = True
        with self.ctx:
            self._parking_fbo.use()
            for part in (
                self._scenes,
                self._targets,
                self.gbuffer,
                self.bounds,
                self.build_izb,
                self.zcull,
                self.light_raster,
                self.light_walk,
                self.shade,
                self.shadow_map,
                self.sol,
                self.buffers,
                self.shaders,
            ):
                part.release()
        self._gl.release()

    @property
    def released(self) -> bool:
        return self._released

    def _alive(self) -> None:
        if self._released:
            raise RendererReleasedError(
                "this ShadowRenderer was released; create a new ShadowRenderer to render again"
            )

    # -- information -------------------------------------------------------------------------
    @property
    def device_info(self) -> dict[str, Any]:
        """GL version, renderer, vendor, backend, pipeline extensions and limits."""
        self._alive()
        with self.ctx:
            return self._gl.device_info()

    @property
    def sample_offsets(self) -> np.ndarray:
        """(spp, 2) float32 sub-pixel sample offsets in pixels (x right, y down), within
        [-0.5, 0.5]: those of the last render, or of the renderer's default settings."""
        return (self._last_settings or self.settings).pattern

    def memory_bytes(self) -> dict[str, int]:
        """GPU memory held by the renderer's buffers and textures, by owner."""
        self._alive()
        out = {
            "screen": self._targets.screen.nbytes if self._targets.screen else 0,
            "light_grid": self._targets.lights.nbytes if self._targets.lights else 0,
            "shadow_map": self.shadow_map.targets.nbytes if self.shadow_map.targets else 0,
            "scenes": self._scenes.nbytes,
            "triangle_cull": self.light_raster.cull.nbytes,
            "edge_masks": self.light_raster.nbytes,
            "compute_walk": self.light_walk.nbytes,
            "speed_of_light": self.sol.nbytes,
            "fixed": self.buffers.nbytes,
        }
        out["total"] = sum(out.values())
        return out

    def resize(self, width: int, height: int) -> None:
        """Change the image size of later renders."""
        self._alive()
        check_size(width, height)
        self.width, self.height = int(width), int(height)

    # -- rendering ---------------------------------------------------------------------------
    def render(
        self, scene: Scene, camera: Camera, light: Light, settings: Settings | None = None
    ) -> RenderResult:
        """Render ``scene`` from ``camera`` lit by ``light``; returns a :class:`RenderResult`."""
        self._alive()
        settings = settings if settings is not None else self.settings
        check_inputs(scene, camera, light, settings)
        settings = settings.for_image(self.width, self.height)
        if settings.method == "pyrender":
            from .interop.pyrender import render_with_pyrender

            return render_with_pyrender(self, scene, camera, light, settings)
        rows = band_rows(self._limits, self.width, self.height, settings, light)
        with self.ctx:
            caller_fbo, caller_viewport = self.ctx.fbo, self.ctx.viewport
            try:
                if rows >= self.height:
                    return self._render_split(scene, camera, light, settings)
                # Too many pixels for one storage block: render bands of rows (izbshadow.bands).
                windows = band_windows(self.height, rows)
                bands = [self._render_split(scene, camera, light, settings, w) for w in windows]
                result = stitch(bands, self.height)
                result.extra["bands"] = windows
                return result
            finally:
                # Leave a caller's context as we found it: its framebuffer and viewport.
                (caller_fbo or self._parking_fbo).use()
                self.ctx.viewport = caller_viewport

    def _render_split(
        self, scene: Scene, camera: Camera, light: Light, settings: Settings, band: Band | None = None
    ) -> RenderResult:
        """Render; if a list is too long to walk on this driver, split the work over a finer
        light grid (at 1 spp and with exact insertion the same mask) and render again; at
        8-32 spp grids widened by ``texels_per_pixel`` first go back to fitting their samples."""
        attempt = settings
        while True:
            try:
                result = self._render(scene, camera, light, attempt, band)
            except ListTooLong as exc:
                if attempt.spp > 1 and attempt.texels_per_pixel is not None:
                    # The texels-per-pixel cap would widen a finer grid just as much: first
                    # let the grids fit their samples.
                    attempt = attempt.replace(texels_per_pixel=None)
                    continue
                rows = band[1] if band else self.height
                finer = finer_light_grid(self._limits, self.width, rows, attempt, light)
                if finer is None:
                    raise IzbLimitError(
                        f"{exc}, even over a {attempt.light_resolution}² light grid, the finest this "
                        f"GL's storage-block limit holds: {walk_budget_advice(attempt, light)}"
                    ) from None
                attempt = finer
                continue
            if attempt is not settings:
                result.extra["walk_split"] = {
                    "requested_light_resolution": settings.light_resolution,
                    "light_resolution": attempt.light_resolution,
                    "texels_per_pixel": attempt.texels_per_pixel,
                }
            return result

    def _clock(self, settings: Settings) -> str:
        """The clock ``settings`` asks for, ``"auto"`` resolved for this GL."""
        if settings.clock != "auto":
            return settings.clock
        return "gpu" if timers_meaningful(self.ctx) else "wall"

    def _render(
        self, scene: Scene, camera: Camera, light: Light, settings: Settings, band: Band | None = None
    ) -> RenderResult:
        frame = self._frame(scene, camera, light, settings, band)
        self._last_settings = settings
        clock = self._clock(settings)
        timer = PassTimer(self.ctx, clock, self._timer_queries)
        self.buffers.clear_counters()
        self._run_passes(frame, timer)
        timings = timer.results()
        counters = read_counters(self.buffers.counters)
        result = assemble_result(frame, camera, counters, timings, clock, self._staging)
        error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise IzbError(f"OpenGL reported {error} during render; please report this bug")
        return result

    def render_sequence(
        self,
        scene: Scene,
        keyframes: Sequence[Keyframe],
        frames: int,
        settings: Settings | None = None,
    ) -> Iterator[RenderResult]:
        """Render ``frames`` frames spread evenly over keyframed cameras and lights (see
        :mod:`izbshadow.animation`); yields one :class:`RenderResult` per frame. Empty
        keyframes or ``frames`` < 1 raise here, not at the first frame."""
        times = frame_times(keyframes, frames)
        views = (interpolate(keyframes, float(t)) for t in times)
        return (self.render(scene, camera, light, settings) for camera, light in views)

    def speed_of_light(
        self,
        scene: Scene,
        camera: Camera,
        light: Light,
        settings: Settings | None = None,
        repeats: int = 3,
    ) -> dict[str, Any]:
        """Our list walk against the device's speed of light for the same tests (paper Table 2).

        Renders ``repeats`` frames normally (the light raster's median time and its tests),
        records every test of one more frame, then runs exactly those tests one per thread.
        Returns tests, milliseconds and tests per millisecond of both, ``fraction`` =
        list-walk throughput / speed-of-light throughput, the ``clock`` both sides were timed
        with (``settings.clock``; ``"auto"`` is GPU timer queries where they mean something,
        wall clock on llvmpipe), and ``mask_mismatches`` (pixels whose masks the two passes
        computed differently; 0 expected). The raster time includes rasterisation and the
        walk, as in the paper.
        """
        settings = settings if settings is not None else self.settings
        check_inputs(scene, camera, light, settings)
        settings = settings.for_image(self.width, self.height)
        settings = settings.replace(clock=self._clock(settings))  # one clock for both sides
        return measure_speed_of_light(self, scene, camera, light, settings, repeats)

    def _run_passes(self, frame: Frame, timer: PassTimer, record: moderngl.Buffer | None = None) -> None:
        """The paper's six passes, top to bottom (or the shadow-map baseline). With ``record``,
        the light raster also lists every test it runs (speed of light)."""
        with timer.measure("gbuffer"):
            self.gbuffer.execute(frame)
        with timer.measure("bounds"):
            self.bounds.execute(frame)
        frame.uniforms.update(
            frustum_uniforms(frame.plan, [f.matrix if f else np.eye(4) for f in frame.frusta])
        )
        frame.uniforms["u_light_res"] = frame.light_resolution
        izb = frame.settings.method == "izb"
        with timer.measure("build_izb"):
            self.build_izb.execute(frame, insert_nodes=izb)
        if izb and self.walk_limit is not None:
            # Software rasterisers cap every invocation's loops: stop a frame whose walk they
            # would cut short (render then splits it over a finer grid).
            check_longest_list(self.buffers.counters, self.walk_limit)
        if izb:
            walk = frame.settings.light_walk
            # One z-cull prepass and one light-space raster per frustum (cascade or cube face);
            # the compute walk reads the furthest-node depths itself.
            for index, fitted in enumerate(frame.frusta):
                if fitted is None:
                    continue
                if walk == "compute":
                    with timer.measure("light_raster"):
                        self.light_walk.execute(frame, index, self.light_raster, record)
                    continue
                if frame.settings.zcull:
                    with timer.measure("zcull"):
                        self.zcull.execute(frame, index)
                with timer.measure("light_raster"):
                    self.light_raster.execute(frame, index, record)
            if self.walk_limit is not None:
                check_loops_cut(self.buffers.counters)
        elif frame.lit_at_all:
            with timer.measure("shadow_map"):
                self.shadow_map.execute(frame)
        with timer.measure("shade"):
            self.shade.execute(frame, pcf=not izb and frame.lit_at_all)

    def _frame(
        self, scene: Scene, camera: Camera, light: Light, settings: Settings, band: Band | None = None
    ) -> Frame:
        """Targets and uniforms for one frame (of the rows of ``band``, if given)."""
        width, height = self.width, (band[1] if band else self.height)
        self._parking_fbo.use()
        cube = isinstance(light, PointLight) and settings.method == "izb"
        proj, view_proj_local, uniforms = camera_light_uniforms(
            scene, camera, light, settings, width, self.height, band
        )
        return Frame(
            width=width,
            height=height,
            settings=settings,
            scene=self._scenes.get(scene),
            light=light,
            screen=self._targets.screen_for(width, height, settings.spp > 1),
            lights=self._targets.lights_for(
                settings.light_resolution, frusta_for(light, settings), or_more=settings.method != "izb"
            ),
            buffers=self.buffers,
            view_proj_local=view_proj_local,
            uniforms={**uniforms, "u_canary_loops": CANARY_LOOPS},
            light_defines=light_defines(light, cube),
            loop_canary=self.walk_limit is not None,
            extra={"view": camera.view, "proj": proj, "walk_limit": self.walk_limit},
            gbuffer_viewport=None if band is None else (0, sum(band) - self.height, width, self.height),
        )
