#version 430
// Shadow-map baseline (paper 2): depth from the light over the same fitted frustum.
#include "common/light_space.glsl"
in vec3 in_position;
out float v_depth;

void main() {
    vec4 lc = light_transform(in_position);
    v_depth = lc.z;                              // linear light depth, interpolated per fragment
    gl_Position = vec4(lc.xy, 0.0, lc.w);
}
