"""Pass 3: build the irregular z-buffer (paper 5.3, 6.2)."""

from __future__ import annotations

import moderngl
import numpy as np

from izbshadow.errors import IzbLimitError
from izbshadow.gl.dispatch import dispatch_2d, groups_for, set_uniforms, uniform
from izbshadow.gl.shaders import ShaderLibrary
from izbshadow.pipeline.frame import Frame
from izbshadow.pipeline.layout import Binding
from izbshadow.pipeline.passes.gbuffer import use_gbuffer
from izbshadow.pipeline.passes.prepass import prepass_runs
from izbshadow.pipeline.targets import read_counter

#: Pixels a side that one build invocation inserts, its counters summed in registers before
#: the shared atomics (more would leave a GPU few threads to hide their latency with).
PIXELS_PER_SIDE = 4
#: Exact insertion on a software driver: the most nodes one block of pixels inserts in one
#: dispatch before the build goes a pixel per invocation, and then the most one pixel does
#: (llvmpipe's budget is 65,535 loop iterations per SIMD vector, rows and texels together).
BLOCK_LOOP_BUDGET = 40_000
INSERT_CHUNK = 16_384


class NodePoolTooLarge(IzbLimitError):
    """Exact insertion's node pool would pass the GL's storage-block limit: the renderer
    renders the image in bands of rows instead (:meth:`Pipeline.render`)."""

    def __init__(self, nodes: int, limit: int) -> None:
        super().__init__(
            f"exact insertion needs {nodes:,} list nodes, over the {limit:,} one storage block "
            "holds (GL_MAX_SHADER_STORAGE_BLOCK_SIZE)"
        )
        self.nodes = nodes
        self.limit = limit


def exact_pool(frame: Frame) -> bool:
    """Whether the frame's lists live in exact insertion's counted pool (8-32 spp, exact)."""
    settings = frame.settings
    return settings.spp > 1 and settings.insertion == "exact" and settings.method == "izb"


