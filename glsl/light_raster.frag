#version 430
// Pass 5, list traversal and visibility tests (paper 4, 5.5, 6.6-6.8).
// Each light-space fragment walks its texel's list and tests every listed pixel against the
// fragment's triangle:
//  SPP == 1: the exact four-plane ray-triangle test on the pixel's shadow-ray origin;
//  SPP > 1:  the frustum-triangle test: each of the four planes becomes a line in the pixel's
//            sub-pixel offset space, looked up in the edge-mask table, and the masks ANDed.
layout(early_fragment_tests) in;
#include "common/encode.glsl"
#include "common/buffers.glsl"
#ifndef SPP
#error "SPP must be defined (samples per pixel)"
#endif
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

const uint FULL_MASK = SPP == 32 ? 0xffffffffu : ((1u << SPP) - 1u);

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
uniform uint u_grid_offset;     // this frustum's first texel in the per-texel buffers

#if SPP == 1
// One node per pixel: the handle is pixel + 1.
uint pixel_of(uint node) { return node_pixel(node); }

struct SampleRecord { vec3 origin; };

SampleRecord load_sample(uint pixel) { return SampleRecord(samples[pixel].xyz); }

// Bit 0 set when the shadow ray from the origin towards the light hits the triangle.
uint occluded_by_triangle(SampleRecord s) {
    vec4 p = vec4(s.origin, 1.0);
    bool hit = dot(g_edge0, p) >= 0.0 && dot(g_edge1, p) >= 0.0 && dot(g_edge2, p) >= 0.0
        && dot(g_plane, p) < 0.0;
    return hit ? 1u : 0u;
}
void prepare_planes() {}
#else
#ifndef MASK_TEST_EXACT
#error "MASK_TEST_EXACT must be defined (0: edge-mask table, 1: every sample tested exactly)"
#endif
#include "common/edge_masks.glsl"
FRAMES_BUFFER(readonly);
uniform vec2 u_sample_offsets[SPP];

// The exact mask of samples with a*o.x + b*o.y + c >= 0 (the table's quality reference).
uint exact_mask(float a, float b, float c) {
    uint mask = 0u;
    for (int i = 0; i < SPP; ++i) {
        if (a * u_sample_offsets[i].x + b * u_sample_offsets[i].y + c >= 0.0) mask |= 1u << uint(i);
    }
    return mask;
}
uniform vec3 u_eye_local;
uniform vec3 u_ray_dx;
uniform vec3 u_ray_dy;

// Up to eight nodes per pixel: the handle is pixel * 8 + slot + 1.
uint pixel_of(uint node) { return (node - 1u) / NODES_PER_PIXEL; }

struct SampleRecord { vec3 ray; vec4 frame; };   // D0, (N.D0, N.Dx, N.Dy, h)

SampleRecord load_sample(uint pixel) { return SampleRecord(samples[pixel].xyz, frames[pixel]); }

// Per fragment: the four planes oriented so that the shadowed side is positive, and each
// plane's value at the eye and its rates along the pixel's ray steps.
vec4 planes[4];
vec3 plane_terms[4];     // (n.E + d, n.Dx, n.Dy)

void prepare_planes() {
    planes[0] = g_edge0;
    planes[1] = g_edge1;
    planes[2] = g_edge2;
    planes[3] = -g_plane;
    for (int j = 0; j < 4; ++j) {
        vec3 n = planes[j].xyz;
        plane_terms[j] = vec3(dot(n, u_eye_local) + planes[j].w, dot(n, u_ray_dx), dot(n, u_ray_dy));
    }
}

// Samples of the pixel whose shadow rays hit the triangle. For a plane g(x) = n.x + d and the
// footprint S(o) = E + D(o) h / (N.D(o)), g(S(o)) * (N.D(o)) is linear in the offset o, and
// N.D(o) < 0 on a camera-facing surface: so "g(S(o)) >= 0" is the line
//     -[k (N.D0) + h (n.D0)] - [k (N.Dx) + h (n.Dx)] o.x - [k (N.Dy) + h (n.Dy)] o.y >= 0,
// with k = g(E): exact for the projective footprint, no linearisation.
uint occluded_by_triangle(SampleRecord s) {
    uint mask = FULL_MASK;
    for (int j = 0; j < 4 && mask != 0u; ++j) {
        vec3 t = plane_terms[j];
        float c = t.x * s.frame.x + s.frame.w * dot(planes[j].xyz, s.ray);
        float a = t.x * s.frame.y + s.frame.w * t.y;
        float b = t.x * s.frame.z + s.frame.w * t.z;
#if MASK_TEST_EXACT
        mask &= exact_mask(-a, -b, -c);
#else
        mask &= edge_mask(-a, -b, -c);
#endif
    }
    return mask;
}
#endif

void main() {
    // Offset-edge triangles overshoot at their corners: keep the dilated bounding box only.
    vec2 ndc = gl_FragCoord.xy * (2.0 / float(u_light_res)) - 1.0;
    if (any(lessThan(ndc, g_bounds.xy)) || any(greaterThan(ndc, g_bounds.zw))) discard;
    ivec2 t = ivec2(gl_FragCoord.xy);
    uint texel = u_grid_offset + uint(t.y * u_light_res + t.x);
    prepare_planes();
    uint node = izb_heads[texel];
    uint prev = IZB_NULL;
    uint tests = 0u, updates = 0u, removed = 0u;
#if PIPELINED
    SampleRecord record = load_sample(node != IZB_NULL ? pixel_of(node) : 0u);
#endif
    while (node != IZB_NULL) {
        uint pixel = pixel_of(node);
        uint next = next_node[node - 1u];
#if PIPELINED
        // Software pipelining (6.8): start the next node's loads before this node's test.
        SampleRecord next_record = load_sample(next != IZB_NULL ? pixel_of(next) : pixel);
#else
        SampleRecord record = load_sample(pixel);
#endif
        uint mask = occluded[pixel];
        bool unlink = false;
#if NODE_REMOVAL
        unlink = mask == FULL_MASK;     // fully shadowed by earlier triangles: drop it (6.6)
#endif
        if (!unlink) {
            ++tests;
            uint hit = occluded_by_triangle(record);
#if SKIP_UNCHANGED
            uint added = hit & ~mask;       // only write what changes (6.7)
#else
            uint added = hit;
#endif
            if (added != 0u) {
                atomicOr(occluded[pixel], added);
                ++updates;
            }
#if NODE_REMOVAL
            unlink = (mask | hit) == FULL_MASK;
#endif
        }
        if (unlink) {
            // No atomics needed: a race only leaves a shadowed node linked (6.6).
            if (prev == IZB_NULL) izb_heads[texel] = next;
            else next_node[prev - 1u] = next;
            ++removed;
        } else {
            prev = node;
        }
        node = next;
#if PIPELINED
        record = next_record;
#endif
    }
#if COUNTERS
    if (tests > 0u) atomicAdd(counters[CTR_VISIBILITY_TESTS], tests);
    if (updates > 0u) atomicAdd(counters[CTR_MASK_UPDATES], updates);
    if (removed > 0u) atomicAdd(counters[CTR_NODES_REMOVED], removed);
#endif
}
