"""Plumbing shared by the passes: uniforms, split dispatches, counters, full-screen draws."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np

# Counter slots; the GLSL side is glsl/common/encode.glsl (CTR_*).
# struct Slot in glsl/bounds.comp: lo[16], hi[16], count, behind, 2 pad (one per light frustum).
SLOT_VALUES = 16
SLOT_BOX = slice(12, 15)  # a slot's scene-local box of its frustum's points (mode 1)
SLOT_UINTS = 2 * SLOT_VALUES + 4

COUNTER_SLOTS = (
    "pixels",
    "izb_nodes",
    "light_fragments",
    "visibility_tests",
    "nodes_removed",
    "mask_updates",
    "max_list_length",
    "overflow",
    "valid_pixels",
    "loops_cut",  # internal: glsl/common/loop_budget.glsl
    "coarse_footprints",
    "light_triangles",  # kept by glsl/triangle_cull.comp (the host adds unculled draws)
)
COUNTER_COUNT = 16

# Storage-buffer bindings; the GLSL side is glsl/common/buffers.glsl (BINDING_*).
BINDING_NEXT_NODES = 0
BINDING_OCCLUDED = 1
BINDING_COUNTERS = 2
BINDING_PCF_LIT = 3
BINDING_SAMPLES = 4
BINDING_HEADS = 5
BINDING_ZMAX = 6
BINDING_LIST_LENGTH = 7
BINDING_FRAMES = 8
BINDING_EDGE_MASKS = 9
BINDING_TEST_RECORDS = 10
BINDING_OCCLUDER_PLANES = 11
BINDING_SCENE_INDICES = 12
BINDING_SCENE_POSITIONS = 13
BINDING_WALK_TILES = 14
BINDING_WALK_TILE_DEPTHS = 15
BINDING_WALK_LARGE = 16
BINDING_CULL_COMMAND = 17
BINDING_CULL_KEPT = 18
BINDING_CULL_TRIANGLES = 19
BINDING_CULL_GROUPS = 20

# Multi-sample pixels own this many preallocated list nodes (glsl NODES_PER_PIXEL).
NODES_PER_PIXEL = 8

# llvmpipe silently ignores a dispatch of more than this many groups in one dimension.
MAX_GROUPS_PER_DIMENSION = 65535


def set_uniforms(program: moderngl.Program | moderngl.ComputeShader, values: Mapping[str, Any]) -> None:
    """Set every uniform in ``values`` that the program uses (the compiler drops unused ones).

    4x4 matrices are given as numpy (4, 4) arrays (or (N, 4, 4) for a mat4[N]) in row-major
    maths order and uploaded column-major as GLSL expects; a 1-D array longer than 4 fills a
    float[] uniform.
    """
    for name, value in values.items():
        if name not in program:
            continue
        member = program[name]
        if isinstance(value, np.ndarray) and value.shape == (4, 4):
            member.write(np.ascontiguousarray(value.T, dtype=np.float32).tobytes())
        elif isinstance(value, np.ndarray) and value.ndim == 3 and value.shape[1:] == (4, 4):
            # An array of matrices, each column-major; the compiler may have trimmed the
            # array to the elements the shader reads.
            used = value[: member.array_length]
            member.write(np.ascontiguousarray(used.transpose(0, 2, 1), dtype=np.float32).tobytes())
        elif isinstance(value, np.ndarray) and value.ndim == 1 and len(value) > 4:
            used = value[: member.array_length]
            member.write(np.ascontiguousarray(used, dtype=np.float32).tobytes())  # float[]
        elif isinstance(value, np.ndarray):
            member.value = tuple(float(v) for v in value.reshape(-1))
        else:
            member.value = value


def dispatch_2d(
    shader: moderngl.ComputeShader, groups_x: int, groups_y: int, limit: int = MAX_GROUPS_PER_DIMENSION
) -> int:
    """Run ``shader`` over a groups_x x groups_y grid in tiles of at most ``limit`` per axis.

    The shader adds ``u_group_offset`` to ``gl_WorkGroupID.xy``. Returns the dispatch count.
    """
    dispatches = 0
    for y0 in range(0, groups_y, limit):
        for x0 in range(0, groups_x, limit):
            if "u_group_offset" in shader:
                shader["u_group_offset"].value = (x0, y0)
            shader.run(min(limit, groups_x - x0), min(limit, groups_y - y0), 1)
            dispatches += 1
    return dispatches


def dispatch_linear(shader: moderngl.ComputeShader, items: int, group_size: int) -> int:
    """Run a 1-D job of ``items`` over groups of ``group_size``, folded into a 2-D grid so no
    dimension passes the dispatch limit. The shader rebuilds its group index from
    ``u_groups_x`` and ``u_group_offset``."""
    groups = max(1, groups_for(items, group_size))
    groups_x = min(groups, 4096)
    shader["u_groups_x"].value = groups_x
    return dispatch_2d(shader, groups_x, groups_for(groups, groups_x))


# The scene's indices are bound to compute passes a chunk of triangles at a time (one storage
# block each; glsl/common/scene_triangles.glsl).
INDEX_BYTES = 12  # three uint32 per triangle
CHUNK_ALIGN = 1024  # triangles: chunk offsets stay far above any storage-offset alignment


@dataclass(frozen=True)
class GLLimits:
    """The GL limits the storage-block passes check: one block's size, the storage-block
    bindings (the cull and the compute walk bind up to 20 and 16), and storage blocks in the
    geometry stage (the cull's kept triangles are read there)."""

    max_block_bytes: int
    bindings: int
    geometry_blocks: int

    @classmethod
    def of(cls, ctx: moderngl.Context) -> GLLimits:
        info = ctx.info
        # Missing from this moderngl's info: assume what every GL 4.5 driver we know has.
        return cls(
            int(info["GL_MAX_SHADER_STORAGE_BLOCK_SIZE"]),
            int(info.get("GL_MAX_SHADER_STORAGE_BUFFER_BINDINGS", BINDING_CULL_GROUPS + 1)),
            int(info.get("GL_MAX_GEOMETRY_SHADER_STORAGE_BLOCKS", 1)),
        )


def triangles_per_chunk(max_block_bytes: int) -> int:
    """The most triangles whose indices one storage block holds, a multiple of CHUNK_ALIGN."""
    return max(CHUNK_ALIGN, max_block_bytes // INDEX_BYTES // CHUNK_ALIGN * CHUNK_ALIGN)


def bind_index_chunks(indices: moderngl.Buffer, triangles: int, per_chunk: int) -> Iterator[tuple[int, int]]:
    """Bind each chunk's indices at BINDING_SCENE_INDICES in turn, yielding (first triangle,
    triangles) while it is bound."""
    for first in range(0, triangles, per_chunk):
        count = min(per_chunk, triangles - first)
        indices.bind_to_storage_buffer(
            BINDING_SCENE_INDICES, offset=INDEX_BYTES * first, size=INDEX_BYTES * count
        )
        yield first, count


def groups_for(size: int, tile: int = 16) -> int:
    """Workgroups of ``tile`` threads needed to cover ``size`` items."""
    return (int(size) + tile - 1) // tile


def read_counters(buffer: moderngl.Buffer) -> dict[str, int]:
    """Decode the counters SSBO into named integers."""
    raw = np.frombuffer(buffer.read(), dtype=np.uint32)
    return {name: int(raw[i]) for i, name in enumerate(COUNTER_SLOTS)}


class FullscreenTriangle:
    """An empty vertex array that draws one viewport-covering triangle (glsl/fullscreen.vert)."""

    def __init__(self, ctx: moderngl.Context, program: moderngl.Program) -> None:
        self.vao = ctx.vertex_array(program, [])

    def draw(self) -> None:
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.vao.release()
