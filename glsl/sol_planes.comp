#version 430
// Speed of light (paper Table 2), step 1: every triangle's four shadow-volume planes, once,
// so the test pass reads them like the light raster gets them from its geometry stage.
layout(local_size_x = 64) in;
#include "common/buffers.glsl"
#include "common/light.glsl"
#include "common/occluder_planes.glsl"

layout(std430, binding = 0) readonly buffer Indices { uint indices[]; };
layout(std430, binding = 1) readonly buffer Positions { float positions[]; };
OCCLUDER_PLANES_BUFFER(writeonly);
uniform uint u_triangles;
uniform ivec2 u_group_offset;
uniform int u_groups_x;

vec3 vertex(uint i) { return vec3(positions[3u * i], positions[3u * i + 1u], positions[3u * i + 2u]); }

void main() {
    uint group = (gl_WorkGroupID.y + uint(u_group_offset.y)) * uint(u_groups_x) + gl_WorkGroupID.x + uint(u_group_offset.x);
    uint t = group * 64u + gl_LocalInvocationIndex;
    if (t >= u_triangles) return;
    vec4 e0 = vec4(0.0), e1 = vec4(0.0), e2 = vec4(0.0), plane = vec4(0.0);
    occluder_planes(vertex(indices[3u * t]), vertex(indices[3u * t + 1u]), vertex(indices[3u * t + 2u]),
                    e0, e1, e2, plane);
    stored_planes[4u * t] = e0;
    stored_planes[4u * t + 1u] = e1;
    stored_planes[4u * t + 2u] = e2;
    stored_planes[4u * t + 3u] = plane;
}
