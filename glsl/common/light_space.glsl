// Light-space transform of the frustum being drawn (raster, z-cull, shadow map): one matrix
// whose rows give clip x, clip y, linear depth and clip w. Linear depth is 0 at the nearest
// possible occluder and 1 at the frustum's furthest sample; it is not divided by w, so it stays
// linear for perspective lights too.
uniform mat4 u_light_matrix;
uniform int u_light_res;        // side of each frustum's light grid, texels
uniform uint u_grid_offset;     // first texel of this frustum's grid in the per-texel buffers

// The per-texel buffers hold each grid in GRID_TILE_SIDE^2 tiles, row-major within a tile and
// tiles row-major (izbshadow/pipeline/layout.py): a raster block's or a footprint's texels
// share cache lines. A grid takes whole tiles, grid_texels() of them.
uint grid_tiles_per_row() { return (uint(u_light_res) + GRID_TILE_SIDE - 1u) / GRID_TILE_SIDE; }
uint grid_texels() {
    uint tiles = grid_tiles_per_row();
    return tiles * tiles * (GRID_TILE_SIDE * GRID_TILE_SIDE);
}
// Texel t (x, y; inside the grid) of the grid starting at `grid`.
uint grid_texel(uint grid, ivec2 t) {
    uvec2 tile = uvec2(t) / GRID_TILE_SIDE, within = uvec2(t) % GRID_TILE_SIDE;
    return grid + ((tile.y * grid_tiles_per_row() + tile.x) * GRID_TILE_SIDE + within.y) * GRID_TILE_SIDE + within.x;
}

vec4 light_transform(vec3 p) {
    return u_light_matrix * vec4(p, 1.0);
}

// Texel of the light grid a point projects to (clamped to the grid).
ivec2 light_texel(vec4 lc) {
    vec2 uv = lc.xy / lc.w * 0.5 + 0.5;
    return clamp(ivec2(floor(uv * float(u_light_res))), ivec2(0), ivec2(u_light_res - 1));
}

// The 2-D cross product (z of the 3-D one) of two vectors in the light's image plane: twice the
// signed area they span, positive when b turns counter-clockwise from a.
float cross2(vec2 a, vec2 b) { return a.x * b.y - a.y * b.x; }
