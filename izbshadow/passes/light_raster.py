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
from .triangle_cull import TriangleCullPass, culling_unavailable

if TYPE_CHECKING:
    from ..frame import Frame

GL_CONSERVATIVE_RASTERIZATION_NV = 0x9346
GL_DEPTH_CLAMP = 0x864F


def sloped_zcull(frame: Frame) -> bool:
    """Whether the z-cull compares each texel with the occluder's own sloped depth
    (``Settings.sloped_zcull``; common/light_footprint.glsl): 1 spp, directional lights, with
    the z-cull on. Elsewhere it compares the occluder's nearest depth."""
    settings = frame.settings
    directional = not frame.light_defines["LIGHT_POSITIONAL"]
    return settings.sloped_zcull and settings.zcull and settings.spp == 1 and directional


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


Program = moderngl.Program | moderngl.ComputeShader
# GL_NV_conservative_raster covers every pixel a primitive touches: half a pixel of dilation.
NV_DILATION = 0.5


def walk_defines(frame: Frame, record: moderngl.Buffer | None = None) -> dict[str, int]:
    """The list walk's switches (common/list_walk.glsl, common/visibility_test.glsl), shared by
    the raster and the compute walk."""
    settings = frame.settings
    defines = {
        **frame.light_defines,
        "NODE_REMOVAL": int(settings.node_removal),
        "SKIP_UNCHANGED": int(settings.skip_unchanged_masks),
        "PIPELINED": int(settings.pipelining),
        "PLANE_CULLING": int(settings.plane_culling),
        "SLOPED_ZCULL": int(sloped_zcull(frame)),
        "COUNTERS": int(settings.counters),
        "SPP": settings.spp,
        "RECORD_TESTS": int(record is not None),
        "LOOP_CANARY": int(frame.loop_canary),
    }
    if settings.spp > 1:
        defines["MASK_TEST_EXACT"] = int(settings.mask_test == "exact")
    return defines


def frustum_walk_uniforms(frame: Frame, frustum: int) -> dict:
    """The uniforms of one light frustum's footprints (common/light_footprint.glsl)."""
    fitted = frame.frusta[frustum]
    assert fitted is not None
    return {
        **frame.uniforms,
        "u_dilation": frame.settings.effective_dilation,
        "u_light_matrix": fitted.matrix,
        "u_clip_w": fitted.clip_w,
        "u_grid_offset": frame.lights.grid_offset(frustum),
        **sample_box_uniforms(fitted.sample_box, frame.uniforms["u_eye_local"], frame.settings.spp),
    }


# A box no plane has in front of it (common/light_footprint.glsl's samples_in_front).
_NO_BOX = (np.full(3, -1e30), np.full(3, 1e30))


