#version 430
// Pass 5, list traversal and visibility tests (paper 5.5, 6.6-6.8), 1 sample per pixel.
// Each light-space fragment walks its texel's list and runs the exact four-plane
// ray-triangle test on every listed pixel's shadow-ray origin.
layout(early_fragment_tests) in;
#include "common/encode.glsl"
#include "common/buffers.glsl"
#ifndef NODE_REMOVAL
#error "NODE_REMOVAL must be defined (0/1)"
#endif
#ifndef SKIP_UNCHANGED
#error "SKIP_UNCHANGED must be defined (0/1)"
#endif
#ifndef PIPELINED
#error "PIPELINED must be defined (0/1)"
#endif
#ifndef COUNTERS
#error "COUNTERS must be defined (0/1)"
#endif

flat in vec4 g_edge0;
flat in vec4 g_edge1;
flat in vec4 g_edge2;
flat in vec4 g_plane;
flat in vec4 g_bounds;

SAMPLES_BUFFER(readonly);
HEADS_BUFFER();
NEXT_NODES_BUFFER();
OCCLUDED_BUFFER();
COUNTERS_BUFFER;
uniform int u_light_res;

const uint FULL_MASK = 1u;

// The shadow ray from o towards the light hits this triangle.
bool occludes(vec3 o) {
    vec4 p = vec4(o, 1.0);
    return dot(g_edge0, p) >= 0.0 && dot(g_edge1, p) >= 0.0 && dot(g_edge2, p) >= 0.0
        && dot(g_plane, p) < 0.0;
}

vec3 sample_origin(uint pixel) {
    return samples[pixel].xyz;
}

void main() {
    // Offset-edge triangles overshoot at their corners: keep the dilated bounding box only.
    vec2 ndc = gl_FragCoord.xy * (2.0 / float(u_light_res)) - 1.0;
    if (any(lessThan(ndc, g_bounds.xy)) || any(greaterThan(ndc, g_bounds.zw))) discard;
    ivec2 t = ivec2(gl_FragCoord.xy);
    uint texel = uint(t.y * u_light_res + t.x);
    uint node = izb_heads[texel];
    uint prev = IZB_NULL;
    uint tests = 0u, updates = 0u, removed = 0u;
#if PIPELINED
    vec3 origin = node != IZB_NULL ? sample_origin(node_pixel(node)) : vec3(0.0);
#endif
    while (node != IZB_NULL) {
        uint pixel = node_pixel(node);
        uint next = next_node[pixel];
#if PIPELINED
        // Software pipelining (6.8): start the next node's loads before this node's test.
        vec3 next_origin = next != IZB_NULL ? sample_origin(node_pixel(next)) : vec3(0.0);
#else
        vec3 origin = sample_origin(pixel);
#endif
        uint mask = occluded[pixel];
        bool unlink = false;
#if NODE_REMOVAL
        unlink = mask == FULL_MASK;     // shadowed by an earlier triangle: drop it (6.6)
#endif
        if (!unlink) {
            ++tests;
            if (occludes(origin)) {
#if SKIP_UNCHANGED
                if ((mask & FULL_MASK) != FULL_MASK) {      // only write what changes (6.7)
                    atomicOr(occluded[pixel], FULL_MASK);
                    ++updates;
                }
#else
                atomicOr(occluded[pixel], FULL_MASK);
                ++updates;
#endif
#if NODE_REMOVAL
                unlink = true;
#endif
            }
        }
        if (unlink) {
            // No atomics needed: a race only leaves a shadowed node linked (6.6).
            if (prev == IZB_NULL) izb_heads[texel] = next;
            else next_node[node_pixel(prev)] = next;
            ++removed;
        } else {
            prev = node;
        }
        node = next;
#if PIPELINED
        origin = next_origin;
#endif
    }
#if COUNTERS
    if (tests > 0u) atomicAdd(counters[CTR_VISIBILITY_TESTS], tests);
    if (updates > 0u) atomicAdd(counters[CTR_MASK_UPDATES], updates);
    if (removed > 0u) atomicAdd(counters[CTR_NODES_REMOVED], removed);
#endif
}
