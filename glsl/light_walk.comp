#version 430
// Pass 5 on compute (paper 5.5, 6.6-6.8; Settings.light_walk = "compute"): the light-space
// raster's work without the raster pipeline. Each triangle's conservative footprint
// (common/light_footprint.glsl) is walked texel by texel, exactly the texels the raster's
// fragments would cover; each texel that may hold a shadowed node walks its list
// (common/list_walk.glsl).
//  STAGE 0, first, a thread per tile of the grid: the furthest node depth in the tile, so
//           stage 1 lists no tile that z-cull would empty (the raster's early-z does this
//           per block of fragments in hardware or, on llvmpipe, before any shader runs).
//  STAGE 1, a thread per triangle: small footprints are walked at once, row by row; larger
//           ones are stored in `large`.
//  STAGE 2, a group per stored footprint: its invocations share out the TILE x TILE texel
//           tiles of its box and list those it touches (so no invocation loops over a whole
//           grid's tiles: software drivers cut an invocation's loops short past 65,535
//           iterations, see common/loop_budget.glsl).
//  STAGE 3, a group per listed tile: each invocation walks PER_SIDE x PER_SIDE texels of it.
// With HYBRID (Settings.light_walk = "hybrid") only stage 1 runs: the triangles whose
// footprints are too large to walk in one invocation are listed for the light raster's
// indirect draw instead (common/kept_triangles.glsl), whose early-z visits their texels.
// For GPUs whose graphics pipeline is a small part of the chip; on llvmpipe the raster's
// early-z rejects texels far more cheaply (docs/platform-notes.md).
#ifndef STAGE
#error "STAGE must be defined, in the order the stages run (0: tiles' furthest depths, 1: per triangle, 2: per large footprint, 3: per listed tile)"
#endif
#ifndef ZCULL
#error "ZCULL must be defined (1: skip texels whose nodes all lie nearer than the triangle)"
#endif
#ifndef INLINE_WALKS
#error "INLINE_WALKS must be defined (0: stage 1 only stores large footprints, after an overflow)"
#endif
#ifndef HYBRID
#error "HYBRID must be defined (1: stage 1 lists its large footprints' triangles for the light raster)"
#endif
#define TILE WALK_TILE_SIDE  // texels a tile side (izbshadow/pipeline/layout.py)
#define PER_SIDE (TILE / 8)  // texels a side each of a tile's 8 x 8 invocations walks
#define LISTERS 64      // invocations per large footprint in stage 2
#if STAGE == WALK_STAGE_WALK_TILES
layout(local_size_x = 8, local_size_y = 8) in;
#elif STAGE == WALK_STAGE_LIST_TILES
layout(local_size_x = LISTERS) in;
#else
layout(local_size_x = 64) in;
#endif
#include "common/buffers.glsl"
#include "common/counters.glsl"
#include "common/dispatch.glsl"
#include "common/light_space.glsl"
#include "common/light_footprint.glsl"
#include "common/scene_triangles.glsl"
#include "common/visibility_test.glsl"
#include "common/list_walk.glsl"
#include "common/loop_budget.glsl"
#if HYBRID
#include "common/kept_triangles.glsl"
#endif
FURTHEST_DEPTH_BUFFER(readonly);

#if !HYBRID  // the tile stages' blocks: a hybrid walk stays within 16 storage blocks
// (large footprint, tile y << 16 | tile x) of every large footprint's tiles.
layout(std430, binding = BINDING_WALK_TILES) buffer Tiles { uint tile_count; uint large_count; uvec2 tiles[]; };
// Each large footprint, stored once by stage 1 so stage 3's invocations need not rebuild it.
struct LargeFootprint { vec4 edge0, edge1, edge2, plane, bounds; vec4 lines[3]; uvec4 info; };
layout(std430, binding = BINDING_WALK_LARGE) buffer LargeFootprints { LargeFootprint large[]; };
// Per tile of this frustum's grid: its furthest node depth as float bits (0 = no node).
layout(std430, binding = BINDING_WALK_TILE_DEPTHS) buffer TileDepths { uint tile_furthest[]; };
#endif

