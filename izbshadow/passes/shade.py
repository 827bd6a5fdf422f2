"""Pass 6: final render (paper 5.6)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl

from ..shaders import ShaderLibrary
from .common import BINDING_OCCLUDED, BINDING_PCF_LIT, BINDING_SAMPLES, FullscreenTriangle, set_uniforms

if TYPE_CHECKING:
    from ..frame import Frame


class ShadePass:
    """Lambert shading times visibility; also writes the final masks and pixel flags.

    Reads: G-buffer, sample kinds, occlusion masks (or the baseline's PCF fractions).
    Writes: ``frame.screen.color`` and ``frame.screen.mask`` (visibility, flags).
    """

    name = "shade"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self._triangles: dict[int, FullscreenTriangle] = {}

    def execute(self, frame: Frame, pcf: bool = False) -> None:
        settings = frame.settings
        defines = {**frame.light_defines, "SPP": settings.spp, "SHADOW_SOURCE_PCF": int(pcf)}
        program = self.shaders.program("fullscreen.vert", "shade.frag", defines=defines, label="izb.shade")
        set_uniforms(
            program,
            {
                **frame.uniforms,
                "u_light_color": frame.light.color,
                "u_ambient": settings.ambient,
                "u_background": tuple(float(c) for c in settings.background),
            },
        )
        if program.glo not in self._triangles:
            self._triangles[program.glo] = FullscreenTriangle(self.ctx, program)
        screen = frame.screen
        screen.output.use()
        self.ctx.viewport = (0, 0, frame.width, frame.height)
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND)
        screen.position.use(0)
        screen.normal.use(1)
        screen.albedo.use(2)
        screen.samples.bind_to_storage_buffer(BINDING_SAMPLES)
        screen.occluded.bind_to_storage_buffer(BINDING_OCCLUDED)
        screen.pcf_lit.bind_to_storage_buffer(BINDING_PCF_LIT)
        self._triangles[program.glo].draw()

    def release(self) -> None:
        for tri in self._triangles.values():
            tri.release()
        self._triangles.clear()
