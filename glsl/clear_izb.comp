#version 430
// Pass 3 set-up: empty every list head, the furthest-node depth and the list lengths.
layout(local_size_x = 16, local_size_y = 16) in;
#include "common/encode.glsl"
layout(r32ui, binding = 1) writeonly uniform uimage2D u_heads;
layout(r32ui, binding = 2) writeonly uniform uimage2D u_zmax;
layout(r32ui, binding = 3) writeonly uniform uimage2D u_list_length;
uniform int u_light_res;
uniform ivec2 u_group_offset;

void main() {
    ivec2 texel = ivec2(gl_WorkGroupID.xy + uvec2(u_group_offset)) * 16 + ivec2(gl_LocalInvocationID.xy);
    if (any(greaterThanEqual(texel, ivec2(u_light_res)))) return;
    imageStore(u_heads, texel, uvec4(IZB_NULL));
    imageStore(u_zmax, texel, uvec4(0u));
    imageStore(u_list_length, texel, uvec4(0u));
}
