#version 430
// Settings.hot_spots, after the build: the longest list of each of HOT_TILE_SIDE^2 tiles of one
// frustum's grid (atomicMax into hot_tiles, frustum-major), which the host reads to place
// hot-spot frusta over the longest lists (izbshadow/pipeline/passes/hot_spots.py).
layout(local_size_x = 16, local_size_y = 16) in;
#include "common/buffers.glsl"
#include "common/dispatch.glsl"
#include "common/light_space.glsl"

LIST_LENGTH_BUFFER(readonly);
layout(std430, binding = BINDING_HOT_TILES) buffer HotTiles { uint hot_tiles[]; };
uniform int u_frustum;

void main() {
    ivec2 t = ivec2(grid_group_id()) * 16 + ivec2(gl_LocalInvocationID.xy);
    if (any(greaterThanEqual(t, ivec2(u_light_res)))) return;
    uint length = list_length[grid_texel(u_grid_offset, t)];
    if (length == 0u) return;
    ivec2 tile = t * HOT_TILE_SIDE / u_light_res;
    atomicMax(hot_tiles[(u_frustum * HOT_TILE_SIDE + tile.y) * HOT_TILE_SIDE + tile.x], length);
}
