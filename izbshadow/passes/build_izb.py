"""Pass 3: build the irregular z-buffer (paper 5.3, 6.2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import moderngl

from ..shaders import ShaderLibrary
from .common import dispatch_2d, groups_for, set_uniforms

if TYPE_CHECKING:
    from ..frame import Frame


class BuildIzbPass:
    """Clear the light grid, then insert every valid pixel into its texel's list.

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
        clear = self.shaders.compute("clear_izb.comp", label="izb.clear")
        set_uniforms(clear, frame.uniforms)
        lights.heads.bind_to_image(1, read=False, write=True)
        lights.zmax.bind_to_image(2, read=False, write=True)
        lights.list_length.bind_to_image(3, read=False, write=True)
        groups = groups_for(lights.resolution)
        dispatch_2d(clear, groups, groups)
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

        defines = {
            **frame.light_defines,
            "NL_CULLING": int(settings.nl_culling),
            "INSERT_NODES": int(insert_nodes and frame.frustum is not None),
            "COUNTERS": int(settings.counters),
        }
        build = self.shaders.compute("build_izb.comp", defines, label="izb.build")
        set_uniforms(build, frame.uniforms)
        screen = frame.screen
        screen.position.use(0)
        screen.normal.use(1)
        screen.samples.bind_to_image(0, read=False, write=True)
        lights.heads.bind_to_image(1, read=True, write=True)
        lights.zmax.bind_to_image(2, read=True, write=True)
        lights.list_length.bind_to_image(3, read=True, write=True)
        screen.next_nodes.bind_to_storage_buffer(0)
        screen.occluded.bind_to_storage_buffer(1)
        frame.buffers.counters.bind_to_storage_buffer(2)
        dispatch_2d(build, groups_for(frame.width), groups_for(frame.height))
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    def release(self) -> None:
        """Nothing of its own."""
