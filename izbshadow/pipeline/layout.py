"""The one GPU layout the host and the shaders share: storage-block bindings, texture units,
counter slots, node and struct sizes, frustum layouts.

:func:`glsl_defines` turns it into the ``#define`` lines every program is compiled with
(``BINDING_*``, ``UNIT_*``, ``CTR_*``, ...), so the GLSL side never restates a number; the
layout test asks each compiled program for its blocks' bindings and measures the structs'
strides on the GPU.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from izbshadow.result import COUNTER_NAMES


class Binding(IntEnum):
    """Storage-block binding points. Passes that never run together may share a point."""

    NEXT_NODES = 0
    OCCLUDED = 1
    COUNTERS = 2
    PCF_LIT = 3
    SAMPLES = 4
    HEADS = 5
    FURTHEST_DEPTH = 6
    LIST_LENGTH = 7
    FRAMES = 8
    EDGE_MASKS = 9
    TEST_RECORDS = 10
    OCCLUDER_PLANES = 11
    SCENE_INDICES = 12
    SCENE_POSITIONS = 13
    WALK_TILES = 14
    WALK_TILE_DEPTHS = 15
    WALK_LARGE = 16
    CULL_COMMAND = 17
    CULL_KEPT = 18
    CULL_TRIANGLES = 19
    CULL_GROUPS = 20
    SURFACE_DATA = 21
    HOT_TILES = 26  # Settings.hot_spots: each tile's longest list (glsl/hot_tiles.comp)
    BLOCKERS = 22
    NODE_BASES = 23
    NODE_PIXELS = 24
    PREPASS = 25
    SAMPLE_WINDOWS = 27  # exact_texels="samples": the count stage's texels for the insert stage
    # Bound by a pass of its own: the bounds reduction.
    BOUNDS = 0


# The GLSL block name at each binding (glsl/common/buffers.glsl and the passes' shaders).
STORAGE_BLOCKS: dict[str, Binding] = {
    "NextNodes": Binding.NEXT_NODES,
    "OccludedMasks": Binding.OCCLUDED,
    "Counters": Binding.COUNTERS,
    "LitFractions": Binding.PCF_LIT,
    "Samples": Binding.SAMPLES,
    "Heads": Binding.HEADS,
    "FurthestDepths": Binding.FURTHEST_DEPTH,
    "ListLength": Binding.LIST_LENGTH,
    "Frames": Binding.FRAMES,
    "EdgeMasks": Binding.EDGE_MASKS,
    "TestRecords": Binding.TEST_RECORDS,
    "OccluderPlanes": Binding.OCCLUDER_PLANES,
    "Indices": Binding.SCENE_INDICES,
    "Positions": Binding.SCENE_POSITIONS,
    "Tiles": Binding.WALK_TILES,
    "TileDepths": Binding.WALK_TILE_DEPTHS,
    "LargeFootprints": Binding.WALK_LARGE,
    "DrawCommand": Binding.CULL_COMMAND,
    "KeptIndices": Binding.CULL_KEPT,
    "KeptTriangles": Binding.CULL_TRIANGLES,
    "CullGroups": Binding.CULL_GROUPS,
    "SurfaceData": Binding.SURFACE_DATA,
    "Blockers": Binding.BLOCKERS,
    "NodeBases": Binding.NODE_BASES,
    "NodePixels": Binding.NODE_PIXELS,
    "PrepassDepths": Binding.PREPASS,
    "HotTiles": Binding.HOT_TILES,
    "SampleWindows": Binding.SAMPLE_WINDOWS,
    "Bounds": Binding.BOUNDS,
}


class Unit(IntEnum):
    """Texture units of the G-buffer, the scene's per-face data and the shadow map."""

    GPOSITION = 0
    FACE_NORMALS = 1
    FACE_COLORS = 2
    SHADOW_DEPTH = 3
    SURFACE_TEXTURES = 4
    GSHADING = 5


# The GLSL sampler uniform at each unit.
SAMPLERS: dict[str, Unit] = {
    "u_gposition": Unit.GPOSITION,
    "u_face_normals": Unit.FACE_NORMALS,
    "u_face_colors": Unit.FACE_COLORS,
    "u_shadow_depth": Unit.SHADOW_DEPTH,
    "u_surface_textures": Unit.SURFACE_TEXTURES,
    "u_gshading": Unit.GSHADING,
}

# The G-buffer's position texel holds the face seen in w, as the float whose bits are
# FACE_BITS_BIAS + face (the least normal float and up: no flush of denormals can turn a face into
# "no surface", w = 0). The scene's per-face normals and colours are textures FACE_TEXTURE_WIDTH
# texels wide (GL 4.3's least GL_MAX_TEXTURE_SIZE), face f at (f % width, f / width).
FACE_BITS_BIAS = 0x00800000
FACE_TEXTURE_WIDTH = 16384

# Counter slots of the counters block, in slot order: the public counters
# (RenderResult.counters) first, then the ones the host reads for itself.
COUNTER_SLOTS = (
    *COUNTER_NAMES,
    "valid_pixels",
    "loops_cut",  # invocations whose loops a software driver cut short
    "coarse_footprints",  # approximate 8-32 spp: footprints the dilation cannot cover
    "light_triangles",  # triangles the per-frustum cull kept for the light raster
    "node_pool",  # exact insertion: the nodes the count pass asked for (the pool's size)
    "node_pool_wrapped",  # exact insertion: nonzero when that count passed 2^32
    "largest_footprint",  # exact insertion: the most nodes one pixel needs
    "prepass_lit",  # conservative prepass: samples proven lit (left out of the lists)
    "prepass_shadowed",  # conservative prepass: samples proven shadowed
    "prepass_nodes_saved",  # 1 spp and exact insertion: the nodes those samples would have had
    "hot_spot_samples",  # Settings.hot_spots: pixels listed in a hot-spot frustum's grid
)
COUNTER_CAPACITY = 24  # uints in the counters block: room for a few more

