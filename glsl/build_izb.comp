#version 430
// Pass 3, build the IZB (paper 5.3, 6.2): every visible pixel goes into its light texel's list,
// in the grid of the light frustum (cascade or cube face, 6.4) its sample belongs to.
// Nodes are preallocated, one per pixel: the node address is the pixel index, so a node holds
// only `next` and insertion is one atomicExchange on the texel's head. The host clears heads,
// furthest depths, occlusion masks and (with LIST_LENGTHS) list lengths to 0 beforehand; next
// pointers are written as their nodes are linked.
// 8x8 invocations of PIXELS_PER_SIDE-square pixel blocks each (passes/build_izb.py): counters
// add up in registers and reach shared memory once per invocation (shared atomics are slow on
// llvmpipe).
layout(local_size_x = 8, local_size_y = 8) in;
#ifndef PIXELS_PER_SIDE
#error "PIXELS_PER_SIDE must be defined (each invocation builds a square of this many pixels a side)"
#endif
#include "common/encode.glsl"
#include "common/buffers.glsl"
#include "common/counters.glsl"
#include "common/dispatch.glsl"
#include "common/gbuffer.glsl"
#include "common/light.glsl"
#include "common/sample.glsl"
#include "common/light_space.glsl"
#include "common/frusta.glsl"
#ifndef NL_CULLING
#error "NL_CULLING must be defined (0/1)"
#endif
#ifndef COUNTERS
#error "COUNTERS must be defined (0/1)"
#endif
#ifndef LIST_LENGTHS
#error "LIST_LENGTHS must be defined (1: count each list's length and the longest)"
#endif
#ifndef INSERT_NODES
#error "INSERT_NODES must be defined (0: only write samples, 1: also build the lists)"
#endif
#ifndef PREPASS
#error "PREPASS must be defined (1: leave out the samples glsl/prepass.frag proves lit or shadowed)"
#endif

SAMPLES_BUFFER(writeonly);
HEADS_BUFFER();
FURTHEST_DEPTH_BUFFER();
LIST_LENGTH_BUFFER();
NEXT_NODES_BUFFER(writeonly);
#if PREPASS
#include "common/prepass.glsl"
OCCLUDED_BUFFER(writeonly);
#endif

shared uint s_pixels;
shared uint s_valid;
shared uint s_nodes;
shared uint s_max_length;

void main() {
    if (gl_LocalInvocationIndex == 0u) {
        s_pixels = 0u; s_valid = 0u; s_nodes = 0u; s_max_length = 0u;
    }
    barrier();
    ivec2 base = ivec2(grid_group_id()) * (8 * PIXELS_PER_SIDE)
        + ivec2(gl_LocalInvocationID.xy) * PIXELS_PER_SIDE;
    uint pixels = 0u, valid_pixels = 0u, nodes = 0u, longest = 0u, proven_lit = 0u, proven_shadowed = 0u;
    uint hot_listed = 0u;   // Settings.hot_spots: pixels listed in a hot-spot frustum
    for (int j = 0; j < PIXELS_PER_SIDE; ++j) {
        for (int i = 0; i < PIXELS_PER_SIDE; ++i) {
            ivec2 pix = base + ivec2(i, j);
            if (any(greaterThanEqual(pix, u_screen))) continue;
            uint pixel = uint(pix.y * u_screen.x + pix.x);
            vec4 gp = texelFetch(u_gposition, pix, 0);
            if (gp.w == 0.0) {
                samples[pixel] = vec4(0.0, 0.0, 0.0, SAMPLE_BACKGROUND);
                continue;
            }
            vec3 n = surface_normal(gp);
            bool valid = faces_light(gp.xyz, n);
            vec3 o = ray_origin(gp.xyz, n);
            samples[pixel] = vec4(o, valid ? SAMPLE_VALID : SAMPLE_AWAY);
            ++pixels;
            if (valid) ++valid_pixels;
            int f = frustum_of(o);
            vec4 lc = light_transform_in(f, o);
            // A pixel facing away lies off the grid when the grid was fitted to the samples
            // facing the light only: leave it out rather than pile it onto a border texel
            // (its mask is never read).
            vec2 uv = lc.xy / lc.w;
            bool on_grid = valid || all(lessThanEqual(abs(uv), vec2(1.0)));
            if (INSERT_NODES == 1 && (valid || NL_CULLING == 0) && lc.w > 0.0 && on_grid) {
                ivec2 texel2 = light_texel(lc);
                uint texel = grid_texel(uint(f) * grid_texels(), texel2);
#if PREPASS
                // Only a sample inside the grid: one clamped onto a border texel is not in it.
                if (valid && all(lessThan(abs(uv), vec2(1.0)))) {
                    int proof = prepass_proof(texel, lc.z);
                    if (proof == PROVEN_LIT) { ++proven_lit; continue; }
                    if (proof == PROVEN_SHADOWED) {
                        occluded[pixel] = 1u;
                        ++proven_shadowed;
                        continue;
                    }
                }
#endif
                next_node[pixel] = atomicExchange(izb_heads[texel], node_handle(pixel));
                atomicMax(furthest_depth[texel], floatBitsToUint(max(lc.z, 0.0)));
                ++nodes;
                if (f >= u_base_frusta) ++hot_listed;
#if LIST_LENGTHS
                longest = max(longest, atomicAdd(list_length[texel], 1u) + 1u);
#endif
            }
        }
    }
#if COUNTERS
    if (pixels > 0u) {
        atomicAdd(s_pixels, pixels);
        atomicAdd(s_valid, valid_pixels);
        atomicAdd(s_nodes, nodes);
    }
#endif
#if LIST_LENGTHS
    if (longest > 0u) atomicMax(s_max_length, longest);
#endif
#if COUNTERS
    if (hot_listed > 0u) atomicAdd(counters[CTR_HOT_SPOT_SAMPLES], hot_listed);
#endif
#if PREPASS && COUNTERS
    // Straight to the frame's counters, one atomic each an invocation.
    if (proven_lit > 0u) atomicAdd(counters[CTR_PREPASS_LIT], proven_lit);
    if (proven_shadowed > 0u) atomicAdd(counters[CTR_PREPASS_SHADOWED], proven_shadowed);
    uint saved = proven_lit + proven_shadowed;     // a node each
    if (saved > 0u) atomicAdd(counters[CTR_PREPASS_NODES_SAVED], saved);
#endif
#if COUNTERS || LIST_LENGTHS
    barrier();
    if (gl_LocalInvocationIndex == 0u) {
        if (s_pixels > 0u) atomicAdd(counters[CTR_PIXELS], s_pixels);
        if (s_valid > 0u) atomicAdd(counters[CTR_VALID_PIXELS], s_valid);
        if (s_nodes > 0u) atomicAdd(counters[CTR_IZB_NODES], s_nodes);
        if (s_max_length > 0u) atomicMax(counters[CTR_MAX_LIST_LENGTH], s_max_length);
    }
#endif
}
