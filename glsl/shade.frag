#version 430
// Pass 6, final render (paper 5.6): Lambert shading x visibility, plus the final masks.
#include "common/encode.glsl"
#include "common/buffers.glsl"
#include "common/gbuffer.glsl"
#include "common/light.glsl"
#include "common/visibility_mask.glsl"
#ifndef SHADOW_SOURCE_PCF
#error "SHADOW_SOURCE_PCF must be defined (0: IZB masks, 1: shadow-map PCF fractions)"
#endif
#ifndef SHADE_COLOR
#error "SHADE_COLOR must be defined (0: the masks only, when Settings.outputs leaves out color)"
#endif
#ifndef SHADE_NORMAL
#error "SHADE_NORMAL must be defined (1: also the normal image, when Settings.outputs reads it)"
#endif
#ifndef SHADE_SHADOW_FREE
#error "SHADE_SHADOW_FREE must be defined (1: also RenderResult.shadow_free, every sample lit)"
#endif
#ifndef SHADING
#error "SHADING must be defined (1: the G-buffer has shading attributes: UVs, vertex normals)"
#endif
#ifndef SURFACE_DATA
#error "SURFACE_DATA must be defined (1: the scene's materials and textures are bound)"
#endif
#define ALPHA_TEST SURFACE_DATA
#include "common/alpha_test.glsl"
#include "common/gbuffer_shading.glsl"
#if SHADING
layout(binding = UNIT_GSHADING) uniform sampler2D u_gshading;
#endif

SAMPLES_BUFFER(readonly);
OCCLUDED_BUFFER(readonly);
PCF_LIT_BUFFER(readonly);
uniform vec3 u_light_color;    // colour x intensity
#if LIGHT_POSITIONAL
uniform float u_inverse_square; // 1: glTF's inverse-square falloff, 0: none
uniform float u_light_range;    // 0: no range
#endif
#if LIGHT_SPOT
uniform float u_spot_inner_cos; // cos(inner_angle / 2): full intensity inside
#endif

// How the light dims at p, for shading only (izbshadow/lights.py: glTF's windowed
// inverse-square falloff and smooth cone edge); visibility keeps the hard outer cone.
float light_attenuation(vec3 p) {
    float attenuation = 1.0;
#if LIGHT_POSITIONAL
    float d = distance(u_light_pos, p);
    if (u_inverse_square > 0.5) attenuation /= max(d * d, 1e-12);
    if (u_light_range > 0.0) attenuation *= clamp(1.0 - pow(d / u_light_range, 4.0), 0.0, 1.0);
#endif
#if LIGHT_SPOT
    float c = dot(normalize(p - u_light_pos), u_light_dir);
    float t = clamp((c - u_spot_cos) / max(u_spot_inner_cos - u_spot_cos, 1e-3), 0.0, 1.0);
    attenuation *= u_spot_inner_cos > u_spot_cos ? t * t : 1.0;
#endif
    return attenuation;
}
uniform float u_ambient;
uniform float u_ambient_term;   // 1, or 0 for the lights after a frame's first (they add light)
uniform vec3 u_background;

// With no image to write, the masks alone, into a framebuffer of the mask target only (passes/
// shade.py): an unused colour target would still be written at every pixel.
#define MASKS_ONLY (!SHADE_COLOR && !SHADE_NORMAL && !SHADE_SHADOW_FREE)
// (visibility mask, flags: 1 surface, 2 valid, and (face + 1) << 2: RenderResult.object_id)
#if MASKS_ONLY
layout(location = 0) out uvec2 out_mask;
vec4 out_color;     // no target: what the colour code below writes here is dropped
#else
layout(location = 0) out vec4 out_color;    // linear RGB
layout(location = 1) out uvec2 out_mask;
#endif
#if SHADE_NORMAL
layout(location = 2) out vec4 out_normal;   // RenderResult.normal (common/gbuffer.glsl)
#endif
#if SHADE_SHADOW_FREE && SHADE_NORMAL
layout(location = 3) out vec4 out_shadow_free;      // the colour, every sample lit
#elif SHADE_SHADOW_FREE
layout(location = 2) out vec4 out_shadow_free;
#endif

void main() {
    ivec2 pix = ivec2(gl_FragCoord.xy);
    uint node = uint(pix.y * u_screen.x + pix.x);
    vec4 gp = texelFetch(u_gposition, pix, 0);
#if SHADE_NORMAL
    out_normal = normal_output(gp);
#endif
    if (gp.w == 0.0) {
        out_color = vec4(u_background, 1.0);
#if SHADE_SHADOW_FREE
        out_shadow_free = out_color;
#endif
        out_mask = uvec2(FULL_MASK, 0u);
        return;
    }
    bool valid = samples[node].w == SAMPLE_VALID;
    uint visibility = valid ? (~occluded[node] & FULL_MASK) : FULL_MASK;
    uint face_bits = (floatBitsToUint(gp.w) - FACE_BITS_BIAS + 1u) << 2;
    out_mask = uvec2(visibility, face_bits | (valid ? 3u : 1u));
#if !SHADE_COLOR
    out_color = vec4(0.0);
    return;
#endif
#if SHADOW_SOURCE_PCF
    float lit = valid ? pcf_lit[node] : 1.0;
#else
    float lit = float(bitCount(visibility)) / float(SPP);
#endif
    vec3 n = surface_normal(gp);
    vec3 albedo = surface_albedo(gp);
#if SHADING
    // Shading only: the interpolated vertex normal (turned to the geometric normal's side) and
    // the base colour texture, sRGB-decoded. Visibility stays geometric.
    vec4 shading = texelFetch(u_gshading, pix, 0);
    vec3 smooth_normal = decode_octahedral(shading.zw);
    if (dot(smooth_normal, smooth_normal) > 0.0) n = dot(smooth_normal, n) < 0.0 ? -smooth_normal : smooth_normal;
#if SURFACE_DATA
    uint material = surface_triangle(floatBitsToUint(gp.w) - FACE_BITS_BIAS).material;
    if ((material_flags(material) & MATERIAL_TEXTURED) != 0u) {
        vec3 c = material_texel(material, shading.xy).rgb;
        albedo *= mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), greaterThan(c, vec3(0.04045)));
    }
#endif
#endif
    float n_dot_l = max(dot(n, to_light(gp.xyz)), 0.0) * spot_factor(gp.xyz) * light_attenuation(gp.xyz);
    vec3 direct = u_light_color * (n_dot_l * lit * (1.0 - u_ambient));
    out_color = vec4(albedo * (vec3(u_ambient * u_ambient_term) + direct), 1.0);
#if SHADE_SHADOW_FREE
    // The same terms with lit = 1 (valid pixels; others are lit already), for shadow removal
    // training pairs: equal to out_color wherever every sample is lit.
    float all_lit = valid ? 1.0 : lit;
    vec3 unshadowed = u_light_color * (n_dot_l * all_lit * (1.0 - u_ambient));
    out_shadow_free = vec4(albedo * (vec3(u_ambient * u_ambient_term) + unshadowed), 1.0);
#endif
}