// A rasteriser snaps vertices to 1/256 of a pixel (8 sub-pixel bits, llvmpipe's too), so its
// coverage of the footprint's edges can reach that much further: grow the footprint by it, so
// the compute walk visits every texel the raster would.
const float SNAP_TEXELS = 1.0 / 256.0;

uniform uint u_first_listed;    // stage 1 runs the chunk's triangles [u_first_listed, u_triangles)
uniform uint u_tile_capacity;
uniform uint u_large_capacity;
uniform uint u_first_large;     // stage 2 lists the tiles of footprints [u_first_large, u_large_end)
uniform uint u_large_end;
uniform uint u_tiles;           // tiles listed (stage 3)
uniform int u_inline_texels;    // footprints of at most this many texels are walked in stage 1

// The grid texels whose centres lie in the footprint's box, (first.xy, last.xy).
ivec4 texel_range(Footprint fp) {
    float half_res = 0.5 * float(u_light_res);
    ivec2 first = ivec2(ceil((fp.bounds.xy + 1.0) * half_res - 0.5 - SNAP_TEXELS));
    ivec2 last = ivec2(floor((fp.bounds.zw + 1.0) * half_res - 0.5 + SNAP_TEXELS));
    return ivec4(max(first, ivec2(0)), min(last, ivec2(u_light_res - 1)));
}

// What one invocation did, for the counters: fragments are the texels that passed z-cull.
uint g_fragments = 0u;

// The z-cull prepass's test on a furthest-node depth (float bits, 0 = no node) against the
// footprint's depth `depth` there: may the triangle lie in front of some node?
bool may_shadow(float depth, uint furthest) {
    return furthest != 0u && max(depth, 0.0) < uintBitsToFloat(furthest) + 1e-6;
}

void visit(Footprint fp, Occluder occluder, uint triangle, ivec2 t, inout WalkCounts counts) {
    vec2 x = (vec2(t) + 0.5) * (2.0 / float(u_light_res)) - 1.0;
    if (!in_footprint(fp, x, SNAP_TEXELS * 2.0 / float(u_light_res))) return;
    uint texel = grid_texel(u_grid_offset, t);
#if ZCULL
    if (!may_shadow(footprint_depth(fp, x), furthest_depth[texel])) return;  // the raster's
#endif
    ++g_fragments;
    walk_list(texel, occluder, triangle, counts);
}

void add_fragments() {
#if COUNTERS
    if (g_fragments > 0u) atomicAdd(counters[CTR_LIGHT_FRAGMENTS], g_fragments);
#endif
}

// The columns of texel row y, within `columns` (first, last), whose centres the footprint's
// lines may admit (grown as visit() grows them): a scanline span, so a thin diagonal footprint
// does not visit its whole box. Half a texel of margin; visit() makes the exact test.
ivec2 row_span(Footprint fp, int y, ivec2 columns) {
    float texel = 2.0 / float(u_light_res);
    float yc = (float(y) + 0.5) * texel - 1.0;
    float lo = -3.0, hi = 3.0;      // NDC x
    for (int i = 0; i < 3; ++i) {      // unrolled: no loop budget spent (see in_footprint)
        vec2 n = fp.lines[i].xy;
        float c = fp.lines[i].z + SNAP_TEXELS * texel * (abs(n.x) + abs(n.y)) - n.y * yc;
        if (i >= fp.line_count) continue;
        if (n.x > 1e-6) hi = min(hi, c / n.x);
        else if (n.x < -1e-6) lo = max(lo, c / n.x);
    }
    lo = clamp(lo, -3.0, 3.0);      // an excluded row may push them far out: keep int() defined
    hi = clamp(hi, -3.0, 3.0);
    int first = int(ceil((lo + 1.0) / texel - 0.5 - 0.5));
    int last = int(floor((hi + 1.0) / texel - 0.5 + 0.5));
    return ivec2(max(first, columns.x), min(last, columns.y));
}