def sample_box_uniforms(box: np.ndarray | None, eye_local: object, spp: int) -> dict:
    """The plane cull's uniforms (common/light_footprint.glsl's samples_in_front): the
    frustum's (2, 3) box of tested points, scene-local, and per axis the largest |coordinate|
    its visibility tests evaluate a plane at: the box's, and at 8-32 spp also the camera's
    (those tests start from its position)."""
    lo, hi = _NO_BOX if box is None else (np.asarray(box[0]), np.asarray(box[1]))
    extent = np.maximum(np.abs(lo), np.abs(hi))
    if spp > 1:
        extent = np.maximum(extent, np.abs(np.asarray(eye_local, np.float64)))
    return {"u_sample_box_lo": tuple(lo), "u_sample_box_hi": tuple(hi), "u_sample_extent": tuple(extent)}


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
    KEPT_TABLES = 2  # edge-mask tables kept on the GPU (two spp or patterns alternating)

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.profile_stage = "full"
        # One query, reused every frame: moderngl queries cannot be released individually.
        self.fragment_query = ctx.query(samples=True)
        self._tables: dict[tuple, moderngl.Buffer] = {}
        self.cull = TriangleCullPass(ctx, shaders)

    def execute(self, frame: Frame, frustum: int, record: moderngl.Buffer | None = None) -> None:
        """Rasterise the scene over one light frustum's grid; with ``record`` (a test-record
        buffer), also list every visibility test for the speed-of-light pass."""
        settings = frame.settings
        mode = conservative_mode(settings.conservative, set(self.ctx.extensions))
        no_culling = culling_unavailable(frame, self.cull.limits)
        frame.extra["frustum_culling"] = no_culling or "on"
        defines = {
            **walk_defines(frame, record),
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
        lights = frame.lights
        uniforms = frustum_walk_uniforms(frame, frustum)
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
        self.bind_walk_inputs(program, frame, record)
        fbo = lights.framebuffers[frustum]
        fbo.use()
        self.ctx.viewport = (0, 0, lights.resolution, lights.resolution)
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
            if no_culling is None:
                self.cull.draw(frame, cull_uniforms, program)  # counts what it keeps on the GPU
            else:
                frame.scene.draw(program)
                frame.extra["light_triangles"] = (
                    frame.extra.get("light_triangles", 0) + frame.scene.triangle_count
                )

        try:
            if settings.counters:
                # Fragments that survive early-z: the paper's "light-space fragments".
                with self.fragment_query:
                    draw()
                frame.extra["light_fragments"] = frame.extra.get("light_fragments", 0) + int(
                    self.fragment_query.samples
                )
            else:
                draw()
        finally:
            if mode == "nv":
                self.ctx.disable_direct(GL_CONSERVATIVE_RASTERIZATION_NV)
            self.ctx.disable_direct(GL_DEPTH_CLAMP)
            fbo.depth_mask = True
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    def bind_walk_inputs(self, program: Program, frame: Frame, record: moderngl.Buffer | None = None) -> None:
        """Bind what a list walk reads and writes (common/list_walk.glsl), the test records
        with ``record``, and the multi-sample inputs; shared with the compute walk."""
        frame.screen.samples.bind_to_storage_buffer(BINDING_SAMPLES)
        frame.lights.heads.bind_to_storage_buffer(BINDING_HEADS)
        frame.screen.next_nodes.bind_to_storage_buffer(BINDING_NEXT_NODES)
        frame.screen.occluded.bind_to_storage_buffer(BINDING_OCCLUDED)
        frame.buffers.counters.bind_to_storage_buffer(BINDING_COUNTERS)
        if record is not None:
            record.bind_to_storage_buffer(BINDING_TEST_RECORDS)
            set_uniforms(program, {"u_record_capacity": (record.size - 8) // 8})
        self.bind_multisample(program, frame)

    def bind_multisample(self, program: Program, frame: Frame) -> None:
        """At 8-32 spp: the footprint frames, the edge-mask table and the sample offsets that
        common/visibility_test.glsl reads (nothing at 1 spp)."""
        settings = frame.settings
        if settings.spp == 1:
            return
        frame.screen.frames.bind_to_storage_buffer(BINDING_FRAMES)
        self.edge_mask_buffer(settings).bind_to_storage_buffer(BINDING_EDGE_MASKS)
        set_uniforms(program, {"u_edge_mask_size": tuple(settings.lut_resolution[::-1])})
        if "u_sample_offsets" in program:
            program["u_sample_offsets"].write(np.ascontiguousarray(settings.pattern, np.float32).tobytes())

    def edge_mask_buffer(self, settings: Settings) -> moderngl.Buffer:
        """The edge-mask table (angles x distances, row-major) for the settings' sample
        pattern, built once and kept: the last ``KEPT_TABLES`` in use (4 MiB each at the
        default 1024²), so a sweep over random patterns does not pile them up."""
        key = (settings.spp, settings.sample_pattern, settings.lut_resolution)
        table = self._tables.pop(key, None)
        if table is None:
            masks = build_edge_mask_table(settings.pattern, settings.lut_resolution).masks
            table = self.ctx.buffer(np.ascontiguousarray(masks, np.uint32).tobytes())
        self._tables[key] = table  # most recently used last
        while len(self._tables) > self.KEPT_TABLES:
            self._tables.pop(next(iter(self._tables))).release()
        return table

    @property
    def nbytes(self) -> int:
        """Bytes of the edge-mask tables held (the triangle cull counts its own)."""
        return sum(table.size for table in self._tables.values())

    def release(self) -> None:
        self.cull.release()
        for table in self._tables.values():
            table.release()
        self._tables.clear()
