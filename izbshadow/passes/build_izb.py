"""Pass 3: build the irregular z-buffer (paper 5.3, 6.2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl

from ..shaders import ShaderLibrary
from .common import (
    BINDING_COUNTERS,
    BINDING_FRAMES,
    BINDING_HEADS,
    BINDING_LIST_LENGTH,
    BINDING_NEXT_NODES,
    BINDING_OCCLUDED,
    BINDING_SAMPLES,
    BINDING_ZMAX,
    dispatch_2d,
    groups_for,
    set_uniforms,
)

if TYPE_CHECKING:
    from ..frame import Frame

#: Pixels a side that one build invocation inserts, its counters summed in registers before
#: the shared atomics: at 1080p on llvmpipe 4 takes 0.65-0.81x the pass time of 2 at 1 spp and
#: 0.87-0.90x at 32 spp (sunset, terrain; 8 gains a little more at 1 spp but leaves a GPU few
#: threads to hide its atomics' latency with).
PIXELS_PER_INVOCATION = 4


class BuildIzbPass:
    """Clear the light grid and lists, then insert every valid pixel into its texel's list
    (one node per pixel at 1 spp; up to eight per pixel footprint at 8-32 spp).

    Reads: G-buffer position and normal, ``frame.frustum``. Writes: the sample image (ray
    origins and pixel kinds), list heads and next pointers, per-texel furthest-node depth
    and list length, cleared occlusion masks, and the pixel and node counters.
    """

    name = "build_izb"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders

    def execute(self, frame: Frame, insert_nodes: bool = True) -> None:
        """Write the sample image; with ``insert_nodes`` also build the lists."""
        settings = frame.settings
        lights = frame.lights
        # List lengths also guard drivers that cap loops (see ShadowRenderer.walk_limit).
        list_lengths = settings.counters or frame.extra.get("walk_limit") is not None
        # Empty lists (head 0 = end of list), no furthest depth, zero lengths, no occlusion:
        # all zero bits, cleared by the driver (~20x a compute clear). Next pointers need no
        # clear: a node's is written as it is linked, and only linked nodes are ever read.
        # The shadow-map baseline (no nodes) reads no grid: it leaves them as they are.
        cleared = [frame.screen.occluded]
        if insert_nodes:
            cleared += [lights.heads, lights.zmax]
        if insert_nodes and list_lengths:
            cleared.append(lights.list_length)
        for buffer in cleared:
            buffer.clear()

        defines = {
            **frame.light_defines,
            "NL_CULLING": int(settings.nl_culling),
            "INSERT_NODES": int(insert_nodes and frame.lit_at_all),
            "COUNTERS": int(settings.counters),
            "LIST_LENGTHS": int(list_lengths),
            "PIXELS_PER_SIDE": PIXELS_PER_INVOCATION,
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
        screen.position.use(0)
        screen.normal.use(1)
        screen.samples.bind_to_storage_buffer(BINDING_SAMPLES)
        self._bind_light_grid(frame)
        screen.next_nodes.bind_to_storage_buffer(BINDING_NEXT_NODES)
        screen.occluded.bind_to_storage_buffer(BINDING_OCCLUDED)
        screen.frames.bind_to_storage_buffer(BINDING_FRAMES)
        frame.buffers.counters.bind_to_storage_buffer(BINDING_COUNTERS)
        # Both shaders run 8x8 invocations of PIXELS_PER_INVOCATION-square pixel blocks.
        side = 8 * PIXELS_PER_INVOCATION
        dispatch_2d(build, groups_for(frame.width, side), groups_for(frame.height, side))
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    @staticmethod
    def _bind_light_grid(frame: Frame) -> None:
        frame.lights.heads.bind_to_storage_buffer(BINDING_HEADS)
        frame.lights.zmax.bind_to_storage_buffer(BINDING_ZMAX)
        frame.lights.list_length.bind_to_storage_buffer(BINDING_LIST_LENGTH)

    def release(self) -> None:
        """Nothing of its own."""