#if !HYBRID
// Whether the footprint's lines leave any of the tile's texel centres inside, and (with
// z-cull) the tile holds a node the triangle may shadow.
bool touches_tile(Footprint fp, ivec2 tile) {
#if ZCULL
    int tiles_per_side = (u_light_res + TILE - 1) / TILE;
    // By the nearest depth: the whole triangle lies behind every node of the tile.
    if (!may_shadow(fp.depth_min - 1e-6, tile_furthest[tile.y * tiles_per_side + tile.x])) return false;
#endif
    vec2 scale = vec2(2.0 / float(u_light_res));
    vec2 lo = (vec2(tile * TILE) + 0.5) * scale - 1.0;
    vec2 hi = lo + float(TILE - 1) * scale;
    bool inside = true;
    for (int i = 0; i < 3; ++i) {      // unrolled: no loop budget spent (see in_footprint)
        vec2 n = fp.lines[i].xy;
        vec2 nearest = vec2(n.x > 0.0 ? lo.x : hi.x, n.y > 0.0 ? lo.y : hi.y);
        float c = fp.lines[i].z + SNAP_TEXELS * scale.x * (abs(n.x) + abs(n.y));
        if (i < fp.line_count) inside = inside && dot(n, nearest) <= c;
    }
    return inside;
}

// A stored large footprint, as the walk needs it.
Footprint stored_footprint(uint record, out uint triangle) {
    LargeFootprint stored = large[record];
    Footprint fp;
    fp.edge0 = stored.edge0; fp.edge1 = stored.edge1; fp.edge2 = stored.edge2; fp.plane = stored.plane;
    fp.bounds = stored.bounds;
    for (int i = 0; i < 3; ++i) fp.lines[i] = stored.lines[i].xyz;
    fp.depth_plane = vec3(stored.lines[0].w, stored.lines[1].w, stored.lines[2].w);
    fp.depth_min = uintBitsToFloat(stored.info.x);
    fp.line_count = int(stored.info.y);
    triangle = stored.info.z;
    return fp;
}
#endif

// Triangle t of the bound chunk: its conservative footprint in this light frustum.
bool triangle_footprint(uint t, out Footprint fp) {
    vec3 a, b, c;
    triangle_corners(t, a, b, c);
    return light_footprint(a, b, c, fp);
}

