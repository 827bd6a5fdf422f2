#version 430
// Speed of light (paper Table 2), step 1: every triangle's four shadow-volume planes, once,
// so the test pass reads them like the light raster gets them from its geometry stage.
layout(local_size_x = 64) in;
#include "common/buffers.glsl"
#include "common/occluder_planes.glsl"
#include "common/scene_triangles.glsl"
#include "common/dispatch.glsl"
OCCLUDER_PLANES_BUFFER(writeonly);

void main() {
    uint t = linear_group_index() * 64u + gl_LocalInvocationIndex;
    if (t >= u_triangles) return;
    vec4 e0 = vec4(0.0), e1 = vec4(0.0), e2 = vec4(0.0), plane = vec4(0.0);
    vec3 a, b, c;
    triangle_corners(t, a, b, c);
    occluder_planes(a, b, c, e0, e1, e2, plane);
    stored_planes[4u * t] = e0;
    stored_planes[4u * t + 1u] = e1;
    stored_planes[4u * t + 2u] = e2;
    stored_planes[4u * t + 3u] = plane;
}