# Approximate multi-sample insertion: each pixel owns this many preallocated list nodes, node
# handle = pixel * 8 + slot + 1. Exact insertion sizes a pool by counting first instead.
NODES_PER_PIXEL = 8

# Light-frustum layouts (glsl/common/frusta.glsl).
MAX_FRUSTA = 6
MAX_HOT_SPOTS = 2  # Settings.hot_spots: frusta added over a frame's longest lists
HOT_TILE_SIDE = 32  # tiles a side of a grid that glsl/hot_tiles.comp finds the longest list of
LAYOUT_CASCADES = 0  # frusta split the visible eye-depth range (1 = a single frustum)
LAYOUT_CUBE = 1  # the six faces of a cube around a point light

# glsl/bounds.comp's struct Slot, one per light frustum: lo[SLOT_VALUES], hi[SLOT_VALUES],
# count, behind, two pad.
SLOT_VALUES = 16
SLOT_BOX = slice(12, 15)  # a slot's scene-local box of its frustum's points (mode 1)
SLOT_UINTS = 2 * SLOT_VALUES + 4

# glsl/light_walk.comp's records: a stored large footprint (eight vec4 and a uvec4) and a
# listed tile (footprint, tile).
LARGE_FOOTPRINT_BYTES = 144
TILE_RECORD_BYTES = 8
WALK_TILE_SIDE = 16  # texels a side of the compute walk's tiles, a multiple of 8

# The light grids' per-texel buffers (heads, furthest depths, list lengths, prepass depths) hold
# each grid in tiles of GRID_TILE_SIDE^2 texels, row-major within a tile and tiles row-major
# (glsl/common/light_space.glsl's grid_texel): the texels a raster block or a pixel's
# footprint touches then share cache lines, which llvmpipe's scalar atomics and gathers feel.
GRID_TILE_SIDE = 8


def grid_texels(resolution: int) -> int:
    """Texels one light grid of side ``resolution`` takes in the per-texel buffers: whole tiles."""
    tiles = -(-resolution // GRID_TILE_SIDE)
    return tiles * tiles * GRID_TILE_SIDE * GRID_TILE_SIDE


def grid_images(values: np.ndarray, resolution: int) -> np.ndarray:
    """Per-texel values of whole grids as stored (``grids * grid_texels(resolution)``, any
    dtype) -> ``(grids, resolution, resolution)``, row ``y`` holding texels ``(x, y)``."""
    tiles = -(-resolution // GRID_TILE_SIDE)
    side = GRID_TILE_SIDE
    tiled = values.reshape(-1, tiles, tiles, side, side)  # grid, tile row, tile column, y, x
    rows = tiled.transpose(0, 1, 3, 2, 4).reshape(-1, tiles * side, tiles * side)
    return np.ascontiguousarray(rows[:, :resolution, :resolution])


class WalkStage(IntEnum):
    """glsl/light_walk.comp's stages (its STAGE define), in the order they run."""

    TILE_DEPTHS = 0  # a thread per grid tile: its furthest node (for the z-cull)
    TRIANGLES = 1  # a thread per triangle: walk small footprints, store large ones
    LIST_TILES = 2  # a group per stored footprint: list the tiles it touches
    WALK_TILES = 3  # a group per listed tile: walk its texels


# The speed of light's test records: a header (count, pad), then (pixel, triangle) per test;
# and each triangle's four occluder planes (vec4 each).
TEST_RECORD_HEADER_BYTES = 8
TEST_RECORD_BYTES = 8
OCCLUDER_PLANE_BYTES = 64
# glsl/triangle_cull.comp's struct CullGroup.
CULL_GROUP_BYTES = 16
INDEX_BYTES = 12  # three uint32 indices per triangle


def counter_slot(name: str) -> int:
    """The slot of counter ``name`` in the counters block."""
    return COUNTER_SLOTS.index(name)


def glsl_defines() -> dict[str, int | str]:
    """The layout as ``#define`` values for every program."""
    defines: dict[str, int | str] = {f"BINDING_{name}": int(b) for name, b in Binding.__members__.items()}
    defines.update({f"UNIT_{name}": int(u) for name, u in Unit.__members__.items()})
    defines.update({f"CTR_{name.upper()}": slot for slot, name in enumerate(COUNTER_SLOTS)})
    defines.update({f"WALK_STAGE_{name}": int(s) for name, s in WalkStage.__members__.items()})
    defines.update(
        {
            "NODES_PER_PIXEL": f"{NODES_PER_PIXEL}u",
            "MAX_FRUSTA": MAX_FRUSTA,
            "MAX_HOT_SPOTS": MAX_HOT_SPOTS,
            "HOT_TILE_SIDE": HOT_TILE_SIDE,
            "LAYOUT_CASCADES": LAYOUT_CASCADES,
            "LAYOUT_CUBE": LAYOUT_CUBE,
            "SLOT_VALUES": SLOT_VALUES,
            "SLOT_BOX_VALUE": SLOT_BOX.start,
            "WALK_TILE_SIDE": WALK_TILE_SIDE,
            "GRID_TILE_SIDE": f"{GRID_TILE_SIDE}u",
            "FACE_BITS_BIAS": f"{FACE_BITS_BIAS:#010x}u",
            "FACE_TEXTURE_WIDTH": f"{FACE_TEXTURE_WIDTH}u",
        }
    )
    return defines
