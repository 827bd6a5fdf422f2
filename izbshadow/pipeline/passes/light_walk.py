"""Pass 5 on compute: the light-space raster's footprints and list walks without the raster
pipeline (``Settings.light_walk``).

A thread per triangle finds its conservative light-space footprint, the same texels the
raster's geometry stage would cover (glsl/common/light_footprint.glsl), and walks the lists of
small footprints itself; large footprints are stored, a group per footprint lists the
16 x 16-texel tiles it touches, and a group per listed tile walks them. Z-cull reads the
furthest-node depths directly, so there is no z-cull prepass. For GPUs whose graphics pipeline
is a small part of the chip, and on llvmpipe for small light grids, where it spares the
single-threaded geometry stage; over large grids llvmpipe's early-z visits texels far more
cheaply (docs/platform-notes.md).
"""

from __future__ import annotations

from dataclasses import replace

import moderngl
import numpy as np

from izbshadow.errors import IzbLimitError
from izbshadow.gl.buffers import ReusedBuffer
from izbshadow.gl.dispatch import dispatch_linear, set_uniforms
from izbshadow.gl.limits import GLLimits
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import (
    LARGE_FOOTPRINT_BYTES,
    TILE_RECORD_BYTES,
    WALK_TILE_SIDE,
    Binding,
    WalkStage,
)
from izbshadow.pipeline.passes.edge_masks import EdgeMaskTables
from izbshadow.pipeline.passes.list_walk import bind_walk_inputs, frustum_walk_uniforms, walk_defines
from izbshadow.pipeline.passes.triangle_cull import TriangleCullPass
from izbshadow.pipeline.plan import compute_walk_unavailable
from izbshadow.pipeline.scene_buffers import bind_index_chunks, triangles_per_chunk

# Footprints of at most this many texels are walked by their triangle's own thread (with
# light_walk="hybrid" the larger ones go to the light raster).
INLINE_TEXELS = 256
FIRST_TILE_CAPACITY = 1 << 16

Stages = dict[tuple[WalkStage, int], moderngl.ComputeShader]


