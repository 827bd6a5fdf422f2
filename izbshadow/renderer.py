"""ShadowRenderer: a fixed, readable chain of passes (paper section 5)."""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

import moderngl
import numpy as np

from .camera import Camera, pixel_ray_steps
from .context import GLContext, adopt_context, create_context, timers_meaningful
from .errors import IzbError, IzbLimitError, IzbValueError, RendererReleasedError
from .frame import Frame, FrameBuffers, LightTargets, ScreenTargets
from .gpu_scene import SceneBuffers
from .light_fit import LAYOUT_CASCADES, LAYOUT_CUBE
from .lights import DirectionalLight, Light, PointLight, SpotLight
from .passes import (
    BoundsPass,
    BuildIzbPass,
    GBufferPass,
    LightRasterPass,
    ShadePass,
    ShadowMapPass,
    ZCullPass,
)
from .passes.bounds import frustum_uniforms
from .passes.common import NODES_PER_PIXEL, read_counters
from .passes.speed_of_light import SpeedOfLightPass
from .readback import Staging, assemble_result
from .result import RenderResult
from .scene import Scene
from .settings import Settings
from .shaders import ShaderLibrary
from .timing import PassTimer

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
        self._check_size(width, height)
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
            self.shade = ShadePass(self.ctx, self.shaders)
            self.shadow_map = ShadowMapPass(self.ctx, self.shaders)
            self.sol = SpeedOfLightPass(self.ctx, self.shaders)
            self.buffers = FrameBuffers(self.ctx)
            self._limits = self._gl.device_info()["limits"]
            # Framebuffer 0, bound whenever our own framebuffers may be released: moderngl
            # re-binds the previous framebuffer after creating one, and a deleted one is an error.
            self._parking_fbo = self.ctx.detect_framebuffer(0)
        self._screen: ScreenTargets | None = None
        self._lights: LightTargets | None = None
        self._scenes: OrderedDict[int, tuple[Scene, SceneBuffers]] = OrderedDict()
        self._staging = Staging()
        self._last_settings: Settings | None = None
        self._timer_queries: dict[str, moderngl.Query] = {}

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
            for _, buffers in self._scenes.values():
                buffers.release()
            self._scenes.clear()
            for owned in (self._screen, self._lights):
                if owned is not None:
                    owned.release()
            for part in (
                self.gbuffer,
                self.bounds,
                self.build_izb,
                self.zcull,
                self.light_raster,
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
            "screen": self._screen.nbytes if self._screen else 0,
            "light_grid": self._lights.nbytes if self._lights else 0,
            "shadow_map": self.shadow_map.targets.nbytes if self.shadow_map.targets else 0,
            "scenes": sum(b.nbytes for _, b in self._scenes.values()),
        }
        out["total"] = sum(out.values())
        return out

    def resize(self, width: int, height: int) -> None:
        """Change the image size of later renders."""
        self._alive()
        self._check_size(width, height)
        self.width, self.height = int(width), int(height)

    # -- rendering ---------------------------------------------------------------------------
    def render(
        self, scene: Scene, camera: Camera, light: Light, settings: Settings | None = None
    ) -> RenderResult:
        """Render ``scene`` from ``camera`` lit by ``light``; returns a :class:`RenderResult`."""
        self._alive()
        settings = settings if settings is not None else self.settings
        _check_inputs(scene, camera, light, settings)
        self._check_limits(settings, light)
        with self.ctx:
            caller_fbo = self.ctx.fbo
            try:
                return self._render(scene, camera, light, settings)
            finally:
                (caller_fbo or self._parking_fbo).use()

    def _render(self, scene: Scene, camera: Camera, light: Light, settings: Settings) -> RenderResult:
        frame = self._frame(scene, camera, light, settings)
        self._last_settings = settings
        clock = settings.clock
        if clock == "auto":
            clock = "gpu" if timers_meaningful(self.ctx) else "wall"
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
        Returns tests, milliseconds and tests per millisecond of both, and ``fraction`` =
        list-walk throughput / speed-of-light throughput (wall clock on llvmpipe; the raster
        time includes rasterisation and the walk, as in the paper).
        """
        settings = settings if settings is not None else self.settings
        if settings.method != "izb":
            raise IzbValueError("speed_of_light measures the IZB; use method='izb'")
        frames = [self.render(scene, camera, light, settings) for _ in range(max(1, repeats) + 1)][1:]
        raster_ms = float(np.median([f.timings_ms.get("light_raster", 0.0) for f in frames]))
        walk_tests = frames[-1].counters["visibility_tests"]
        capacity = min(int(walk_tests * 1.1) + 1024, int(self._limits["max_ssbo_block_size"]) // 8 - 1)
        self._alive()
        with self.ctx:
            caller_fbo = self.ctx.fbo
            try:
                frame = self._frame(scene, camera, light, settings)
                record = self.sol.record_buffer(capacity)
                self.buffers.clear_counters()
                self._run_passes(frame, PassTimer(self.ctx, "wall", self._timer_queries), record)
                listed = self.sol.recorded()
                recorded = min(listed, capacity)
                sol_times = []
                for _ in range(max(1, repeats)):
                    frame.screen.occluded.clear()
                    sol_times.append(self.sol.execute(frame, recorded, self.light_raster))
            finally:
                (caller_fbo or self._parking_fbo).use()
        sol_ms = float(np.median(sol_times))
        ours = walk_tests / raster_ms if raster_ms > 0 else 0.0
        ceiling = recorded / sol_ms if sol_ms > 0 else 0.0
        return {
            "tests": walk_tests,
            "recorded_tests": recorded,
            "truncated": recorded < listed,
            "raster_ms": raster_ms,
            "speed_of_light_ms": sol_ms,
            "raster_tests_per_ms": ours,
            "speed_of_light_tests_per_ms": ceiling,
            "fraction": ours / ceiling if ceiling > 0 else 0.0,
            "clock": "wall",
        }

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
        if izb:
            # One z-cull prepass and one light-space raster per frustum (cascade or cube face).
            for index, fitted in enumerate(frame.frusta):
                if fitted is None:
                    continue
                if frame.settings.zcull:
                    with timer.measure("zcull"):
                        self.zcull.execute(frame, index)
                with timer.measure("light_raster"):
                    self.light_raster.execute(frame, index, record)
        elif frame.lit_at_all:
            with timer.measure("shadow_map"):
                self.shadow_map.execute(frame)
        with timer.measure("shade"):
            self.shade.execute(frame, pcf=not izb and frame.lit_at_all)

    def _frame(self, scene: Scene, camera: Camera, light: Light, settings: Settings) -> Frame:
        width, height = self.width, self.height
        self._parking_fbo.use()
        multisample = settings.spp > 1
        if (
            self._screen is None
            or self._screen.size != (width, height)
            or self._screen.multisample != multisample
        ):
            if self._screen is not None:
                self._screen.release()
            self._screen = ScreenTargets(self.ctx, width, height, multisample)
        cube = isinstance(light, PointLight) and settings.method == "izb"
        frusta = frusta_for(light, settings)
        if self._lights is None or (self._lights.resolution, self._lights.frusta) != (
            settings.light_resolution,
            frusta,
        ):
            if self._lights is not None:
                self._lights.release()
            self._lights = LightTargets(self.ctx, settings.light_resolution, frusta)
        origin = scene.origin
        bounds = scene.bounds if scene.triangle_count else np.stack([camera.target] * 2)
        near, far = camera.fitted_range(bounds[0], bounds[1])
        proj = camera.projection(width / height, near, far)
        to_world = np.eye(4)
        to_world[:3, 3] = origin
        view_local = camera.view @ to_world
        forward = (camera.target - camera.eye) / np.linalg.norm(camera.target - camera.eye)
        ray_base, ray_dx, ray_dy = pixel_ray_steps(camera.view, proj, width, height)
        positional = isinstance(light, (SpotLight, PointLight))
        uniforms: dict[str, Any] = {
            "u_eye_local": camera.eye - origin,
            "u_view_forward": forward,
            "u_pixel_angle": 2.0 / (proj[1, 1] * height),
            "u_ray_offset": settings.ray_offset,
            "u_light_dir": np.asarray(getattr(light, "direction", (0.0, -1.0, 0.0)), np.float64),
            "u_light_pos": (np.asarray(light.position) - origin) if positional else np.zeros(3),
            "u_spot_cos": float(np.cos(np.radians(light.angle) / 2))
            if isinstance(light, SpotLight)
            else -2.0,
            "u_ray_base": ray_base,
            "u_ray_dx": ray_dx,
            "u_ray_dy": ray_dy,
            "u_screen": (width, height),
            "u_screen_width": width,
        }
        return Frame(
            width=width,
            height=height,
            settings=settings,
            scene=self._scene_buffers(scene),
            light=light,
            screen=self._screen,
            lights=self._lights,
            buffers=self.buffers,
            view_proj_local=proj @ view_local,
            uniforms=uniforms,
            light_defines={
                "FRUSTUM_LAYOUT": LAYOUT_CUBE if cube else LAYOUT_CASCADES,
                "LIGHT_POSITIONAL": int(positional),
                "LIGHT_SPOT": int(isinstance(light, SpotLight)),
            },
            extra={"view": camera.view, "proj": proj},
        )

    def _scene_buffers(self, scene: Scene) -> SceneBuffers:
        key = id(scene)
        if key in self._scenes and self._scenes[key][0] is scene:
            self._scenes.move_to_end(key)
            return self._scenes[key][1]
        buffers = SceneBuffers(self.ctx, scene)
        self._scenes[key] = (scene, buffers)
        while len(self._scenes) > SCENE_CACHE_SIZE:
            _, (_, old) = self._scenes.popitem(last=False)
            old.release()
        return buffers

    # -- validation --------------------------------------------------------------------------
    @staticmethod
    def _check_size(width: object, height: object) -> None:
        for name, value in (("width", width), ("height", height)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value <= 0:
                raise IzbValueError(f"{name} must be a positive integer, got {value!r}")

    def _check_limits(self, settings: Settings, light: Light) -> None:
        limits = self._limits
        max_tex = int(limits["max_texture_size"])
        if max(self.width, self.height) > max_tex:
            raise IzbLimitError(
                f"image {self.width}x{self.height} exceeds this GL's texture limit {max_tex}; "
                "lower width/height"
            )
        for name, res in (
            ("light_resolution", settings.light_resolution),
            ("shadow_map_resolution", settings.effective_shadow_map_resolution),
        ):
            if res > max_tex:
                raise IzbLimitError(
                    f"Settings.{name}={res} exceeds this GL's texture limit {max_tex}; lower {name}"
                )
        ssbo = int(limits["max_ssbo_block_size"])
        for what, size, fix in self._storage_blocks(settings, light):
            if size > ssbo:
                raise IzbLimitError(
                    f"{what} needs {size:,} bytes, over this GL's {ssbo:,}-byte storage-block limit "
                    f"(GL_MAX_SHADER_STORAGE_BLOCK_SIZE); {fix}"
                )

    def _storage_blocks(self, settings: Settings, light: Light) -> list[tuple[str, int, str]]:
        """The renderer's largest storage buffers for these settings: (what, bytes, what to lower)."""
        pixels = self.width * self.height
        nodes = NODES_PER_PIXEL if settings.spp > 1 else 1
        frusta = frusta_for(light, settings)
        size = f"{self.width}x{self.height}"
        return [
            (
                f"the list nodes of {size} at spp={settings.spp}",
                pixels * 4 * nodes,
                "lower width/height" + (" or spp" if settings.spp > 1 else ""),
            ),
            (f"the sample records of {size}", pixels * 16, "lower width/height"),
            (
                f"the light grids ({frusta} x {settings.light_resolution}^2)",
                frusta * settings.light_resolution**2 * 4,
                "lower light_resolution" + (" or cascades" if frusta > 1 and frusta != 6 else ""),
            ),
        ]


def frusta_for(light: Light, settings: Settings) -> int:
    """Light frusta of a frame: six cube faces for an IZB point light, else the cascades (one for
    the shadow-map baseline)."""
    if settings.method != "izb":
        return 1
    return 6 if isinstance(light, PointLight) else settings.cascades


def _check_inputs(scene: object, camera: object, light: object, settings: object) -> None:
    if not isinstance(scene, Scene):
        raise IzbValueError(
            f"scene must be an izbshadow.Scene, got {type(scene).__name__} "
            "(use Scene(vertices, faces) or Scene.from_trimesh)"
        )
    if not isinstance(camera, Camera):
        raise IzbValueError(f"camera must be an izbshadow.Camera, got {type(camera).__name__}")
    if not isinstance(light, (DirectionalLight, SpotLight, PointLight)):
        raise IzbValueError(
            f"light must be a DirectionalLight, SpotLight or PointLight, got {type(light).__name__}"
        )
    if not isinstance(settings, Settings):
        raise IzbValueError(f"settings must be an izbshadow.Settings, got {type(settings).__name__}")
