#version 430
// Shadow-map baseline (paper 2): per pixel, compare the shadow-ray origin's light depth with
// the map, with constant and slope-scaled bias and PCF over PCF_TAPS x PCF_TAPS texels.
layout(local_size_x = 16, local_size_y = 16) in;
#include "common/encode.glsl"
#include "common/buffers.glsl"
#include "common/dispatch.glsl"
#include "common/gbuffer.glsl"
#include "common/light.glsl"
#include "common/light_space.glsl"
#ifndef PCF_TAPS
#error "PCF_TAPS must be defined (1, 3 or 5)"
#endif

layout(binding = UNIT_SHADOW_DEPTH) uniform sampler2D u_shadow_depth;
SAMPLES_BUFFER(readonly);
OCCLUDED_BUFFER(writeonly);
PCF_LIT_BUFFER(writeonly);
uniform int u_map_res;
uniform vec2 u_bias;            // (constant, slope) in texels
uniform float u_texel_depth;    // one texel's width in linear-depth units (at unit distance for positional lights)

void main() {
    ivec2 pix = ivec2(grid_group_id()) * 16 + ivec2(gl_LocalInvocationID.xy);
    if (any(greaterThanEqual(pix, u_screen))) return;
    uint node = uint(pix.y * u_screen.x + pix.x);
    vec4 s = samples[node];
    if (s.w != SAMPLE_VALID) {
        occluded[node] = 0u;
        pcf_lit[node] = 1.0;
        return;
    }
    vec4 lc = light_transform(s.xyz);
    vec3 n = surface_normal(texelFetch(u_gposition, pix, 0));
    float cos_theta = clamp(dot(n, to_light(s.xyz)), 1e-3, 1.0);
    float tan_theta = min(sqrt(1.0 - cos_theta * cos_theta) / cos_theta, 10.0);
#if LIGHT_POSITIONAL
    float texel_depth = u_texel_depth * lc.w;
#else
    float texel_depth = u_texel_depth;
#endif
    float depth = lc.z - (u_bias.x + u_bias.y * tan_theta) * texel_depth;
    vec2 uv = lc.xy / lc.w * 0.5 + 0.5;
    ivec2 center = ivec2(floor(uv * float(u_map_res)));
    int radius = PCF_TAPS / 2;
    float lit = 0.0;
    for (int dy = -radius; dy <= radius; ++dy) {
        for (int dx = -radius; dx <= radius; ++dx) {
            ivec2 t = clamp(center + ivec2(dx, dy), ivec2(0), ivec2(u_map_res - 1));
            lit += depth <= texelFetch(u_shadow_depth, t, 0).r ? 1.0 : 0.0;
        }
    }
    lit /= float(PCF_TAPS * PCF_TAPS);
    pcf_lit[node] = lit;
    occluded[node] = lit >= 0.5 ? 0u : 1u;
}
