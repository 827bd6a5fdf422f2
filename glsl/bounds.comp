#version 430
// Pass 2, scene bounds -> light frustum (paper 5.2): a reduction over the visible samples.
// BOUNDS_MODE 0: scene-local AABB of the valid ray origins (to aim a point light).
// BOUNDS_MODE 1: extents in light view space: (x, y, depth) for directional lights,
//                (x/depth, y/depth, depth) for positional ones; counts samples behind the light.
// Each invocation reduces a PIXELS_PER_SIDE^2 block in registers first, so shared and global
// atomics run once per block instead of once per pixel (atomics dominate on llvmpipe).
layout(local_size_x = 8, local_size_y = 8) in;
const int PIXELS_PER_SIDE = 4;
const int GROUP_PIXELS = 8 * PIXELS_PER_SIDE;   // pixels per group side (see passes/bounds.py)
#include "common/encode.glsl"
#include "common/light.glsl"
#include "common/sample.glsl"
#include "common/footprint.glsl"
#ifndef SPP
#error "SPP must be defined (samples per pixel)"
#endif
#ifndef BOUNDS_MODE
#error "BOUNDS_MODE must be defined (0 world AABB, 1 light-space extents)"
#endif

layout(binding = 0) uniform sampler2D u_gposition;
layout(binding = 1) uniform sampler2D u_gnormal;
uniform ivec2 u_screen;
uniform mat4 u_light_view;      // used by BOUNDS_MODE 1
uniform ivec2 u_group_offset;   // for split dispatches

layout(std430, binding = 0) buffer Bounds {
    uint bounds_min[3];
    uint bounds_max[3];
    uint valid_count;
    uint behind_count;
};

shared uint s_min[3];
shared uint s_max[3];
shared uint s_count;
shared uint s_behind;

void main() {
    if (gl_LocalInvocationIndex == 0u) {
        for (int i = 0; i < 3; ++i) { s_min[i] = 0xffffffffu; s_max[i] = 0u; }
        s_count = 0u;
        s_behind = 0u;
    }
    barrier();
    ivec2 base = ivec2(gl_WorkGroupID.xy + uvec2(u_group_offset)) * GROUP_PIXELS
        + ivec2(gl_LocalInvocationID.xy) * PIXELS_PER_SIDE;
    vec3 lo = vec3(3.0e38), hi = vec3(-3.0e38);
    uint count = 0u, behind = 0u;
    for (int j = 0; j < PIXELS_PER_SIDE; ++j) {
        for (int i = 0; i < PIXELS_PER_SIDE; ++i) {
            ivec2 pix = base + ivec2(i, j);
            if (any(greaterThanEqual(pix, u_screen))) continue;
            vec4 gp = texelFetch(u_gposition, pix, 0);
            vec3 n = texelFetch(u_gnormal, pix, 0).xyz;
            if (gp.w == 0.0 || !faces_light(gp.xyz, n)) continue;
            vec3 raised = ray_origin(gp.xyz, n);
#if SPP > 1
            // Every sample of the footprint lies inside its four corners.
            vec3 d0 = pixel_ray(pix, u_screen.y);
            vec4 frame = vec4(dot(n, d0), dot(n, u_ray_dx), dot(n, u_ray_dy), dot(n, raised - u_eye_local));
            const vec2 corners[4] = vec2[4](vec2(-0.5, -0.5), vec2(0.5, -0.5), vec2(0.5, 0.5), vec2(-0.5, 0.5));
            for (int k = 0; k < 4; ++k) {
                vec3 value = footprint_point(u_eye_local, d0, frame, corners[k]);
#else
            {
                vec3 value = raised;
#endif
#if BOUNDS_MODE == 1
                vec3 lv = (u_light_view * vec4(value, 1.0)).xyz;
                float depth = -lv.z;
#if LIGHT_POSITIONAL
                if (depth > 0.0) {
                    value = vec3(lv.xy / depth, depth);
                } else {
                    ++behind;
                    value = vec3(0.0, 0.0, depth);
                }
#else
                value = vec3(lv.xy, depth);
#endif
#endif
                lo = min(lo, value);
                hi = max(hi, value);
            }
            ++count;
        }
    }
    if (count > 0u) {
        for (int i = 0; i < 3; ++i) {
            atomicMin(s_min[i], float_to_ordered(lo[i]));
            atomicMax(s_max[i], float_to_ordered(hi[i]));
        }
        atomicAdd(s_count, count);
        if (behind > 0u) atomicAdd(s_behind, behind);
    }
    barrier();
    if (gl_LocalInvocationIndex == 0u && s_count > 0u) {
        for (int i = 0; i < 3; ++i) {
            atomicMin(bounds_min[i], s_min[i]);
            atomicMax(bounds_max[i], s_max[i]);
        }
        atomicAdd(valid_count, s_count);
        atomicAdd(behind_count, s_behind);
    }
}
