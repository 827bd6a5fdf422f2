"""Pass 4: light-space culling prepass (paper 5.4)."""

from __future__ import annotations

import moderngl

from izbshadow.gl.dispatch import FullscreenTriangle, set_uniforms
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import Binding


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

    def execute(self, frame: Frame) -> None:
        """Fill the z-cull depth of the frustum at ``frame.frustum_index``."""
        grids = frame.grids
        frustum = frame.frustum_index
        fbo = grids.framebuffers[frustum]
        fbo.use()
        self.ctx.viewport = (0, 0, grids.resolution, grids.resolution)
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "1"  # always: the blit overwrites every texel
        fbo.depth_mask = True
        grids.furthest_depth.bind_to_storage_buffer(Binding.FURTHEST_DEPTH)
        uniforms = {"u_light_res": grids.resolution, "u_grid_offset": grids.grid_offset(frustum)}
        set_uniforms(self.program, uniforms)
        self.triangle.draw()

    @property
    def nbytes(self) -> int:
        return 0

    def release(self) -> None:
        self.triangle.release()
