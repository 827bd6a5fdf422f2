#version 430
// Pass 2, scene bounds -> light frusta (paper 5.2, 6.4): reductions over the visible samples.
// BOUNDS_MODE 0: scene-local AABB and eye-depth range of the valid pixels' raised points (to
//                split cascades and aim a single point-light frustum), into slot 0.
// BOUNDS_MODE 1: per light frustum, the samples' extents in that frustum's view space:
//                (x, y, depth) for directional lights, (x/depth, y/depth, depth) for
//                positional ones, and how many lie behind the light's plane.
//                Also each frustum's scene-local box of the same points, for the raster's
//                plane cull (common/light_footprint.glsl's samples_in_front).
// Multi-sample pixels contribute their footprint's four corners, each footprint to every
// frustum it touches (so each frustum holds its footprints whole: the cascades' overlap).
// ROTATED_FIT 1 (cascades): also each frustum's extents along six more directions in the
// light's image plane, at multiples of 22.5 degrees, so the host can turn each cascade's grid
// to its samples' smallest bounding rectangle (light_fit.rotated_extents).
// Each invocation reduces a PIXELS_PER_SIDE-square pixel block in registers first
// (izbshadow/pipeline/passes/bounds.py): atomics are slow on llvmpipe.
// Mode 0 may read every STRIDE-th pixel of each row and column: the splits need the depth
// range only roughly (the outer splits are open), and mode 1 then fits every frustum to all
// of its samples.
layout(local_size_x = 8, local_size_y = 8) in;
#ifndef STRIDE
#error "STRIDE must be defined (1 reads every pixel; mode 0 may sample every STRIDE-th)"
#endif
#ifndef PIXELS_PER_SIDE
#error "PIXELS_PER_SIDE must be defined (each invocation reduces a square of this many pixels a side)"
#endif
const int GROUP_PIXELS = 8 * PIXELS_PER_SIDE * STRIDE;   // pixels per group side (passes/bounds.py)
#include "common/encode.glsl"
#include "common/dispatch.glsl"
#include "common/gbuffer.glsl"
#include "common/camera.glsl"
#include "common/light.glsl"
#include "common/sample.glsl"
#include "common/footprint.glsl"
#include "common/frusta.glsl"
#ifndef BOUNDS_MODE
#error "BOUNDS_MODE must be defined (0 samples' AABB and eye depths, 1 per-frustum extents)"
#endif
#ifndef SPP
#error "SPP must be defined (samples per pixel)"
#endif
#ifndef ROTATED_FIT
#error "ROTATED_FIT must be defined (1: also the extents along six rotated directions)"
#endif

uniform mat4 u_light_views[MAX_FRUSTA];

// Per value: x, y, depth, (unused), then the directions at 22.5, 45, 67.5, 112.5, 135 and
// 157.5 degrees (and two unused), then the scene-local box x, y, z (and one unused): see
// izbshadow/pipeline/layout.py (SLOT_*).
const int BOX_VALUE = SLOT_BOX_VALUE;
struct Slot { uint lo[SLOT_VALUES]; uint hi[SLOT_VALUES]; uint count; uint behind; uint pad0; uint pad1; };
layout(std430, binding = BINDING_BOUNDS) buffer Bounds { Slot slots[MAX_FRUSTA]; };

#ifndef FRUSTA
#error "FRUSTA must be defined (the frame's number of light frusta)"
#endif
const int SLOTS = BOUNDS_MODE == 0 ? 1 : FRUSTA;
const int VECS = ROTATED_FIT == 1 && BOUNDS_MODE == 1 ? 3 : 1;  // vec4s of values per slot
shared uint s_lo[SLOTS * VECS * 4], s_hi[SLOTS * VECS * 4], s_count[SLOTS], s_behind[SLOTS];
shared uint s_box_lo[SLOTS * 3], s_box_hi[SLOTS * 3];

// Unit directions in the light's image plane at 22.5-degree steps, less x and y themselves.
const vec4 ROT_X = vec4(0.92387953, 0.70710678, 0.38268343, -0.38268343);
const vec4 ROT_Y = vec4(0.38268343, 0.70710678, 0.92387953, 0.92387953);
const vec4 ROT_X2 = vec4(-0.70710678, -0.92387953, 0.0, 0.0);
const vec4 ROT_Y2 = vec4(0.70710678, 0.38268343, 0.0, 0.0);

