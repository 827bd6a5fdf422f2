#version 430
// Pass 2, scene bounds -> light frustum (paper 5.2): a reduction over the visible samples.
// BOUNDS_MODE 0: scene-local AABB of the valid ray origins (to aim a point light).
// BOUNDS_MODE 1: extents in light view space: (x, y, depth) for directional lights,
//                (x/depth, y/depth, depth) for positional ones; counts samples behind the light.
layout(local_size_x = 16, local_size_y = 16) in;
#include "common/encode.glsl"
#include "common/light.glsl"
#include "common/sample.glsl"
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
    ivec2 pix = ivec2(gl_WorkGroupID.xy + uvec2(u_group_offset)) * 16 + ivec2(gl_LocalInvocationID.xy);
    if (all(lessThan(pix, u_screen))) {
        vec4 gp = texelFetch(u_gposition, pix, 0);
        vec3 n = texelFetch(u_gnormal, pix, 0).xyz;
        if (gp.w != 0.0 && faces_light(gp.xyz, n)) {
            vec3 o = ray_origin(gp.xyz, n);
            vec3 value = o;
#if BOUNDS_MODE == 1
            vec3 lv = (u_light_view * vec4(o, 1.0)).xyz;
            float depth = -lv.z;
#if LIGHT_POSITIONAL
            if (depth > 0.0) {
                value = vec3(lv.xy / depth, depth);
            } else {
                atomicAdd(s_behind, 1u);
                value = vec3(0.0, 0.0, depth);
            }
#else
            value = vec3(lv.xy, depth);
#endif
#endif
            for (int i = 0; i < 3; ++i) {
                uint key = float_to_ordered(value[i]);
                atomicMin(s_min[i], key);
                atomicMax(s_max[i], key);
            }
            atomicAdd(s_count, 1u);
        }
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
