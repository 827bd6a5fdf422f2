"""Pass 5: light-space conservative raster, list walk and visibility tests (paper 5.5, 6.5-6.8)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl
import numpy as np

from ..sampling import build_edge_mask_table
from ..settings import Settings
from ..shaders import ShaderLibrary
from .common import (
    BINDING_COUNTERS,
    BINDING_EDGE_MASKS,
    BINDING_FRAMES,
    BINDING_HEADS,
    BINDING_NEXT_NODES,
    BINDING_OCCLUDED,
    BINDING_SAMPLES,
    BINDING_TEST_RECORDS,
    set_uniforms,
)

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
    # Profiling only (bench/raster_breakdown.py), masks are wrong unless "full": "no_walk" runs
    # the fragments but walks no list, "no_fragments" discards every fragment at once.
    PROFILE_STAGES = ("full", "no_walk", "no_fragments")

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.profile_stage = "full"
        # One query, reused every frame: moderngl queries cannot be released individually.
        self.fragment_query = ctx.query(samples=True)
        self._tables: dict[tuple, moderngl.Buffer] = {}

    def execute(self, frame: Frame, frustum: int, record: moderngl.Buffer | None = None) -> None:
        """Rasterise the scene over one light frustum's grid; with ``record`` (a test-record
        buffer), also list every visibility test for the speed-of-light pass."""
        settings = frame.settings
        fitted = frame.frusta[frustum]
        assert fitted is not None
        mode = conservative_mode(settings.conservative, set(self.ctx.extensions))
        defines = {
            **frame.light_defines,
            "NODE_REMOVAL": int(settings.node_removal),
            "SKIP_UNCHANGED": int(settings.skip_unchanged_masks),
            "PIPELINED": int(settings.pipelining),
            "COUNTERS": int(settings.counters),
            "SPP": settings.spp,
            "RECORD_TESTS": int(record is not None),
            "PROFILE_STAGE": self.PROFILE_STAGES.index(self.profile_stage),
        }
        if settings.spp > 1:
            defines["MASK_TEST_EXACT"] = int(settings.mask_test == "exact")
        program = self.shaders.program(
            "light_raster.vert",
            "light_raster.frag",
            "light_raster.geom",
            defines,
            label="izb.light_raster",
        )
        dilation = settings.effective_dilation if mode == "geometry" else 0.0
        lights = frame.lights
        set_uniforms(
            program,
            {
                **frame.uniforms,
                "u_dilation": dilation,
                "u_light_matrix": fitted.matrix,
                "u_clip_w": fitted.clip_w,
                "u_grid_offset": lights.grid_offset(frustum),
            },
        )
        if settings.spp > 1 and "u_sample_offsets" in program:
            program["u_sample_offsets"].write(np.ascontiguousarray(settings.pattern, np.float32).tobytes())
        fbo = lights.framebuffers[frustum]
        fbo.use()
        self.ctx.viewport = (0, 0, lights.resolution, lights.resolution)
        if settings.zcull:
            self.ctx.enable(moderngl.DEPTH_TEST)
            self.ctx.depth_func = "<"
        else:
            self.ctx.disable(moderngl.DEPTH_TEST)
        fbo.depth_mask = False
        self.ctx.disable(moderngl.CULL_FACE)
        frame.screen.samples.bind_to_storage_buffer(BINDING_SAMPLES)
        lights.heads.bind_to_storage_buffer(BINDING_HEADS)
        frame.screen.next_nodes.bind_to_storage_buffer(BINDING_NEXT_NODES)
        frame.screen.occluded.bind_to_storage_buffer(BINDING_OCCLUDED)
        frame.buffers.counters.bind_to_storage_buffer(BINDING_COUNTERS)
        if record is not None:
            record.bind_to_storage_buffer(BINDING_TEST_RECORDS)
            program["u_record_capacity"].value = (record.size - 8) // 8
        if settings.spp > 1:
            frame.screen.frames.bind_to_storage_buffer(BINDING_FRAMES)
            self.edge_mask_buffer(settings).bind_to_storage_buffer(BINDING_EDGE_MASKS)
            set_uniforms(program, {"u_edge_mask_size": tuple(settings.lut_resolution[::-1])})
        if mode == "nv":
            self.ctx.enable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)
        try:
            if settings.counters:
                # Fragments that survive early-z: the paper's "light-space fragments".
                with self.fragment_query:
                    frame.scene.draw(program)
                frame.extra["light_fragments"] = frame.extra.get("light_fragments", 0) + int(
                    self.fragment_query.samples
                )
            else:
                frame.scene.draw(program)
        finally:
            if mode == "nv":
                self.ctx.disable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)
            fbo.depth_mask = True
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    def edge_mask_buffer(self, settings: Settings) -> moderngl.Buffer:
        """The edge-mask table (angles x distances, row-major) for the settings' sample
        pattern, built once and kept."""
        key = (settings.spp, settings.sample_pattern, settings.lut_resolution)
        if key not in self._tables:
            table = build_edge_mask_table(settings.pattern, settings.lut_resolution)
            self._tables[key] = self.ctx.buffer(np.ascontiguousarray(table.masks, np.uint32).tobytes())
        return self._tables[key]

    def release(self) -> None:
        for table in self._tables.values():
            table.release()
        self._tables.clear()
