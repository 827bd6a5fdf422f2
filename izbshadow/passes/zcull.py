"""Pass 4: light-space culling prepass (paper 5.4)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl

from ..shaders import ShaderLibrary
from .common import BINDING_ZMAX, FullscreenTriangle

if TYPE_CHECKING:
    from ..frame import Frame


class ZCullPass:
    """Write each texel's furthest node depth (0 where empty) into the light depth buffer.

    Reads: the per-texel furthest-node depth. Writes: the z-cull depth buffer that the
    light raster's early-z tests against.
    """

    name = "zcull"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.program = shaders.program("fullscreen.vert", "zcull.frag", label="izb.zcull")
        self.triangle = FullscreenTriangle(ctx, self.program)

    def execute(self, frame: Frame, frustum: int) -> None:
        lights = frame.lights
        fbo = lights.framebuffers[frustum]
        fbo.use()
        self.ctx.viewport = (0, 0, lights.resolution, lights.resolution)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "1"  # always: the blit overwrites every texel
        fbo.depth_mask = True
        lights.zmax.bind_to_storage_buffer(BINDING_ZMAX)
        self.program["u_light_res"].value = lights.resolution
        self.program["u_grid_offset"].value = lights.grid_offset(frustum)
        self.triangle.draw()

    def release(self) -> None:
        self.triangle.release()
