#version 430
// Pass 5, list traversal and visibility tests (paper 4, 5.5, 6.6-6.8).
// Each light-space fragment walks its texel's list (common/list_walk.glsl) and tests every
// listed pixel against the fragment's triangle:
//  SPP == 1: the exact four-plane ray-triangle test on the pixel's shadow-ray origin;
//  SPP > 1:  the frustum-triangle test: each of the four planes becomes a line in the pixel's
//            sub-pixel offset space, looked up in the edge-mask table, and the masks ANDed.
layout(early_fragment_tests) in;
#include "common/light_space.glsl"
#include "common/visibility_test.glsl"
#include "common/list_walk.glsl"
#include "common/loop_budget.glsl"
#ifndef PROFILE_STAGE
#error "PROFILE_STAGE must be defined (0 full; profiling only: 1 walk no list, 2 discard all)"
#endif

flat in vec4 g_edge0;
flat in vec4 g_edge1;
flat in vec4 g_edge2;
flat in vec4 g_plane;
flat in vec4 g_bounds;
flat in uint g_triangle;

void main() {
#if PROFILE_STAGE == 2
    discard;    // profiling: the geometry stage and rasterisation alone
#endif
    // Offset-edge triangles overshoot at their corners: keep the dilated bounding box only.
    vec2 ndc = gl_FragCoord.xy * (2.0 / float(u_light_res)) - 1.0;
    if (any(lessThan(ndc, g_bounds.xy)) || any(greaterThan(ndc, g_bounds.zw))) discard;
    ivec2 t = ivec2(gl_FragCoord.xy);
    uint texel = grid_texel(u_grid_offset, t);
    Occluder occluder = make_occluder(g_edge0, g_edge1, g_edge2, g_plane);
    WalkCounts counts = WalkCounts(0u, 0u, 0u, 0u);
#if PROFILE_STAGE != 1     // profiling (1): the fragments run, no list is walked
    walk_list(texel, occluder, g_triangle, counts);
#endif
    add_walk_counts(counts);
    // Only a long walk can spend the budget: even the exact 32-spp test runs about 4 x 32 loop
    // iterations a node, so 64 nodes or fewer in every lane of a vector stay
    // far inside it.
    if (counts.visited > 64u) check_loop_budget();
}