class LightWalkPass:
    """Walk every triangle's conservative light-space footprint on compute; each texel that
    may hold a shadowed node walks its list and tests the listed pixels (as LightRasterPass).

    Reads: the scene's indices and positions, list heads, next pointers, furthest-node depths,
    the sample image. Writes: occlusion masks, unlinked nodes, the fragment / test / update /
    removal counters. Owns the tile list.
    """

    name = "light_walk"

    def __init__(
        self, ctx: moderngl.Context, shaders: ShaderLibrary, limits: GLLimits, edge_masks: EdgeMaskTables
    ) -> None:
        self.ctx = ctx
        self.shaders = shaders
        self.edge_masks = edge_masks
        self.limits = limits
        max_block_bytes = limits.max_block_bytes
        self.max_block_bytes = max_block_bytes
        self.max_bindings = limits.storage_bindings
        # Indices are bound a chunk of triangles at a time, each chunk one storage block.
        self.chunk_triangles = triangles_per_chunk(max_block_bytes)
        # The tile list is one storage block too: (count, pad) and 8 bytes a tile.
        self.max_tiles = (max_block_bytes - 8) // TILE_RECORD_BYTES
        self.max_large = max_block_bytes // LARGE_FOOTPRINT_BYTES
        self.tiles = ReusedBuffer(ctx)
        self.tile_capacity = 0
        self.larges = ReusedBuffer(ctx)  # each large footprint, stored once
        self.large_capacity = 0
        self.tile_depths = ReusedBuffer(ctx)  # each grid tile's furthest node
        self.tile_overflows = 0  # times a footprint or tile list had to grow (and was filled again)

    def check_fits(self, frame: Frame) -> None:
        """Refuse, clearly, a scene or a GL the walk cannot run on (``compute_walk_unavailable``)."""
        limits = replace(
            self.limits, storage_bindings=self.max_bindings, max_block_bytes=self.max_block_bytes
        )
        walk = frame.settings.light_walk
        assert walk is not None  # the plan resolves it
        why = compute_walk_unavailable(limits, frame.scene_buffers.vertices.size, walk)
        if why is not None:
            raise IzbLimitError(why)

    def execute(self, frame: Frame) -> None:
        """Walk the grid of the frustum at ``frame.frustum_index``; while the speed of light
        records (``frame.record``), also list every visibility test."""
        settings = frame.settings
        self.check_fits(frame)
        # Its thread per triangle makes the footprint test itself: nothing to cull before it.
        frame.counts.frustum_culling = "not used by light_walk='compute'"
        defines = {**walk_defines(frame), "ZCULL": int(settings.zcull), "HYBRID": 0}
        grids = frame.grids
        uniforms = {**frustum_walk_uniforms(frame), "u_inline_texels": INLINE_TEXELS}
        stages = {
            (stage, inline): self.shaders.compute(
                "light_walk.comp",
                {**defines, "STAGE": stage, "INLINE_WALKS": inline},
                label="izb.light_walk",
            )
            for stage, inline in (
                (WalkStage.TRIANGLES, 1),
                (WalkStage.TRIANGLES, 0),
                (WalkStage.WALK_TILES, 1),
                (WalkStage.TILE_DEPTHS, 1),
                (WalkStage.LIST_TILES, 1),
            )
        }
        for shader in stages.values():
            set_uniforms(shader, uniforms)
            bind_walk_inputs(shader, frame, self.edge_masks)  # buffers (bound again: cheap) and uniforms
        grids.furthest_depth.bind_to_storage_buffer(Binding.FURTHEST_DEPTH)
        frame.scene_buffers.vertices.bind_to_storage_buffer(Binding.SCENE_POSITIONS)

        if settings.zcull:
            # Each tile's furthest node first, so the triangles list no tile z-cull would empty.
            tile = WALK_TILE_SIDE
            grid_tiles = ((grids.resolution + tile - 1) // tile) ** 2
            self._tile_depth_buffer(grid_tiles).bind_to_storage_buffer(Binding.WALK_TILE_DEPTHS)
            dispatch_linear(stages[(WalkStage.TILE_DEPTHS, 1)], grid_tiles, 64)
            self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

        scene = frame.scene_buffers
        for first, triangles in bind_index_chunks(scene.indices, scene.triangle_count, self.chunk_triangles):
            listed = self._walk_chunk(stages, first, triangles)
            frame.counts.light_walk_tiles = (frame.counts.light_walk_tiles or 0) + listed

    def draw_hybrid(self, frame: Frame, cull: TriangleCullPass, program: moderngl.Program) -> None:
        """``light_walk="hybrid"`` over the frustum at ``frame.frustum_index``: walk the
        footprints of at most INLINE_TEXELS texels here, and list the larger ones'
        triangles for ``program`` (the light raster's, reading the kept triangles) to draw."""
        self.check_fits(frame)
        settings = frame.settings
        defines = {
            **walk_defines(frame),
            "ZCULL": int(settings.zcull),
            "STAGE": WalkStage.TRIANGLES,
            "INLINE_WALKS": 1,
            "HYBRID": 1,
        }
        shader = self.shaders.compute("light_walk.comp", defines, label="izb.light_walk.hybrid")
        set_uniforms(
            shader,
            {
                **frustum_walk_uniforms(frame),
                "u_inline_texels": INLINE_TEXELS,
                "u_first_listed": 0,
                "u_large_capacity": 0,
            },
        )
        bind_walk_inputs(shader, frame, self.edge_masks)
        frame.grids.furthest_depth.bind_to_storage_buffer(Binding.FURTHEST_DEPTH)

        def list_chunk(first: int, triangles: int) -> None:
            set_uniforms(shader, {"u_triangles": triangles, "u_first_triangle": first})
            dispatch_linear(shader, triangles, 64)
            self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

        cull.draw_listed(frame, program, list_chunk)

    def _walk_chunk(self, stages: Stages, first: int, triangles: int) -> int:
        """Stage 0 over one chunk of triangles (walking the small footprints, storing the large
        ones), then the large footprints' tiles. When the footprint list was too short, the
        large ones are stored again in a longer list (or in parts of the chunk, when one
        storage block cannot hold them), without walking the small ones twice. Returns the
        tiles listed."""
        larges = self._store_large(stages[(WalkStage.TRIANGLES, 1)], first, 0, triangles)
        if larges <= self.large_capacity:
            return self._walk_large(stages, 0, larges)
        self.tile_overflows += 1
        return self._walk_range(stages, first, 0, triangles, larges)

    def _walk_range(self, stages: Stages, first: int, start: int, end: int, larges: int) -> int:
        """Store and walk the large footprints of the chunk's triangles [start, end), of which
        there are ``larges``; halves of the range while one storage block cannot hold them."""
        if larges > self.max_large and end - start > 1:
            mid = (start + end) // 2
            walked = 0
            for a, b in ((start, mid), (mid, end)):
                stored = self._store_large(stages[(WalkStage.TRIANGLES, 0)], first, a, b)
                walked += (
                    self._walk_large(stages, 0, stored)
                    if stored <= self.large_capacity
                    else self._walk_range(stages, first, a, b, stored)
                )
            return walked
        self._grow((0, larges))
        self._store_large(stages[(WalkStage.TRIANGLES, 0)], first, start, end)
        return self._walk_large(stages, 0, larges)

    def _walk_large(self, stages: Stages, start: int, end: int) -> int:
        """List the tiles of stored footprints [start, end) and walk them;
        halves of the footprints while one storage block cannot hold their tiles."""
        tiles = self._list_tiles(stages[(WalkStage.LIST_TILES, 1)], start, end)
        if tiles > self.tile_capacity:
            if tiles > self.max_tiles and end - start > 1:
                mid = (start + end) // 2
                return self._walk_large(stages, start, mid) + self._walk_large(stages, mid, end)
            if tiles > self.max_tiles:
                raise IzbLimitError(
                    f"light_walk='compute': one triangle's footprint needs {tiles:,} tiles, more than "
                    f"a storage block holds ({self.max_tiles:,}); lower light_resolution or use "
                    "light_walk='raster'"
                )
            self.tile_overflows += 1
            self._grow((tiles, 0))
            self._list_tiles(stages[(WalkStage.LIST_TILES, 1)], start, end)
        if tiles:
            walk = stages[(WalkStage.WALK_TILES, 1)]
            set_uniforms(walk, {"u_tiles": tiles})
            dispatch_linear(walk, tiles, 1)
            self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)
        return tiles

    def _store_large(self, shader: moderngl.ComputeShader, first: int, start: int, end: int) -> int:
        """The triangle stage over the chunk's triangles [start, end); returns how many large footprints
        they have (the list holds the first ``large_capacity``)."""
        self._grow((0, 0))
        tiles = self.tiles.held()
        tiles.write(np.zeros(2, np.uint32).tobytes())
        tiles.bind_to_storage_buffer(Binding.WALK_TILES)
        self.larges.held().bind_to_storage_buffer(Binding.WALK_LARGE)
        set_uniforms(
            shader,
            {
                "u_triangles": end,
                "u_first_listed": start,
                "u_first_triangle": first,
                "u_large_capacity": self.large_capacity,
            },
        )
        dispatch_linear(shader, end - start, 64)
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)
        return int(np.frombuffer(tiles.read(4, offset=4), np.uint32)[0])

    def _list_tiles(self, shader: moderngl.ComputeShader, start: int, end: int) -> int:
        """The tile-listing stage over stored footprints [start, end); returns the tiles they touch (the list
        holds the first ``tile_capacity``)."""
        tiles = self.tiles.held()
        tiles.write(np.zeros(1, np.uint32).tobytes())
        tiles.bind_to_storage_buffer(Binding.WALK_TILES)
        self.larges.held().bind_to_storage_buffer(Binding.WALK_LARGE)
        set_uniforms(
            shader, {"u_first_large": start, "u_large_end": end, "u_tile_capacity": self.tile_capacity}
        )
        if end > start:
            dispatch_linear(shader, end - start, 1)
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)
        return int(np.frombuffer(tiles.read(4), np.uint32)[0])

    def _grow(self, need: tuple[int, int]) -> None:
        """The tile and large-footprint lists, grown (to powers of two, each at most one
        storage block) to hold at least ``need``."""

        def size(wanted: int, most: int) -> int:
            return min(max(FIRST_TILE_CAPACITY, 1 << (int(wanted) - 1).bit_length()), most)

        if self.tiles.buffer is None or need[0] > self.tile_capacity:
            self.tile_capacity = size(need[0], self.max_tiles)
            self.tiles.exactly(8 + TILE_RECORD_BYTES * self.tile_capacity)
        if self.larges.buffer is None or need[1] > self.large_capacity:
            self.large_capacity = size(need[1], self.max_large)
            self.larges.exactly(LARGE_FOOTPRINT_BYTES * self.large_capacity)

    def _tile_depth_buffer(self, tiles: int) -> moderngl.Buffer:
        return self.tile_depths.at_least(4 * tiles)

    @property
    def nbytes(self) -> int:
        return self.tiles.nbytes + self.larges.nbytes + self.tile_depths.nbytes

    def release(self) -> None:
        for buffer in (self.tiles, self.larges, self.tile_depths):
            buffer.release()
        self.tile_capacity = self.large_capacity = 0
