"""Per-frame GPU targets (owned, reallocated only when sizes change) and the Frame record."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import moderngl
import numpy as np

from .camera import Camera, pixel_ray_steps
from .gpu_scene import SceneBuffers
from .light_fit import LAYOUT_CASCADES, LAYOUT_CUBE, MAX_FRUSTA, FrustumPlan, LightFrustum
from .lights import Light, PointLight, SpotLight
from .passes.common import COUNTER_COUNT, NODES_PER_PIXEL, SLOT_UINTS
from .scene import Scene
from .settings import Settings


class ScreenTargets:
    """Everything sized by the image: G-buffer, samples, list nodes, masks, final outputs."""

    def __init__(self, ctx: moderngl.Context, width: int, height: int, multisample: bool) -> None:
        self.size = (width, height)
        self.multisample = multisample
        pixels = width * height
        self.nodes_per_pixel = NODES_PER_PIXEL if multisample else 1
        self.position = ctx.texture(self.size, 4, dtype="f4")
        self.normal = ctx.texture(self.size, 4, dtype="f4")
        self.albedo = ctx.texture(self.size, 4, dtype="f1")
        self.depth = ctx.depth_texture(self.size)
        for tex in (self.position, self.normal, self.albedo):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.gbuffer = ctx.framebuffer([self.position, self.normal, self.albedo], self.depth)
        # Clears the G-buffer in two parts: position and normal to NaN (what RenderResult
        # reports where no surface is, so the readback copies them as they are), the rest to 0.
        self.surface_attributes = ctx.framebuffer([self.position, self.normal])
        self.albedo_depth = ctx.framebuffer([self.albedo], self.depth)
        self.samples = ctx.buffer(reserve=pixels * 16)  # ray origin xyz, pixel kind w
        self.next_nodes = ctx.buffer(reserve=pixels * 4 * self.nodes_per_pixel)
        # Multi-sample footprint frames (N.D0, N.Dx, N.Dy, h); a stub for 1 spp.
        self.frames = ctx.buffer(reserve=pixels * 16 if multisample else 16)
        self.occluded = ctx.buffer(reserve=pixels * 4)
        self.pcf_lit = ctx.buffer(reserve=pixels * 4)
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.mask = ctx.texture(self.size, 2, dtype="u4")
        self.output = ctx.framebuffer([self.color, self.mask])

    def clear_gbuffer(self) -> None:
        """Position and normal to (NaN, NaN, NaN, 0): w = 0 says no surface; albedo to 0;
        depth to the far plane."""
        nan = float("nan")
        self.surface_attributes.clear(nan, nan, nan, 0.0)
        self.albedo_depth.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)

    @property
    def nbytes(self) -> int:
        objects = (self.position, self.normal, self.albedo, self.depth, self.color, self.mask)
        textures = sum(t.width * t.height * t.components * 4 for t in objects if t is not self.albedo)
        textures += self.albedo.width * self.albedo.height * 4
        buffers = (self.samples, self.next_nodes, self.occluded, self.pcf_lit, self.frames)
        return textures + sum(b.size for b in buffers)

    def release(self) -> None:
        for obj in (
            self.gbuffer,
            self.surface_attributes,
            self.albedo_depth,
            self.output,
            self.position,
            self.normal,
            self.albedo,
            self.depth,
            self.samples,
            self.next_nodes,
            self.frames,
            self.occluded,
            self.pcf_lit,
            self.color,
            self.mask,
        ):
            obj.release()


class LightTargets:
    """Everything sized by the light grids: list heads, furthest-node depth and list length per
    texel of every frustum (frustum f's grid starts at texel f * resolution^2), and one z-cull
    depth buffer per frustum."""

    def __init__(self, ctx: moderngl.Context, resolution: int, frusta: int) -> None:
        self.resolution = resolution
        self.frusta = frusta
        size = (resolution, resolution)
        texels = resolution * resolution * frusta
        self.heads = ctx.buffer(reserve=texels * 4)
        self.zmax = ctx.buffer(reserve=texels * 4)
        self.list_length = ctx.buffer(reserve=texels * 4)
        self.zcull_depths = [ctx.depth_texture(size) for _ in range(frusta)]
        self.framebuffers = [ctx.framebuffer(depth_attachment=d) for d in self.zcull_depths]

    def grid_offset(self, frustum: int) -> int:
        """First texel of a frustum's grid in the per-texel buffers."""
        return frustum * self.resolution * self.resolution

    @property
    def nbytes(self) -> int:
        return self.resolution**2 * 16 * self.frusta  # heads, furthest depth, length, z-cull

    def release(self) -> None:
        for obj in (*self.framebuffers, self.heads, self.zmax, self.list_length, *self.zcull_depths):
            obj.release()


class TargetCache:
    """The screen and light-grid targets, kept from frame to frame and remade only when a frame
    needs another size (its owner: release them with :meth:`release`)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.screen: ScreenTargets | None = None
        self.lights: LightTargets | None = None

    def screen_for(self, width: int, height: int, multisample: bool) -> ScreenTargets:
        """Screen targets of this size. A 1-spp frame keeps multi-sample ones (a superset: more
        node slots per pixel, the sub-pixel frames), so frames alternating 1 and 32 spp do not
        remake ~200 MB of them each time (1080p on llvmpipe: +20-280 ms a frame)."""
        current = self.screen
        fits = current is not None and current.size == (width, height)
        if not (fits and (current.multisample == multisample or current.multisample)):
            if current is not None:
                self.screen = None  # never hand out released targets, even if the next line raises
                current.release()
            self.screen = ScreenTargets(self.ctx, width, height, multisample)
        return self.screen

    def lights_for(self, resolution: int, frusta: int, or_more: bool = False) -> LightTargets:
        """Light grids of ``frusta`` frusta (with ``or_more``, those held if they have at least
        that many: the shadow-map baseline, which reads no grid of its own, keeps the IZB's
        instead of remaking 256 MiB whenever a frame alternates methods)."""
        current = self.lights
        held = current is not None and current.resolution == resolution
        enough = held and (current.frusta == frusta or (or_more and current.frusta > frusta))
        if not enough:
            if current is not None:
                self.lights = None
                current.release()
            self.lights = LightTargets(self.ctx, resolution, frusta)
        return self.lights

    def release(self) -> None:
        for owned in (self.screen, self.lights):
            if owned is not None:
                owned.release()
        self.screen = self.lights = None


class ShadowMapTargets:
    """The shadow-map baseline's depth map."""

    def __init__(self, ctx: moderngl.Context, resolution: int) -> None:
        self.resolution = resolution
        self.depth = ctx.depth_texture((resolution, resolution))
        self.depth.compare_func = ""
        self.depth.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.framebuffer = ctx.framebuffer(depth_attachment=self.depth)

    @property
    def nbytes(self) -> int:
        return self.resolution**2 * 4

    def release(self) -> None:
        self.framebuffer.release()
        self.depth.release()


class FrameBuffers:
    """Small fixed buffers: counters and the bounds reduction."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.counters = ctx.buffer(reserve=COUNTER_COUNT * 4)
        self.bounds = ctx.buffer(reserve=MAX_FRUSTA * SLOT_UINTS * 4)  # glsl/bounds.comp slots

    @property
    def nbytes(self) -> int:
        return self.counters.size + self.bounds.size

    def clear_counters(self) -> None:
        self.counters.write(np.zeros(COUNTER_COUNT, np.uint32).tobytes())

    def release(self) -> None:
        self.counters.release()
        self.bounds.release()


@dataclass
class Frame:
    """What one render call works on; passes read it and fill in what they produce."""

    width: int
    height: int
    settings: Settings
    scene: SceneBuffers
    light: Light
    screen: ScreenTargets
    lights: LightTargets
    buffers: FrameBuffers
    view_proj_local: np.ndarray
    uniforms: dict[str, Any]
    light_defines: dict[str, int]
    # Software drivers cut loops short past a budget: detect it (glsl/common/loop_budget.glsl).
    loop_canary: bool = False
    plan: FrustumPlan | None = None
    frusta: tuple[LightFrustum | None, ...] = ()
    extra: dict[str, Any] = field(default_factory=dict)
    # The G-buffer raster's viewport (x, y, width, height), GL rows bottom-up: a band renders
    # its rows of the whole image's viewport, so rasterisation is the unbanded one's.
    gbuffer_viewport: tuple[int, int, int, int] | None = None

    @property
    def lit_at_all(self) -> bool:
        """True when some frustum holds samples (else nothing faces the light)."""
        return any(f is not None for f in self.frusta)

    @property
    def light_resolution(self) -> int:
        return self.lights.resolution


def camera_light_uniforms(
    scene: Scene,
    camera: Camera,
    light: Light,
    settings: Settings,
    width: int,
    height: int,
    band: tuple[int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """The eye and light uniforms every pass shares, in the scene's local frame (vertices are
    stored relative to ``scene.origin`` so float32 keeps its precision far from the origin).

    ``band`` = (first row, rows) renders only those rows of the ``width`` x ``height`` image
    (see :mod:`izbshadow.bands`): the passes then see a ``width`` x rows screen, whose eye
    rays are the whole image's rays through those rows.

    Returns
    -------
    proj : (4, 4) float64
        The whole image's projection, near/far fitted to the scene's bounds.
    view_proj_local : (4, 4) float64
        Local-frame position to the whole image's clip space.
    uniforms : dict
        ``u_*`` values by name.
    """
    origin = scene.origin
    bounds = scene.bounds if scene.triangle_count else np.stack([camera.target] * 2)
    near, far = camera.fitted_range(bounds[0], bounds[1])
    proj = camera.projection(width / height, near, far)
    screen_proj, rows = proj, height
    if band is not None:
        screen_proj, rows = band_projection(proj, band[0], band[1], height), band[1]
    to_world = np.eye(4)
    to_world[:3, 3] = origin
    forward = (camera.target - camera.eye) / np.linalg.norm(camera.target - camera.eye)
    ray_base, ray_dx, ray_dy = pixel_ray_steps(camera.view, screen_proj, width, rows)
    positional = isinstance(light, (SpotLight, PointLight))
    spot = isinstance(light, SpotLight)
    uniforms: dict[str, Any] = {
        "u_eye_local": camera.eye - origin,
        "u_view_forward": forward,
        "u_pixel_angle": 2.0 / (proj[1, 1] * height),
        "u_ray_offset": settings.ray_offset,
        "u_light_dir": np.asarray(getattr(light, "direction", (0.0, -1.0, 0.0)), np.float64),
        "u_light_pos": (np.asarray(light.position) - origin) if positional else np.zeros(3),
        # Cosine of the spot's half angle; -2 (below any cosine) lights every direction.
        "u_spot_cos": float(np.cos(np.radians(light.angle) / 2)) if spot else -2.0,
        "u_ray_base": ray_base,
        "u_ray_dx": ray_dx,
        "u_ray_dy": ray_dy,
        "u_screen": (width, rows),
        "u_screen_width": width,
    }
    return proj, proj @ camera.view @ to_world, uniforms


def band_projection(proj: np.ndarray, first_row: int, rows: int, height: int) -> np.ndarray:
    """The projection of rows [first_row, first_row + rows) of a ``height``-row image: the same
    eye rays through the same pixels, as an off-centre (4, 4) projection (for the rays; the
    G-buffer raster keeps the whole image's projection and offsets its viewport instead, so its
    pixel grid is the unbanded one; GL's float viewport transform may still round a sub-pixel
    edge the other way, see docs/platform-notes.md)."""
    centre = 1.0 - (2.0 * first_row + rows) / height  # the band's centre in the image's NDC y
    scale = rows / height
    out = np.array(proj, dtype=np.float64)
    out[1] = (proj[1] - centre * proj[3]) / scale
    return out


def light_defines(light: Light, cube: bool) -> dict[str, int]:
    """Compile-time switches for the light's kind and frustum layout."""
    return {
        "FRUSTUM_LAYOUT": LAYOUT_CUBE if cube else LAYOUT_CASCADES,
        "LIGHT_POSITIONAL": int(isinstance(light, (SpotLight, PointLight))),
        "LIGHT_SPOT": int(isinstance(light, SpotLight)),
    }
