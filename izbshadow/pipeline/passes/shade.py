"""Pass 6: final render (paper 5.6)."""

from __future__ import annotations

import math

import moderngl

from izbshadow.gl.dispatch import FullscreenTriangle, set_uniforms
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.lights import Light, PointLight, SpotLight
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import Binding, Unit
from izbshadow.pipeline.passes.gbuffer import shade_writes_normals, use_gbuffer
from izbshadow.settings import Settings


def shade_writes_shadow_free(settings: Settings) -> bool:
    """Whether the shade pass also draws RenderResult.shadow_free (when it is read back)."""
    return settings.outputs is None or "shadow_free" in settings.outputs


def light_shading_uniforms(light: Light) -> dict[str, object]:
    """The shade pass's light: colour times intensity, falloff, range and the cone's inner edge
    (glsl/shade.frag's light_attenuation)."""
    uniforms: dict[str, object] = {"u_light_color": tuple(float(c) * light.intensity for c in light.color)}
    if isinstance(light, (PointLight, SpotLight)):
        uniforms["u_inverse_square"] = 1.0 if light.falloff == "inverse_square" else 0.0
        uniforms["u_light_range"] = light.range or 0.0
    if isinstance(light, SpotLight):
        uniforms["u_spot_inner_cos"] = math.cos(math.radians(light.inner_angle) / 2.0)
    return uniforms


class ShadePass:
    """Lambert shading times visibility (unless ``Settings.outputs`` leaves out color); also
    writes the final masks and pixel flags, and the normal image when it is read back.

    Reads: G-buffer, sample kinds, occlusion masks (or the baseline's PCF fractions).
    Writes: ``frame.screen.color``, ``frame.screen.mask`` (visibility, flags) and
    ``frame.screen.normal`` (see :func:`shade_writes_normals`).
    """

    name = "shade"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self._triangles: dict[int, FullscreenTriangle] = {}

    def execute(self, frame: Frame) -> None:
        settings = frame.settings
        # The shadow-map baseline's lit fractions where it ran (something faces the light).
        pcf = settings.method != "izb" and frame.lit_at_all
        # Without color in the outputs only the masks and flags are written; the normal image
        # only when it is read back.
        shadow_free = shade_writes_shadow_free(settings)
        color = settings.outputs is None or "color" in settings.outputs or shadow_free
        normal = shade_writes_normals(settings)
        defines = {
            **frame.light_defines,
            "SPP": settings.spp,
            "SHADOW_SOURCE_PCF": int(pcf),
            "SHADE_COLOR": int(color),
            "SHADE_NORMAL": int(normal),
            "SHADE_SHADOW_FREE": int(shadow_free),
            "SHADING": int(frame.scene_buffers.shading_attributes),
            "SURFACE_DATA": int(frame.scene_buffers.surface is not None),
        }
        program = self.shaders.program("fullscreen.vert", "shade.frag", defines=defines, label="izb.shade")
        set_uniforms(
            program,
            {
                **frame.uniforms,
                **light_shading_uniforms(frame.light),
                "u_ambient": settings.ambient,
                # Lights after the first add their direct light only (Pipeline.render_lights).
                "u_ambient_term": 1.0 if frame.light_index == 0 else 0.0,
                "u_background": tuple(float(c) for c in settings.background)
                if frame.light_index == 0
                else (0.0,) * 3,
            },
        )
        if program.glo not in self._triangles:
            self._triangles[program.glo] = FullscreenTriangle(self.ctx, program)
        screen = frame.screen
        screen.output_for(normal, shadow_free, color).use()
        self.ctx.viewport = (0, 0, frame.width, frame.height)
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND)
        use_gbuffer(frame)
        if frame.scene_buffers.shading_attributes:
            screen.shading_texture.use(Unit.GSHADING)
        if frame.scene_buffers.surface is not None:
            frame.scene_buffers.surface.bind(program)
        screen.samples.bind_to_storage_buffer(Binding.SAMPLES)
        screen.occluded.bind_to_storage_buffer(Binding.OCCLUDED)
        screen.pcf_lit.bind_to_storage_buffer(Binding.PCF_LIT)
        self._triangles[program.glo].draw()

    @property
    def nbytes(self) -> int:
        return 0

    def release(self) -> None:
        for tri in self._triangles.values():
            tri.release()
        self._triangles.clear()