// Per-invocation partial results. Every loop over slots runs to the constant SLOTS so the
// compiler unrolls it and keeps these in registers: indexed dynamically they would spill to
// memory, and every point would load and store them there.
vec4 lo[SLOTS * VECS], hi[SLOTS * VECS];

// Mode 1's fourth value and the last two turned ones carry nothing: their atomics are skipped.
bool unused_value(int v, int c) {
    return BOUNDS_MODE == 1 && ((v == 0 && c == 3) || (v == 2 && c >= 2));
}
uint count[SLOTS], behind[SLOTS];
vec3 box_lo[SLOTS], box_hi[SLOTS];   // mode 1: scene-local box of each frustum's points

// A point's extents value in frustum f's view space: (x, y, depth) for directional lights,
// (x/depth, y/depth, depth) for positional ones; w = 1 when it is at or behind the light.
vec4 light_view_value(int f, vec3 p) {
    vec3 lv = (u_light_views[f] * vec4(p, 1.0)).xyz;
    float depth = -lv.z;
#if LIGHT_POSITIONAL
    if (!(depth > 0.0)) return vec4(0.0, 0.0, 0.0, 1.0);
    return vec4(lv.xy / depth, depth, 0.0);
#else
    return vec4(lv.xy, depth, 0.0);
#endif
}

// One point of a sample (or footprint) that belongs to the frusta in `mask`.
void add_point(vec3 p, uint mask) {
#if BOUNDS_MODE == 0
    vec4 value = vec4(p, dot(p - u_eye_local, u_view_forward));
    lo[0] = min(lo[0], value);
    hi[0] = max(hi[0], value);
#else
#if FRUSTUM_LAYOUT == LAYOUT_CASCADES
    // Cascades share one light view: transform the point once, not once per cascade.
    vec4 shared_value = light_view_value(0, p);
#endif
    for (int f = 0; f < SLOTS; ++f) {
        if ((mask & (1u << uint(f))) == 0u) continue;
        // Points behind a positional light's plane too: the box bounds every tested point.
        box_lo[f] = min(box_lo[f], p);
        box_hi[f] = max(box_hi[f], p);
#if FRUSTUM_LAYOUT == LAYOUT_CASCADES
        vec4 value = shared_value;
#else
        vec4 value = light_view_value(f, p);
#endif
        if (value.w != 0.0) {
            ++behind[f];
            continue;
        }
        lo[f * VECS] = min(lo[f * VECS], value);
        hi[f * VECS] = max(hi[f * VECS], value);
#if ROTATED_FIT
        vec4 turned = ROT_X * value.x + ROT_Y * value.y;
        vec4 turned2 = ROT_X2 * value.x + ROT_Y2 * value.y;
        lo[f * VECS + 1] = min(lo[f * VECS + 1], turned);
        hi[f * VECS + 1] = max(hi[f * VECS + 1], turned);
        lo[f * VECS + 2] = min(lo[f * VECS + 2], turned2);
        hi[f * VECS + 2] = max(hi[f * VECS + 2], turned2);
#endif
    }
#endif
}

void count_in(uint mask) {
    for (int f = 0; f < SLOTS; ++f) {
        if ((mask & (1u << uint(f))) != 0u) ++count[f];
    }
}

