"""Pass 5: light-space conservative raster, list walk and visibility tests (paper 5.5, 6.5-6.8)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl

from ..shaders import ShaderLibrary
from .common import set_uniforms

if TYPE_CHECKING:
    from ..frame import Frame

GL_CONSERVATIVE_RASTERIZATION_NV = 0x9346


def conservative_mode(setting: str, extensions: set[str]) -> str:
    """Resolve ``Settings.conservative`` for a context: ``"geometry"`` or ``"nv"``."""
    has_nv = "GL_NV_conservative_raster" in extensions
    if setting == "nv" and not has_nv:
        from ..errors import IzbValueError

        raise IzbValueError(
            "conservative='nv' needs GL_NV_conservative_raster, which this context lacks; "
            "use conservative='geometry' (or 'auto')"
        )
    # "auto" stays on the geometry-shader path: it is the one verified against Embree here.
    return "nv" if setting == "nv" else "geometry"


class LightRasterPass:
    """Rasterise every triangle conservatively over the light grid; each fragment walks its
    texel's list and tests the listed pixels' shadow rays against the triangle.

    Reads: the list heads, next pointers, sample image, z-cull depth. Writes: occlusion masks,
    unlinked nodes, and the fragment / test / update / removal counters.
    """

    name = "light_raster"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders

    def execute(self, frame: Frame) -> None:
        settings = frame.settings
        mode = conservative_mode(settings.conservative, set(self.ctx.extensions))
        defines = {
            **frame.light_defines,
            "NODE_REMOVAL": int(settings.node_removal),
            "SKIP_UNCHANGED": int(settings.skip_unchanged_masks),
            "PIPELINED": int(settings.pipelining),
            "COUNTERS": int(settings.counters),
        }
        program = self.shaders.program(
            "light_raster.vert",
            "light_raster.frag",
            "light_raster.geom",
            defines,
            label="izb.light_raster",
        )
        dilation = settings.effective_dilation if mode == "geometry" else 0.0
        set_uniforms(program, {**frame.uniforms, "u_dilation": dilation})
        lights = frame.lights
        fbo = lights.framebuffer
        fbo.use()
        self.ctx.viewport = (0, 0, lights.resolution, lights.resolution)
        if settings.zcull:
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.depth_func = "<"
        else:
            self.ctx.disable(moderngl.DEPTH_TEST)
        fbo.depth_mask = False
        self.ctx.disable(moderngl.CULL_FACE)
        frame.screen.samples.bind_to_image(0, read=True, write=False)
        lights.heads.bind_to_image(1, read=True, write=True)
        frame.screen.next_nodes.bind_to_storage_buffer(0)
        frame.screen.occluded.bind_to_storage_buffer(1)
        frame.buffers.counters.bind_to_storage_buffer(2)
        if mode == "nv":
            self.ctx.enable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)
        try:
            frame.scene.draw(program)
        finally:
            if mode == "nv":
                self.ctx.disable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)
            fbo.depth_mask = True
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    def release(self) -> None:
        """Nothing of its own."""
