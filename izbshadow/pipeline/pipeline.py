"""The paper's chain of passes over one GL context (section 5), with the targets, scene copies
and caches the passes share: a frame plan in, a RenderResult out."""

from __future__ import annotations

import moderngl
import numpy as np

from izbshadow.camera import Camera
from izbshadow.errors import IzbError, IzbLimitError
from izbshadow.gl.context import is_software, timers_meaningful
from izbshadow.gl.limits import GLLimits
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.gl.timing import PassTimer
from izbshadow.lights import Light
from izbshadow.pipeline.bands import stitch
from izbshadow.pipeline.frame import Frame, camera_light_uniforms
from izbshadow.pipeline.layout import glsl_defines
from izbshadow.pipeline.loop_budget import (
    CANARY_LOOPS,
    SOFTWARE_WALK_LIMIT,
    ListTooLong,
    check_longest_list,
    check_loops_cut,
    walk_budget_advice,
)
from izbshadow.pipeline.passes import Pass
from izbshadow.pipeline.passes.bounds import BoundsPass, frustum_uniforms
from izbshadow.pipeline.passes.build_izb import BuildIzbPass, NodePoolTooLarge
from izbshadow.pipeline.passes.edge_masks import EdgeMaskTables
from izbshadow.pipeline.passes.gbuffer import GBufferPass
from izbshadow.pipeline.passes.hot_spots import HotSpotPass, hot_frustum, hot_spots_run
from izbshadow.pipeline.passes.light_raster import LightRasterPass
from izbshadow.pipeline.passes.light_walk import LightWalkPass
from izbshadow.pipeline.passes.prepass import PrepassPass, prepass_runs
from izbshadow.pipeline.passes.shade import ShadePass
from izbshadow.pipeline.passes.shadow_map import ShadowMapPass
from izbshadow.pipeline.passes.speed_of_light import SpeedOfLightPass
from izbshadow.pipeline.passes.zcull import ZCullPass
from izbshadow.pipeline.plan import Band, FramePlan, finer_light_grid, grid_side, plan_frame
from izbshadow.pipeline.readback import Staging, assemble_result, read_counters
from izbshadow.pipeline.scene_buffers import SceneCache
from izbshadow.pipeline.targets import FixedBuffers, TargetCache
from izbshadow.result import RenderResult
from izbshadow.scene import Scene
from izbshadow.settings import DeviceClass, Settings

SCENE_CACHE_SIZE = 4
# A pixel's blocker before the attribution walks: no distance, no triangle.
ATTRIBUTION_CLEAR = np.array([0xFFFFFFFF, 0xFFFFFFFF], np.uint32)


def pool_bands(plan: FramePlan, exc: NodePoolTooLarge) -> FramePlan:
    """``plan`` in bands whose exact-insertion pools fit one storage block, judged by the
    pool the failed frame (or band) asked for, with a margin for lists that bunch up."""
    rows = plan.bands[0][1] if plan.bands else plan.height
    fitting = int(rows * exc.limit / exc.nodes * 0.8)
    if fitting < 1 or rows == 1:
        raise IzbLimitError(
            f"{exc}, even for one row of pixels; lower light_resolution or use insertion='approximate'"
        ) from None
    return plan.with_bands(min(fitting, rows - 1))


