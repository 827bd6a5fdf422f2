"""Pass 1: eye-space z-prepass and G-buffer (paper 5.1)."""

from __future__ import annotations

import moderngl

from izbshadow.gl.dispatch import set_uniforms
from izbshadow.gl.limits import GLLimits
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import Binding


class GBufferPass:
    """Rasterise the scene from the camera: scene-local position, camera-facing normal, colour.

    Reads: the scene's triangles. Writes: ``frame.screen.gbuffer`` (position, normal, albedo).
    """

    name = "gbuffer"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary, limits: GLLimits) -> None:
        self.ctx = ctx
        self.shaders = shaders
        # Per-face colours and normals are storage blocks: a scene larger than one block holds
        # is drawn in chunks (SceneBuffers.draw_with_faces).
        self.max_block_bytes = limits.max_block_bytes

    def execute(self, frame: Frame) -> None:
        program = self.shaders.program("gbuffer.vert", "gbuffer.frag", label="izb.gbuffer")
        set_uniforms(program, {"u_view_proj": frame.view_proj_local, **frame.uniforms})
        frame.screen.clear_gbuffer()
        fbo = frame.screen.gbuffer
        fbo.use()
        self.ctx.viewport = frame.gbuffer_viewport
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.CULL_FACE)
        self.ctx.depth_func = "<"
        fbo.depth_mask = True
        frame.scene_buffers.draw_with_faces(
            program, Binding.FACE_COLORS, Binding.FACE_NORMALS, self.max_block_bytes
        )

    @property
    def nbytes(self) -> int:
        return 0

    def release(self) -> None:
        """Nothing of its own: programs belong to the shader library, targets to the renderer."""
