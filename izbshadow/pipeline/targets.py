"""The GPU targets frames render into, owned and kept from frame to frame: the screen's
(sized by the image), the light grids' (sized by the grid and the frusta), and the fixed
counters and bounds slots."""

from __future__ import annotations

import moderngl
import numpy as np

from izbshadow.pipeline.layout import (
    COUNTER_CAPACITY,
    MAX_FRUSTA,
    NODES_PER_PIXEL,
    SLOT_UINTS,
    counter_slot,
    grid_texels,
)


def read_counter(counters: moderngl.Buffer, name: str) -> int:
    """One counter of the counters block (``FixedBuffers.counters``), read back now."""
    slot = counter_slot(name)
    return int(np.frombuffer(counters.read(4, offset=slot * 4), np.uint32)[0])


class ScreenTargets:
    """Everything sized by the image: G-buffer, samples, list nodes, masks, final outputs."""

    def __init__(self, ctx: moderngl.Context, width: int, height: int, multisample: bool) -> None:
        self.size = (width, height)
        self.multisample = multisample
        pixels = width * height
        self.nodes_per_pixel = NODES_PER_PIXEL if multisample else 1
        # The G-buffer: position and face (glsl/gbuffer.frag); and the normal image drawn from
        # them only when a render reads normals back, by the shade pass (or for the rays
        # method by the G-buffer pass: passes/gbuffer.py).
        self.position = ctx.texture(self.size, 4, dtype="f4")
        self.normal = ctx.texture(self.size, 4, dtype="f4")
        self.depth = ctx.depth_texture(self.size)
        for tex in (self.position, self.normal):
            tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.gbuffer = ctx.framebuffer([self.position], self.depth)
        self.normals = ctx.framebuffer([self.normal])
        # Both images at once, as the readback reads them.
        self.surface_attributes = ctx.framebuffer([self.position, self.normal])
        self.samples = ctx.buffer(reserve=pixels * 16)  # ray origin xyz, pixel kind w
        self.next_nodes = ctx.buffer(reserve=pixels * 4 * self.nodes_per_pixel)
        # Multi-sample footprint frames (N.D0, N.Dx, N.Dy, h); a stub for 1 spp.
        self.frames = ctx.buffer(reserve=pixels * 16 if multisample else 16)
        self.occluded = ctx.buffer(reserve=pixels * 4)
        self.pcf_lit = ctx.buffer(reserve=pixels * 4)
        self.color = ctx.texture(self.size, 4, dtype="f4")
        self.mask = ctx.texture(self.size, 2, dtype="u4")
        self.output = ctx.framebuffer([self.color, self.mask])
        self.masks_only = ctx.framebuffer([self.mask])
        self.output_with_normal = ctx.framebuffer([self.color, self.mask, self.normal])
        self._ctx = ctx
        self._shading: tuple[moderngl.Texture, moderngl.Framebuffer] | None = None
        self._shadow_free: moderngl.Texture | None = None
        self._outputs: dict[bool, moderngl.Framebuffer] = {}
        self._blockers: moderngl.Buffer | None = None
        self._node_bases: moderngl.Buffer | None = None
        self._sample_windows: moderngl.Buffer | None = None
        self._node_pool: tuple[moderngl.Buffer, moderngl.Buffer] | None = None

    @property
    def node_bases(self) -> moderngl.Buffer:
        """Exact insertion: each pixel's (first pool node, node count) from the count stage
        (glsl/build_izb_multi.comp): made on first use."""
        if self._node_bases is None:
            self._node_bases = self._ctx.buffer(reserve=self.size[0] * self.size[1] * 8)
        return self._node_bases

    @property
    def sample_windows(self) -> moderngl.Buffer:
        """Exact insertion in the samples' texels: each pixel's texel window from the count
        stage, a uvec4 (glsl/build_izb_multi.comp): made on first use."""
        if self._sample_windows is None:
            self._sample_windows = self._ctx.buffer(reserve=self.size[0] * self.size[1] * 16)
        return self._sample_windows

    def node_pool(self, nodes: int, most_bytes: int) -> tuple[moderngl.Buffer, moderngl.Buffer]:
        """Exact insertion's pool for at least ``nodes`` nodes: (next pointers, each node's
        pixel), a uint per node each. Kept from frame to frame; a larger frame grows it by a
        quarter more than it asks (within ``most_bytes`` a buffer, one storage block), so frames
        of a sequence rarely reallocate, and one over four times what a frame needs is
        remade to fit (a pathological frame does not hold its memory for good)."""
        size = max(nodes, 1) * 4
        held = self._node_pool[0].size if self._node_pool is not None else 0
        if self._node_pool is not None and (held < size or held > 4 * size):
            for buffer in self._node_pool:
                buffer.release()
            self._node_pool = None
        if self._node_pool is None:
            grown = min(size + size // 4, max(most_bytes, size))
            self._node_pool = (self._ctx.buffer(reserve=grown), self._ctx.buffer(reserve=grown))
        return self._node_pool

    @property
    def shadow_free(self) -> moderngl.Texture:
        """RenderResult.shadow_free (the shade pass with every sample lit): made on first use."""
        if self._shadow_free is None:
            self._shadow_free = self._ctx.texture(self.size, 4, dtype="f4")
        return self._shadow_free

    def output_for(self, normal: bool, shadow_free: bool, color: bool = True) -> moderngl.Framebuffer:
        """The shade pass's targets: colour and mask, then the normal image and the
        shadow-free colour where asked, in that order (glsl/shade.frag's locations); the
        mask alone when none of them is written."""
        if not (color or normal or shadow_free):
            return self.masks_only
        if not shadow_free:
            return self.output_with_normal if normal else self.output
        if normal not in self._outputs:
            extra = [self.normal, self.shadow_free] if normal else [self.shadow_free]
            self._outputs[normal] = self._ctx.framebuffer([self.color, self.mask, *extra])
        return self._outputs[normal]

    def blockers_for(self, samples: int) -> moderngl.Buffer:
        """Per sample (nearest blocker's distance bits, its triangle), for Settings.occluders
        (glsl/common/list_walk.glsl): made on first use, remade for another spp."""
        size = self.size[0] * self.size[1] * 8 * samples
        if self._blockers is not None and self._blockers.size != size:
            self._blockers.release()
            self._blockers = None
        if self._blockers is None:
            self._blockers = self._ctx.buffer(reserve=size)
        return self._blockers

    @property
    def shading_texture(self) -> moderngl.Texture:
        """The G-buffer's shading attributes (UV, octahedral smooth normal) of scenes with
        textures or vertex normals: made on first use."""
        return self._shading_targets()[0]

    @property
    def gbuffer_with_shading(self) -> moderngl.Framebuffer:
        """Position and face, and the shading attributes (glsl/gbuffer.frag with SHADING)."""
        return self._shading_targets()[1]

    def _shading_targets(self) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        if self._shading is None:
            texture = self._ctx.texture(self.size, 4, dtype="f4")
            texture.filter = (moderngl.NEAREST, moderngl.NEAREST)
            self._shading = (texture, self._ctx.framebuffer([self.position, texture], self.depth))
        return self._shading

    def clear_gbuffer(self) -> None:
        """Position to (NaN, NaN, NaN, 0), what RenderResult reports where no surface is (w = 0
        says no face); depth to the far plane."""
        nan = float("nan")
        self.gbuffer.clear(nan, nan, nan, 0.0, depth=1.0)

    @property
    def nbytes(self) -> int:
        objects = [self.position, self.normal, self.depth, self.color, self.mask]
        objects += [self._shading[0]] if self._shading else []
        objects += [self._shadow_free] if self._shadow_free else []
        extra = self._blockers.size if self._blockers is not None else 0
        extra += self._node_bases.size if self._node_bases is not None else 0
        extra += self._sample_windows.size if self._sample_windows is not None else 0
        extra += sum(b.size for b in self._node_pool) if self._node_pool is not None else 0
        textures = sum(t.width * t.height * t.components * 4 for t in objects)
        buffers = (self.samples, self.next_nodes, self.occluded, self.pcf_lit, self.frames)
        return textures + sum(b.size for b in buffers) + extra

    def release(self) -> None:
        for fbo in self._outputs.values():
            fbo.release()
        self._outputs.clear()
        if self._shadow_free is not None:
            self._shadow_free.release()
            self._shadow_free = None
        if self._blockers is not None:
            self._blockers.release()
            self._blockers = None
        if self._node_bases is not None:
            self._node_bases.release()
            self._node_bases = None
        if self._sample_windows is not None:
            self._sample_windows.release()
            self._sample_windows = None
        for buffer in self._node_pool or ():
            buffer.release()
        self._node_pool = None
        if self._shading is not None:
            self._shading[1].release()
            self._shading[0].release()
            self._shading = None
        for obj in (
            self.gbuffer,
            self.normals,
            self.surface_attributes,
            self.output,
            self.output_with_normal,
            self.masks_only,
            self.position,
            self.normal,
            self.depth,
            self.samples,
            self.next_nodes,
            self.frames,
            self.occluded,
            self.pcf_lit,
            self.color,
            self.mask,
        ):
            obj.release()


class LightGrids:
    """Everything sized by the light grids: list heads, furthest-node depth and list length per
    texel of every frustum (frustum f's grid starts at texel f * grid_texels(resolution), in
    tiles: pipeline/layout.py), and one z-cull depth buffer per frustum."""

    def __init__(self, ctx: moderngl.Context, resolution: int, frusta: int) -> None:
        self.resolution = resolution
        self.frusta = frusta
        size = (resolution, resolution)
        self.grid_texels = grid_texels(resolution)
        texels = self.grid_texels * frusta
        self.heads = ctx.buffer(reserve=texels * 4)
        self.furthest_depth = ctx.buffer(reserve=texels * 4)
        self.list_length = ctx.buffer(reserve=texels * 4)
        self.zcull_depths = [ctx.depth_texture(size) for _ in range(frusta)]
        self.framebuffers = [ctx.framebuffer(depth_attachment=d) for d in self.zcull_depths]
        self._ctx = ctx
        self._prepass: moderngl.Buffer | None = None

    @property
    def prepass(self) -> moderngl.Buffer:
        """The conservative z-prepass's two depths a texel (glsl/prepass.frag): made on
        first use."""
        if self._prepass is None:
            self._prepass = self._ctx.buffer(reserve=self.grid_texels * self.frusta * 8)
        return self._prepass

    def grid_offset(self, frustum: int) -> int:
        """First texel of a frustum's grid in the per-texel buffers."""
        return frustum * self.grid_texels

    @property
    def nbytes(self) -> int:
        prepass = self._prepass.size if self._prepass is not None else 0
        # heads, furthest depth, list length; z-cull depth
        return (self.grid_texels * 12 + self.resolution**2 * 4) * self.frusta + prepass

    def release(self) -> None:
        if self._prepass is not None:
            self._prepass.release()
            self._prepass = None
        for framebuffer in self.framebuffers:
            framebuffer.release()
        for buffer in (self.heads, self.furthest_depth, self.list_length):
            buffer.release()
        for depth in self.zcull_depths:
            depth.release()


class TargetCache:
    """The screen and light-grid targets, kept from frame to frame and remade only when a frame
    needs another size (its owner: release them with :meth:`release`)."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.screen: ScreenTargets | None = None
        self.grids: LightGrids | None = None

    def screen_for(self, width: int, height: int, multisample: bool) -> ScreenTargets:
        """Screen targets of this size. A 1-spp frame keeps multi-sample ones (a superset: more
        node slots per pixel, the sub-pixel frames), so frames alternating 1 and 32 spp do not
        remake them each time."""
        current = self.screen
        sized = current is not None and current.size == (width, height)
        if current is not None and sized and (current.multisample == multisample or current.multisample):
            return current
        if current is not None:
            self.screen = None  # never hand out released targets, even if the next line raises
            current.release()
        self.screen = ScreenTargets(self.ctx, width, height, multisample)
        return self.screen

    def grids_for(self, resolution: int, frusta: int, or_more: bool = False) -> LightGrids:
        """Light grids of ``frusta`` frusta (with ``or_more``, those held if they have at least
        that many: the shadow-map baseline, which reads no grid of its own, keeps the IZB's
        instead of remaking them whenever a frame alternates methods)."""
        current = self.grids
        enough = current is not None and (current.frusta == frusta or (or_more and current.frusta > frusta))
        if current is not None and enough and current.resolution == resolution:
            return current
        if current is not None:
            self.grids = None
            current.release()
        self.grids = LightGrids(self.ctx, resolution, frusta)
        return self.grids

    def release(self) -> None:
        for owned in (self.screen, self.grids):
            if owned is not None:
                owned.release()
        self.screen = self.grids = None


class FixedBuffers:
    """The small buffers every frame reuses: the counters and the bounds reduction's slots."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.counters = ctx.buffer(reserve=COUNTER_CAPACITY * 4)
        self.bounds = ctx.buffer(reserve=MAX_FRUSTA * SLOT_UINTS * 4)

    @property
    def nbytes(self) -> int:
        return self.counters.size + self.bounds.size

    def clear_counters(self) -> None:
        self.counters.write(np.zeros(COUNTER_CAPACITY, np.uint32).tobytes())

    def release(self) -> None:
        self.counters.release()
        self.bounds.release()