class BuildIzbPass:
    """Clear the light grid and lists, then insert every valid pixel into its texel's list
    (one node per pixel at 1 spp; at 8-32 spp a pixel footprint's nodes, up to eight with
    approximate insertion, or one per texel it touches from a pool counted first with exact).

    Reads: the G-buffer (positions, faces and their normals), ``frame.frusta``. Writes: the
    sample image (ray origins and pixel kinds), list heads and next pointers (and with exact
    insertion ``frame.node_pool``), per-texel furthest-node depth and list length, cleared
    occlusion masks, and the pixel and node counters.
    """

    name = "build_izb"

    def __init__(self, ctx: moderngl.Context, shaders: ShaderLibrary) -> None:
        self.ctx = ctx
        self.shaders = shaders

    def execute(self, frame: Frame) -> None:
        """Write the sample image; for the IZB also build the lists (the shadow-map baseline
        reads only the samples)."""
        self._build(frame, PIXELS_PER_SIDE)

    def _build(self, frame: Frame, pixels_per_side: int) -> None:
        settings = frame.settings
        insert_nodes = settings.method == "izb"
        grids = frame.grids
        # List lengths also guard drivers that cap loops (FramePlan.walk_limit).
        # Hot spots are placed by them too.
        list_lengths = settings.counters or frame.plan.walk_limit is not None or settings.hot_spots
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

        listing = insert_nodes and frame.lit_at_all
        defines = {
            **frame.light_defines,
            "NL_CULLING": int(settings.nl_culling),
            "INSERT_NODES": int(listing),
            "COUNTERS": int(settings.counters),
            "LIST_LENGTHS": int(list_lengths),
            "PIXELS_PER_SIDE": pixels_per_side,
            "LOOP_CANARY": int(frame.loop_canary),
            "PREPASS": int(listing and prepass_runs(frame)),
            "SPP": settings.spp,
        }
        screen = frame.screen
        if defines["PREPASS"]:
            grids.prepass.bind_to_storage_buffer(Binding.PREPASS)
        use_gbuffer(frame)
        screen.samples.bind_to_storage_buffer(Binding.SAMPLES)
        grids.heads.bind_to_storage_buffer(Binding.HEADS)
        grids.furthest_depth.bind_to_storage_buffer(Binding.FURTHEST_DEPTH)
        grids.list_length.bind_to_storage_buffer(Binding.LIST_LENGTH)
        screen.occluded.bind_to_storage_buffer(Binding.OCCLUDED)
        screen.frames.bind_to_storage_buffer(Binding.FRAMES)
        frame.fixed.counters.bind_to_storage_buffer(Binding.COUNTERS)
        if exact_pool(frame):
            self._build_exact(frame, defines, pixels_per_side, listing)
            return
        if settings.spp > 1:
            # Footprints with up to eight nodes per pixel (paper 6.1).
            defines["INSERTION_EXACT"] = 0
            build = self.shaders.compute("build_izb_multi.comp", defines, label="izb.build_multi")
        else:
            build = self.shaders.compute("build_izb.comp", defines, label="izb.build")
        screen.next_nodes.bind_to_storage_buffer(Binding.NEXT_NODES)
        self._dispatch(build, frame, pixels_per_side)

    def _build_exact(
        self, frame: Frame, defines: dict[str, int], pixels_per_side: int, listing: bool
    ) -> None:
        """Exact insertion: count every pixel's texels (handing out pool ranges), size the pool
        to the count, then insert. On a software driver, whose loop budget a block of large
        footprints can spend (glsl/common/loop_budget.glsl), the count runs again a pixel per
        invocation where it was cut, and the insert takes such footprints in several
        dispatches of at most INSERT_CHUNK texels each."""
        screen, counters = frame.screen, frame.fixed.counters
        defines = {**defines, "SAMPLE_TEXELS": int(frame.settings.exact_texels == "samples")}
        screen.node_bases.bind_to_storage_buffer(Binding.NODE_BASES)
        if defines["SAMPLE_TEXELS"]:
            screen.sample_windows.bind_to_storage_buffer(Binding.SAMPLE_WINDOWS)
        # Snapshots to retry from: only a software driver cuts loops short.
        before = counters.read() if frame.loop_canary else b""
        for count_side in (pixels_per_side, 1):
            count = self.shaders.compute(
                "build_izb_multi.comp",
                {**defines, "PIXELS_PER_SIDE": count_side, "INSERTION_EXACT": 1, "BUILD_STAGE": 0},
                label="izb.build_count",
            )
            self._dispatch(count, frame, count_side)
            if not _loops_cut(frame):
                break
            counters.write(before)
        else:
            raise _budget_error()
        frame.node_pool = None
        if not listing:
            return
        nodes = read_counter(counters, "node_pool")
        limit = frame.plan.max_pool_nodes
        if read_counter(counters, "node_pool_wrapped") or nodes > limit:
            raise NodePoolTooLarge(
                max(nodes, 2**32) if read_counter(counters, "node_pool_wrapped") else nodes, limit
            )
        next_nodes, node_pixels = screen.node_pool(nodes, limit * 4)
        frame.node_pool = (next_nodes, node_pixels)
        next_nodes.bind_to_storage_buffer(Binding.NEXT_NODES)
        node_pixels.bind_to_storage_buffer(Binding.NODE_PIXELS)
        largest = read_counter(counters, "largest_footprint")
        plans = [(pixels_per_side, max(largest, 1)), (1, INSERT_CHUNK)]
        if frame.loop_canary and largest * pixels_per_side**2 > BLOCK_LOOP_BUDGET:
            plans = plans[1:]
        counted = counters.read() if frame.loop_canary else b""
        for insert_side, chunk in plans:
            insert = self.shaders.compute(
                "build_izb_multi.comp",
                {**defines, "PIXELS_PER_SIDE": insert_side, "INSERTION_EXACT": 1, "BUILD_STAGE": 1},
                label="izb.build_insert",
            )
            for first in range(0, max(largest, 1), chunk):
                set_uniforms(insert, {"u_first_ordinal": first, "u_end_ordinal": first + chunk})
                self._dispatch(insert, frame, insert_side)
            if not _loops_cut(frame):
                return
            # Lists cut part-way: clear them and insert again, a pixel per invocation.
            counters.write(counted)
            for buffer in (frame.grids.heads, frame.grids.furthest_depth, frame.grids.list_length):
                buffer.clear()
        raise _budget_error()

    def _dispatch(self, build: moderngl.ComputeShader, frame: Frame, pixels_per_side: int) -> None:
        # Approximate insertion counts the footprints the raster's dilation cannot cover.
        set_uniforms(build, {**frame.uniforms, "u_raster_dilation": frame.settings.effective_dilation})
        offsets = uniform(build, "u_sample_offsets")  # the prepass's proofs at 8-32 spp
        if offsets is not None:
            offsets.write(np.ascontiguousarray(frame.settings.pattern, np.float32).tobytes())
        # Both shaders run 8x8 invocations of pixels_per_side-square pixel blocks.
        side = 8 * pixels_per_side
        dispatch_2d(build, groups_for(frame.width, side), groups_for(frame.height, side))
        self.ctx.memory_barrier(moderngl.ALL_BARRIER_BITS)

    @property
    def nbytes(self) -> int:
        return 0

    def release(self) -> None:
        """Nothing of its own."""


def _loops_cut(frame: Frame) -> bool:
    """Whether a software driver cut a build loop short (never on other drivers)."""
    return frame.loop_canary and read_counter(frame.fixed.counters, "loops_cut") > 0


def _budget_error() -> IzbLimitError:
    return IzbLimitError(
        "a pixel footprint spans more light-grid rows than this driver's loop budget lets one "
        "invocation walk (65,535 iterations); lower light_resolution, keep texels_per_pixel set, "
        "or use insertion='approximate'"
    )