class Pipeline:
    """The passes, their shared targets and caches, on one context; owns and releases them.

    The caller makes the context current (``with ctx:``) around every call.
    """

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.limits = GLLimits.of(ctx)
        self.shaders = ShaderLibrary(ctx, defines=glsl_defines())
        self.edge_masks = EdgeMaskTables(ctx)
        self.gbuffer = GBufferPass(ctx, self.shaders, self.limits)
        self.bounds = BoundsPass(ctx, self.shaders)
        self.build_izb = BuildIzbPass(ctx, self.shaders)
        self.zcull = ZCullPass(ctx, self.shaders)
        self.light_walk = LightWalkPass(ctx, self.shaders, self.limits, self.edge_masks)
        self.light_raster = LightRasterPass(ctx, self.shaders, self.limits, self.edge_masks, self.light_walk)
        self.prepass = PrepassPass(ctx, self.shaders, self.light_raster.cull)
        self.hot_spots = HotSpotPass(ctx, self.shaders)
        self.shade = ShadePass(ctx, self.shaders)
        self.shadow_map = ShadowMapPass(ctx, self.shaders)
        self.speed_of_light_pass = SpeedOfLightPass(ctx, self.shaders, self.edge_masks)
        # The frame's passes, in the order run_passes may run them.
        self.passes: tuple[Pass, ...] = (
            self.gbuffer,
            self.bounds,
            self.prepass,
            self.build_izb,
            self.hot_spots,
            self.zcull,
            self.light_raster,
            self.light_walk,
            self.shadow_map,
            self.shade,
        )
        self.fixed = FixedBuffers(ctx)
        self.targets = TargetCache(ctx)
        self.scenes = SceneCache(ctx, SCENE_CACHE_SIZE)
        self.staging = Staging()
        # Time-elapsed queries, reused frame after frame: moderngl cannot release one.
        self.timer_queries: dict[tuple[str, int], moderngl.Query] = {}
        # Framebuffer 0, bound whenever our own framebuffers may be released: moderngl
        # re-binds the previous framebuffer after creating one, and a deleted one is an error.
        self.parking_fbo = ctx.detect_framebuffer(0)
        # The longest list one fragment may walk: software rasterisers stop loops early.
        self.walk_limit: int | None = SOFTWARE_WALK_LIMIT if is_software(ctx) else None
        # Settings left to the device resolve for the class this GL runs on.
        self.device_class: DeviceClass = "cpu" if is_software(ctx) else "gpu"

    # -- planning -------------------------------------------------------------------------
    def plan(
        self, width: int, height: int, settings: Settings, light: Light, scene: Scene | None = None
    ) -> FramePlan:
        """The plan of one render call of ``scene`` on this GL (see :func:`plan_frame`)."""
        vertex_bytes = 12 * len(scene.vertices_local) if scene is not None else 0
        return plan_frame(
            self.limits, width, height, settings, light, self.walk_limit, self.device_class, vertex_bytes
        )

    def clock(self, settings: Settings) -> str:
        """The clock ``settings`` asks for, ``"auto"`` resolved for this GL."""
        if settings.clock != "auto":
            return settings.clock
        return "gpu" if timers_meaningful(self.ctx) else "wall"

    def timer(self, clock: str) -> PassTimer:
        return PassTimer(self.ctx, clock, self.timer_queries)

    # -- rendering ------------------------------------------------------------------------
    def render(self, plan: FramePlan, scene: Scene, camera: Camera, light_index: int = 0) -> RenderResult:
        """Render the plan: the whole image, or its bands one after another, stitched
        (``light_index``: see :meth:`render_lights`). Where exact insertion's pool would pass a
        storage block, render again in bands that each fit one."""
        while True:
            try:
                if plan.bands is None:
                    return self._render_retrying(plan, scene, camera, None, light_index)
                bands = [self._render_retrying(plan, scene, camera, band, light_index) for band in plan.bands]
            except NodePoolTooLarge as exc:
                plan = pool_bands(plan, exc)
                continue
            result = stitch(bands, plan.height)
            result.extra["bands"] = list(plan.bands)
            return result

    def render_lights(self, plans: list[FramePlan], scene: Scene, camera: Camera) -> list[RenderResult]:
        """Render one plan per light over one view: the G-buffer is drawn for the first light
        and reused by the others (unless the image is split in bands, when each light draws
        its own), and lights after the first shade without the ambient term and background,
        so their colours sum to the frame's."""
        if len(plans) == 1:
            return [self.render(plans[0], scene, camera)]
        shared = all(plan.bands is None for plan in plans)
        results = []
        for index, plan in enumerate(plans):
            if shared:
                try:
                    results.append(
                        self._render_retrying(plan, scene, camera, None, index, gbuffer_ready=index > 0)
                    )
                    continue
                except NodePoolTooLarge:
                    # This light's bands draw their own G-buffers over the shared one.
                    shared = False
            results.append(self.render(plan, scene, camera, light_index=index))
        return results

    def _render_retrying(
        self,
        plan: FramePlan,
        scene: Scene,
        camera: Camera,
        band: Band | None,
        light_index: int = 0,
        gbuffer_ready: bool = False,
    ) -> RenderResult:
        """Render; if a list is too long to walk on this driver, split the work over a finer
        light grid (at 1 spp and with exact insertion the same mask) and render again; at
        8-32 spp grids widened by ``texels_per_pixel`` first go back to fitting their samples."""
        attempt = plan
        while True:
            try:
                frame = self.frame(attempt, scene, camera, band)
                frame.light_index, frame.gbuffer_ready = light_index, gbuffer_ready
                result = self.render_frame(frame)
            except ListTooLong as exc:
                settings = attempt.settings
                if settings.spp > 1 and settings.texels_per_pixel is not None:
                    # The texels-per-pixel cap would widen a finer grid just as much: first
                    # let the grids fit their samples.
                    attempt = attempt.with_settings(settings.replace(texels_per_pixel=None))
                    continue
                rows = band[1] if band else plan.height
                finer = finer_light_grid(self.limits, plan.width, rows, settings, plan.light)
                if finer is None:
                    raise IzbLimitError(
                        f"{exc}, even over a {settings.light_resolution}² light grid, the finest this "
                        f"GL's storage-block limit holds: {walk_budget_advice(settings, plan.light)}"
                    ) from None
                attempt = attempt.with_settings(finer)
                continue
            if attempt is not plan:
                result.extra["walk_split"] = {
                    "requested_light_resolution": plan.settings.light_resolution,
                    "light_resolution": attempt.settings.light_resolution,
                    "texels_per_pixel": attempt.settings.texels_per_pixel,
                }
            return result

    def frame(self, plan: FramePlan, scene: Scene, camera: Camera, band: Band | None = None) -> Frame:
        """Targets and uniforms for one frame (of the rows of ``band``, if given)."""
        settings = plan.settings
        width, height = plan.width, (band[1] if band else plan.height)
        self.parking_fbo.use()
        proj, view_proj_local, uniforms = camera_light_uniforms(
            scene, camera, plan.light, settings, width, plan.height, band
        )
        return Frame(
            plan=plan,
            band=band,
            scene_buffers=self.scenes.get(scene),
            screen=self.targets.screen_for(width, height, settings.spp > 1),
            grids=self.targets.grids_for(
                grid_side(settings), plan.grid_frusta, or_more=settings.method != "izb"
            ),
            fixed=self.fixed,
            camera=camera,
            proj=proj,
            view_proj_local=view_proj_local,
            uniforms={**uniforms, "u_canary_loops": CANARY_LOOPS},
        )

    def render_frame(self, frame: Frame) -> RenderResult:
        """Run the passes over ``frame`` and read its results back."""
        clock = self.clock(frame.settings)
        timer = self.timer(clock)
        self.fixed.clear_counters()
        self.run_passes(frame, timer)
        timings = timer.results()
        counters = read_counters(self.fixed.counters)
        result = assemble_result(frame, counters, timings, clock, self.staging)
        error = self.ctx.error
        if error != "GL_NO_ERROR":
            raise IzbError(f"OpenGL reported {error} during render; please report this bug")
        return result

    def run_passes(self, frame: Frame, timer: PassTimer) -> None:
        """The paper's six passes, top to bottom (or the shadow-map baseline). With
        ``frame.record``, the light-space walk also lists every test it runs."""
        if not frame.gbuffer_ready:
            with timer.measure("gbuffer"):
                self.gbuffer.execute(frame)
        with timer.measure("bounds"):
            self.bounds.execute(frame)
        frame.uniforms.update(
            frustum_uniforms(frame.frustum_plan, [f.matrix if f else None for f in frame.frusta])
        )
        frame.uniforms["u_light_res"] = frame.light_resolution
        izb = frame.settings.method == "izb"
        walk_limit = frame.plan.walk_limit
        # The counters to build again from, where hot spots may be added (a read-back: a sync).
        before_build = self.fixed.counters.read() if hot_spots_run(frame) else b""
        if prepass_runs(frame):
            with timer.measure("prepass"):
                self.prepass.execute(frame)
        with timer.measure("build_izb"):
            self.build_izb.execute(frame)
        if hot_spots_run(frame):
            with timer.measure("hot_spots"):
                self.hot_spots.execute(frame)
            if frame.hot_spots:
                self.add_hot_spots(frame, before_build, timer)
        if izb and walk_limit is not None:
            # Software rasterisers cap every invocation's loops: stop a frame whose walk they
            # would cut short (render then splits it over a finer grid).
            check_longest_list(self.fixed.counters, walk_limit)
        if izb:
            attribution = frame.settings.occluders
            if attribution:
                frame.screen.blockers_for(frame.settings.spp).clear(chunk=ATTRIBUTION_CLEAR.tobytes())
                frame.attribution_stage = 1
            self.walk_frusta(frame, timer, "light_raster")
            if attribution:
                # Again, now that every pixel's nearest distance is known: name its blocker.
                frame.attribution_stage = 2
                self.walk_frusta(frame, timer, "attribution", zcull=False)
                frame.attribution_stage = 0
            if walk_limit is not None:
                check_loops_cut(self.fixed.counters)
        elif frame.lit_at_all:
            with timer.measure("shadow_map"):
                self.shadow_map.execute(frame)
        with timer.measure("shade"):
            self.shade.execute(frame)

    def add_hot_spots(self, frame: Frame, counters: bytes, timer: PassTimer) -> None:
        """Append the frame's hot-spot frusta, then build again from scratch (the counters as
        they were before the first build), so their samples are listed in their finer grids."""
        added = []
        for parent, rect in frame.hot_spots:
            fitted = frame.frusta[parent]
            assert fitted is not None  # hot tiles lie in fitted grids only
            added.append(hot_frustum(fitted, rect))
        frame.frusta = (*frame.frusta, *added)
        frame.uniforms.update(
            frustum_uniforms(
                frame.frustum_plan, [f.matrix if f else None for f in frame.frusta], frame.hot_spots
            )
        )
        self.fixed.counters.write(counters)
        if prepass_runs(frame):
            with timer.measure("prepass"):
                self.prepass.execute(frame)
        with timer.measure("build_izb"):
            self.build_izb.execute(frame)

    def walk_frusta(self, frame: Frame, timer: PassTimer, timing: str, zcull: bool = True) -> None:
        """One z-cull prepass and one light-space walk per frustum (cascade or cube face),
        timed as ``timing``; the compute walk reads the furthest-node depths itself. Without
        ``zcull`` the prepass is not run again (its depths from the first walk still hold)."""
        for index, fitted in enumerate(frame.frusta):
            if fitted is None:
                continue
            frame.frustum_index = index
            if frame.settings.light_walk == "compute":
                with timer.measure(timing):
                    self.light_walk.execute(frame)
                continue
            if frame.settings.zcull and zcull:
                with timer.measure("zcull"):
                    self.zcull.execute(frame)
            with timer.measure(timing):
                self.light_raster.execute(frame)

    # -- resources ------------------------------------------------------------------------
    def memory_bytes(self) -> dict[str, int]:
        """GPU memory held by the buffers and textures, by owner, and ``"total"``."""
        out = {
            "screen": self.targets.screen.nbytes if self.targets.screen else 0,
            "light_grid": self.targets.grids.nbytes if self.targets.grids else 0,
            "shadow_map": self.shadow_map.nbytes,
            "scenes": self.scenes.nbytes,
            "triangle_cull": self.light_raster.cull.nbytes,
            "edge_masks": self.edge_masks.nbytes,
            "compute_walk": self.light_walk.nbytes,
            "speed_of_light": self.speed_of_light_pass.nbytes,
            "fixed": self.fixed.nbytes,
        }
        out["total"] = sum(out.values())
        return out

    def release(self) -> None:
        """Release every GL object the pipeline made (the caller makes the context current)."""
        self.parking_fbo.use()
        self.scenes.release()
        self.targets.release()
        for frame_pass in self.passes:
            frame_pass.release()
        for part in (self.speed_of_light_pass, self.edge_masks, self.fixed, self.shaders):
            part.release()