void main() {
    if (gl_LocalInvocationIndex < uint(SLOTS)) {
        uint s = gl_LocalInvocationIndex;
        for (int c = 0; c < VECS * 4; ++c) {
            s_lo[s * uint(VECS * 4) + uint(c)] = 0xffffffffu;
            s_hi[s * uint(VECS * 4) + uint(c)] = 0u;
        }
        for (int c = 0; c < 3; ++c) {
            s_box_lo[s * 3u + uint(c)] = 0xffffffffu;
            s_box_hi[s * 3u + uint(c)] = 0u;
        }
        s_count[s] = 0u;
        s_behind[s] = 0u;
    }
    for (int s = 0; s < SLOTS * VECS; ++s) { lo[s] = vec4(3.0e38); hi[s] = vec4(-3.0e38); }
    for (int s = 0; s < SLOTS; ++s) {
        count[s] = 0u;
        behind[s] = 0u;
        box_lo[s] = vec3(3.0e38);
        box_hi[s] = vec3(-3.0e38);
    }
    barrier();
    ivec2 base = ivec2(grid_group_id()) * GROUP_PIXELS
        + ivec2(gl_LocalInvocationID.xy) * (PIXELS_PER_SIDE * STRIDE);
    for (int j = 0; j < PIXELS_PER_SIDE; ++j) {
        for (int i = 0; i < PIXELS_PER_SIDE; ++i) {
            ivec2 pix = base + ivec2(i, j) * STRIDE;
            if (any(greaterThanEqual(pix, u_screen))) continue;
            vec4 gp = texelFetch(u_gposition, pix, 0);
            if (gp.w == 0.0) continue;
            vec3 n = surface_normal(gp);
            if (!faces_light(gp.xyz, n)) continue;
            vec3 raised = ray_origin(gp.xyz, n);
#if BOUNDS_MODE == 0
            // The cascade splits need only where the pixels are: a footprint's corners can
            // reach 20x further (surfaces seen edge-on) and would stretch every split.
            uint mask = 1u;
            add_point(raised, mask);
#elif SPP > 1
            vec3 d0 = pixel_ray(pix, u_screen.y);
            vec4 frame = vec4(dot(n, d0), dot(n, u_ray_dx), dot(n, u_ray_dy), dot(n, raised - u_eye_local));
            const vec2 offsets[4] = vec2[4](vec2(-0.5, -0.5), vec2(0.5, -0.5), vec2(0.5, 0.5), vec2(-0.5, 0.5));
            vec3 corners[4];
            for (int k = 0; k < 4; ++k) corners[k] = footprint_point(u_eye_local, d0, frame, offsets[k]);
            uint mask = frusta_of_footprint(corners);
            for (int k = 0; k < 4; ++k) add_point(corners[k], mask);
#else
            uint mask = 1u << uint(frustum_of(raised));
            add_point(raised, mask);
#endif
            count_in(mask);
        }
    }
    for (int s = 0; s < SLOTS; ++s) {
        if (count[s] == 0u && behind[s] == 0u) continue;
        for (int v = 0; v < VECS; ++v) {
            for (int c = 0; c < 4; ++c) {
                if (unused_value(v, c)) continue;
                atomicMin(s_lo[(s * VECS + v) * 4 + c], float_to_ordered(lo[s * VECS + v][c]));
                atomicMax(s_hi[(s * VECS + v) * 4 + c], float_to_ordered(hi[s * VECS + v][c]));
            }
        }
#if BOUNDS_MODE == 1
        for (int c = 0; c < 3; ++c) {
            atomicMin(s_box_lo[s * 3 + c], float_to_ordered(box_lo[s][c]));
            atomicMax(s_box_hi[s * 3 + c], float_to_ordered(box_hi[s][c]));
        }
#endif
        atomicAdd(s_count[s], count[s]);
        atomicAdd(s_behind[s], behind[s]);
    }
    barrier();
    if (gl_LocalInvocationIndex < uint(SLOTS)) {
        uint s = gl_LocalInvocationIndex;
        if (s_count[s] > 0u || s_behind[s] > 0u) {
            for (int c = 0; c < VECS * 4; ++c) {
                if (unused_value(c / 4, c % 4)) continue;
                atomicMin(slots[s].lo[c], s_lo[s * uint(VECS * 4) + uint(c)]);
                atomicMax(slots[s].hi[c], s_hi[s * uint(VECS * 4) + uint(c)]);
            }
#if BOUNDS_MODE == 1
            for (int c = 0; c < 3; ++c) {
                atomicMin(slots[s].lo[BOX_VALUE + c], s_box_lo[s * 3u + uint(c)]);
                atomicMax(slots[s].hi[BOX_VALUE + c], s_box_hi[s * 3u + uint(c)]);
            }
#endif
            atomicAdd(slots[s].count, s_count[s]);
            atomicAdd(slots[s].behind, s_behind[s]);
        }
    }
}
