"""Pass 5: light-space conservative raster, list walk and visibility tests (paper 5.5, 6.5-6.8)."""

from __future__ import annotations

import moderngl

from izbshadow.errors import IzbValueError
from izbshadow.gl.dispatch import set_uniforms
from izbshadow.gl.limits import GLLimits
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.passes.edge_masks import EdgeMaskTables
from izbshadow.pipeline.passes.light_walk import LightWalkPass
from izbshadow.pipeline.passes.list_walk import bind_walk_inputs, frustum_walk_uniforms, walk_defines
from izbshadow.pipeline.passes.triangle_cull import TriangleCullPass, culling_unavailable

GL_CONSERVATIVE_RASTERIZATION_NV = 0x9346
GL_DEPTH_CLAMP = 0x864F
# GL_NV_conservative_raster covers every pixel a primitive touches: half a pixel of dilation.
NV_DILATION = 0.5


def conservative_mode(setting: str, extensions: set[str]) -> str:
    """Resolve ``Settings.conservative`` for a context: ``"geometry"`` or ``"nv"``."""
    has_nv = "GL_NV_conservative_raster" in extensions
    if setting == "nv" and not has_nv:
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
    # Profiling only (bench/table2.py), masks are wrong unless "full": "no_walk" runs
    # the fragments but walks no list, "no_fragments" discards every fragment at once.
    PROFILE_STAGES = ("full", "no_walk", "no_fragments")

    def __init__(
        self,
        ctx: moderngl.Context,
        shaders: ShaderLibrary,
        limits: GLLimits,
        edge_masks: EdgeMaskTables,
        compute_walk: LightWalkPass,
    ) -> None:
        self.ctx = ctx
        # With light_walk="hybrid" it walks the small footprints and lists the rest for us.
        self.compute_walk = compute_walk
        self.shaders = shaders
        self.edge_masks = edge_masks
        self.profile_stage = "full"
        # One query, reused every frame: moderngl queries cannot be released individually.
        self.fragment_query = ctx.query(samples=True)
        self.cull = TriangleCullPass(ctx, shaders, limits)

    def execute(self, frame: Frame) -> None:
        """Rasterise the scene over the grid of the frustum at ``frame.frustum_index``; while
        the speed of light records (``frame.record``), also list every visibility test."""
        settings = frame.settings
        frustum = frame.frustum_index
        mode = conservative_mode(settings.conservative, set(self.ctx.extensions))
        hybrid = settings.light_walk == "hybrid"
        if hybrid and self.profile_stage != "full":
            raise IzbValueError(
                f"profile_stage={self.profile_stage!r} profiles the raster walk; the hybrid walk's "
                "compute part would still walk: render with light_walk='raster'"
            )
        no_culling = None if hybrid else culling_unavailable(frame, self.cull.limits)
        frame.counts.frustum_culling = "by the hybrid walk" if hybrid else no_culling or "on"
        defines = {
            **walk_defines(frame),
            "PROFILE_STAGE": self.PROFILE_STAGES.index(self.profile_stage),
            "CULLED": int(no_culling is None),
        }
        program = self.shaders.program(
            "light_raster.vert",
            "light_raster.frag",
            "light_raster.geom",
            defines,
            label="izb.light_raster",
        )
        grids = frame.grids
        uniforms = frustum_walk_uniforms(frame)
        cull_uniforms = dict(uniforms)  # the cull keeps what the full dilation may cover
        if mode == "nv":
            # The hardware covers every texel the emitted shape touches, i.e. it adds half a
            # texel: the geometry stage dilates by the rest, and the fragment stage's box
            # test must allow for the hardware's half texel too.
            uniforms["u_dilation"] = settings.effective_dilation - NV_DILATION
            uniforms["u_hardware_dilation"] = NV_DILATION
        else:
            uniforms["u_hardware_dilation"] = 0.0
        set_uniforms(program, uniforms)
        bind_walk_inputs(program, frame, self.edge_masks)
        fbo = grids.framebuffers[frustum]
        fbo.use()
        self.ctx.viewport = (0, 0, grids.resolution, grids.resolution)
        if settings.zcull:
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.depth_func = "<"
        else:
            self.ctx.disable(moderngl.DEPTH_TEST)
        # Fragment depths (lowered for rounding, or sloped) may leave [0, 1]: clamp, never clip.
        self.ctx.enable_direct(GL_DEPTH_CLAMP)
        fbo.depth_mask = False
        self.ctx.disable(moderngl.CULL_FACE)
        if mode == "nv":
            self.ctx.enable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)

        def draw() -> None:
            if hybrid:
                self.compute_walk.draw_hybrid(frame, self.cull, program)
            elif no_culling is None:
                self.cull.draw(frame, cull_uniforms, program)  # counts what it keeps on the GPU
            else:
                frame.scene_buffers.draw(program)
                frame.counts.light_triangles += frame.scene_buffers.triangle_count

        try:
            if settings.counters:
                # Fragments that survive early-z: the paper's "light-space fragments".
                with self.fragment_query:
                    draw()
                frame.counts.light_fragments += int(self.fragment_query.samples)
            else:
                draw()
        finally:
            if mode == "nv":
                self.ctx.disable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)
            self.ctx.disable_direct(GL_DEPTH_CLAMP)
            fbo.depth_mask = True
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    @property
    def nbytes(self) -> int:
        """Nothing of its own beyond the triangle cull's lists (counted apart)."""
        return 0

    def release(self) -> None:
        self.cull.release()
