#version 430
// Pass 3, build the IZB (paper 5.3, 6.2): every visible pixel goes into its light texel's list.
// Nodes are preallocated, one per pixel: the node address is the pixel index, so a node holds
// only `next` and insertion is one atomicExchange on the texel's head.
layout(local_size_x = 16, local_size_y = 16) in;
#include "common/encode.glsl"
#include "common/light.glsl"
#include "common/sample.glsl"
#include "common/light_space.glsl"
#ifndef NL_CULLING
#error "NL_CULLING must be defined (0/1)"
#endif
#ifndef COUNTERS
#error "COUNTERS must be defined (0/1)"
#endif
#ifndef INSERT_NODES
#error "INSERT_NODES must be defined (0: only write samples, 1: also build the lists)"
#endif

layout(binding = 0) uniform sampler2D u_gposition;
layout(binding = 1) uniform sampler2D u_gnormal;
layout(rgba32f, binding = 0) writeonly uniform image2D u_samples;
layout(r32ui, binding = 1) uniform uimage2D u_heads;
layout(r32ui, binding = 2) uniform uimage2D u_zmax;
layout(r32ui, binding = 3) uniform uimage2D u_list_length;
layout(std430, binding = 0) writeonly buffer NextNodes { uint next_node[]; };
layout(std430, binding = 1) writeonly buffer OccludedMasks { uint occluded[]; };
layout(std430, binding = 2) buffer Counters { uint counters[]; };
uniform ivec2 u_screen;
uniform ivec2 u_group_offset;

shared uint s_pixels;
shared uint s_valid;
shared uint s_nodes;
shared uint s_max_length;

void main() {
    if (gl_LocalInvocationIndex == 0u) {
        s_pixels = 0u; s_valid = 0u; s_nodes = 0u; s_max_length = 0u;
    }
    barrier();
    ivec2 pix = ivec2(gl_WorkGroupID.xy + uvec2(u_group_offset)) * 16 + ivec2(gl_LocalInvocationID.xy);
    if (all(lessThan(pix, u_screen))) {
        uint node = uint(pix.y * u_screen.x + pix.x);
        occluded[node] = 0u;
        next_node[node] = IZB_NULL;
        vec4 gp = texelFetch(u_gposition, pix, 0);
        if (gp.w == 0.0) {
            imageStore(u_samples, pix, vec4(0.0, 0.0, 0.0, SAMPLE_BACKGROUND));
        } else {
            vec3 n = texelFetch(u_gnormal, pix, 0).xyz;
            bool valid = faces_light(gp.xyz, n);
            vec3 o = ray_origin(gp.xyz, n);
            imageStore(u_samples, pix, vec4(o, valid ? SAMPLE_VALID : SAMPLE_AWAY));
#if COUNTERS
            atomicAdd(s_pixels, 1u);
            if (valid) atomicAdd(s_valid, 1u);
#endif
            vec4 lc = light_transform(o);
            if (INSERT_NODES == 1 && (valid || NL_CULLING == 0) && lc.w > 0.0) {
                ivec2 texel = light_texel(lc);
                next_node[node] = imageAtomicExchange(u_heads, texel, node_handle(node));
                imageAtomicMax(u_zmax, texel, floatBitsToUint(max(lc.z, 0.0)));
#if COUNTERS
                uint length_now = imageAtomicAdd(u_list_length, texel, 1u) + 1u;
                atomicMax(s_max_length, length_now);
                atomicAdd(s_nodes, 1u);
#endif
            }
        }
    }
#if COUNTERS
    barrier();
    if (gl_LocalInvocationIndex == 0u) {
        if (s_pixels > 0u) atomicAdd(counters[CTR_PIXELS], s_pixels);
        if (s_valid > 0u) atomicAdd(counters[CTR_VALID_PIXELS], s_valid);
        if (s_nodes > 0u) atomicAdd(counters[CTR_IZB_NODES], s_nodes);
        if (s_max_length > 0u) atomicMax(counters[CTR_MAX_LIST_LENGTH], s_max_length);
    }
#endif
}
