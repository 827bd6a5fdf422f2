"""Pass 3: build the irregular z-buffer (paper 5.3, 6.2)."""

from __future__ import annotations

import moderngl

from izbshadow.gl.dispatch import dispatch_2d, groups_for, set_uniforms
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import Binding
from izbshadow.pipeline.passes.gbuffer import use_gbuffer

#: Pixels a side that one build invocation inserts, its counters summed in registers before
#: the shared atomics (more would leave a GPU few threads to hide their latency with).
PIXELS_PER_SIDE = 4


class BuildIzbPass:
    """Clear the light grid and lists, then insert every valid pixel into its texel's list
    (one node per pixel at 1 spp; up to eight per pixel footprint at 8-32 spp).

    Reads: the G-buffer (positions, faces and their normals), ``frame.frusta``. Writes: the
    sample image (ray origins and pixel kinds), list heads and next pointers, per-texel
    furthest-node depth and list length, cleared occlusion masks, and the pixel and node
    counters.
    """

    name = "build_izb"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders

    def execute(self, frame: Frame) -> None:
        """Write the sample image; for the IZB also build the lists (the shadow-map baseline
        reads only the samples)."""
        settings = frame.settings
        insert_nodes = settings.method == "izb"
        grids = frame.grids
        # List lengths also guard drivers that cap loops (FramePlan.walk_limit).
        list_lengths = settings.counters or frame.plan.walk_limit is not None
        # Empty lists (head 0 = end of list), no furthest depth, zero lengths, no occlusion:
        # all zero bits, cleared by the driver (far cheaper than a compute clear). Next pointers need no
        # clear: a node's is written as it is linked, and only linked nodes are ever read.
        # The shadow-map baseline (no nodes) reads no grid: it leaves them as they are.
        cleared = [frame.screen.occluded]
        if insert_nodes:
            cleared += [grids.heads, grids.furthest_depth]
        if insert_nodes and list_lengths:
            cleared.append(grids.list_length)
        for buffer in cleared:
            buffer.clear()

        defines = {
            **frame.light_defines,
            "NL_CULLING": int(settings.nl_culling),
            "INSERT_NODES": int(insert_nodes and frame.lit_at_all),
            "COUNTERS": int(settings.counters),
            "LIST_LENGTHS": int(list_lengths),
            "PIXELS_PER_SIDE": PIXELS_PER_SIDE,
        }
        if settings.spp > 1:
            # Footprints with up to eight nodes per pixel (paper 6.1).
            defines["INSERTION_EXACT"] = int(settings.insertion == "exact")
            build = self.shaders.compute("build_izb_multi.comp", defines, label="izb.build_multi")
        else:
            build = self.shaders.compute("build_izb.comp", defines, label="izb.build")
        # Approximate insertion counts the footprints the raster's dilation cannot cover.
        set_uniforms(build, {**frame.uniforms, "u_raster_dilation": settings.effective_dilation})
        screen = frame.screen
        use_gbuffer(frame)
        screen.samples.bind_to_storage_buffer(Binding.SAMPLES)
        grids.heads.bind_to_storage_buffer(Binding.HEADS)
        grids.furthest_depth.bind_to_storage_buffer(Binding.FURTHEST_DEPTH)
        grids.list_length.bind_to_storage_buffer(Binding.LIST_LENGTH)
        screen.next_nodes.bind_to_storage_buffer(Binding.NEXT_NODES)
        screen.occluded.bind_to_storage_buffer(Binding.OCCLUDED)
        screen.frames.bind_to_storage_buffer(Binding.FRAMES)
        frame.fixed.counters.bind_to_storage_buffer(Binding.COUNTERS)
        # Both shaders run 8x8 invocations of PIXELS_PER_SIDE-square pixel blocks.
        side = 8 * PIXELS_PER_SIDE
        dispatch_2d(build, groups_for(frame.width, side), groups_for(frame.height, side))
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    @property
    def nbytes(self) -> int:
        return 0

    def release(self) -> None:
        """Nothing of its own."""