#if STAGE == WALK_STAGE_TRIANGLES
void run_stage() {
    uint t = u_first_listed + linear_group_index() * 64u + gl_LocalInvocationIndex;
    if (t >= u_triangles) return;
    Footprint fp;
    if (!triangle_footprint(t, fp)) return;
    ivec4 range = texel_range(fp);
    ivec2 size = range.zw - range.xy + 1;
    if (any(lessThanEqual(size, ivec2(0)))) return;
    if (size.x * size.y <= u_inline_texels) {
#if INLINE_WALKS
        Occluder occluder = make_occluder(fp.edge0, fp.edge1, fp.edge2, fp.plane);
        WalkCounts counts = WalkCounts(0u, 0u, 0u, 0u);
        for (int y = range.y; y <= range.w; ++y) {
            ivec2 span = row_span(fp, y, range.xz);
            for (int x = span.x; x <= span.y; ++x) {
                visit(fp, occluder, u_first_triangle + t, ivec2(x, y), counts);
            }
        }
        add_walk_counts(counts);
        add_fragments();
#endif
        return;
    }
#if HYBRID
    // A large footprint: the light raster draws it (in no fixed order: the masks do not depend
    // on it, the test counts of node removal may).
    keep_triangle(atomicAdd(kept_index_count, 3u) / 3u, t, u_first_triangle + t);
#if COUNTERS
    atomicAdd(counters[CTR_LIGHT_TRIANGLES], 1u);
#endif
#else
    // A large footprint: stored, for stage 2 to list its tiles.
    uint record = atomicAdd(large_count, 1u);
    if (record < u_large_capacity) {
        // The lines' w: the z-cull depth plane. info: nearest depth, line count, the
        // triangle's index in the scene (test records).
        large[record] = LargeFootprint(fp.edge0, fp.edge1, fp.edge2, fp.plane, fp.bounds,
            vec4[3](vec4(fp.lines[0], fp.depth_plane.x), vec4(fp.lines[1], fp.depth_plane.y),
                    vec4(fp.lines[2], fp.depth_plane.z)),
            uvec4(floatBitsToUint(fp.depth_min), uint(fp.line_count), u_first_triangle + t, 0u));
    }
#endif
}
#elif STAGE == WALK_STAGE_LIST_TILES
void run_stage() {
    uint record = u_first_large + linear_group_index();
    if (record >= u_large_end) return;
    uint triangle;
    Footprint fp = stored_footprint(record, triangle);
    ivec4 range = texel_range(fp);
    ivec4 tiles_range = ivec4(range.xy / TILE, range.zw / TILE);
    int columns = tiles_range.z - tiles_range.x + 1;
    int count = columns * (tiles_range.w - tiles_range.y + 1);
    // This invocation's share of the box's tiles, counted first so one atomic reserves them.
    uint touched = 0u;
    for (int i = int(gl_LocalInvocationIndex); i < count; i += LISTERS) {
        if (touches_tile(fp, tiles_range.xy + ivec2(i % columns, i / columns))) ++touched;
    }
    if (touched == 0u) return;
    uint slot = atomicAdd(tile_count, touched);
    for (int i = int(gl_LocalInvocationIndex); i < count; i += LISTERS) {
        ivec2 tile = tiles_range.xy + ivec2(i % columns, i / columns);
        if (!touches_tile(fp, tile)) continue;
        if (slot < u_tile_capacity) tiles[slot] = uvec2(record, uint(tile.y) << 16 | uint(tile.x));
        ++slot;
    }
}
#elif STAGE == WALK_STAGE_TILE_DEPTHS
void run_stage() {
    int tiles_per_side = (u_light_res + TILE - 1) / TILE;
    uint tile = linear_group_index() * 64u + gl_LocalInvocationIndex;
    if (tile >= uint(tiles_per_side * tiles_per_side)) return;
    ivec2 first = ivec2(int(tile) % tiles_per_side, int(tile) / tiles_per_side) * TILE;
    ivec2 last = min(first + TILE, ivec2(u_light_res)) - 1;
    uint furthest = 0u;     // positive float bits order as the floats do
    for (int y = first.y; y <= last.y; ++y) {
        for (int x = first.x; x <= last.x; ++x) {
            furthest = max(furthest, furthest_depth[grid_texel(u_grid_offset, ivec2(x, y))]);
        }
    }
    tile_furthest[tile] = furthest;
}
#else
void run_stage() {
    uint item = linear_group_index();
    if (item >= u_tiles) return;
    uvec2 listed = tiles[item];
    uint triangle;
    Footprint fp = stored_footprint(listed.x, triangle);
    ivec4 range = texel_range(fp);
    ivec2 first = ivec2(listed.y & 0xffffu, listed.y >> 16) * TILE
        + ivec2(gl_LocalInvocationID.xy) * PER_SIDE;
    Occluder occluder = make_occluder(fp.edge0, fp.edge1, fp.edge2, fp.plane);
    WalkCounts counts = WalkCounts(0u, 0u, 0u, 0u);
    for (int j = 0; j < PER_SIDE; ++j) {
        for (int i = 0; i < PER_SIDE; ++i) {
            ivec2 t = first + ivec2(i, j);
            if (any(lessThan(t, range.xy)) || any(greaterThan(t, range.zw))) continue;
            visit(fp, occluder, triangle, t, counts);
        }
    }
    add_walk_counts(counts);
    add_fragments();
}
#endif

void main() {
    run_stage();
    check_loop_budget();
}
