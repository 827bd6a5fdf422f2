#version 430
// Pass 4, light-space culling prepass (paper 5.4): depth = the texel's furthest node,
// 0 where the list is empty, so early-z drops light-space fragments that cannot shadow anything.
// The stored depth is nudged up so the depth buffer's fixed-point rounding never culls a
// fragment that is in front of the furthest node.
#include "common/buffers.glsl"
#include "common/light_space.glsl"
FURTHEST_DEPTH_BUFFER(readonly);

void main() {
    ivec2 t = ivec2(gl_FragCoord.xy);
    uint furthest = furthest_depth[grid_texel(u_grid_offset, t)];
    gl_FragDepth = furthest == 0u ? 0.0 : min(uintBitsToFloat(furthest) + 1e-6, 1.0);
}
