#version 430
// The conservative z-prepass (Settings.conservative_prepass; Tokuyoshi and Mizokuchi 2018),
// drawn per frustum through light_raster.vert/.geom at a half-texel dilation, so every texel
// an occluder touches gets a fragment. Per texel it keeps, as non-negative float bits by
// atomicMin, two linear light depths:
//   x: the nearest any occluder touching the texel comes, over the texel (a lower bound);
//   y: over the opaque occluders covering the whole texel, the least of their furthest depth
//      there (an upper bound on the nearest such occluder anywhere in the texel).
// The build then lists no sample in front of x (nothing can shadow it) and none behind y (that
// occluder shadows it): glsl/build_izb*.comp. Each bound holds over a square MARGIN texels
// wider than the texel, so the proofs never rest on a rounding of a sample's own test.
#include "common/light_space.glsl"
#include "common/light.glsl"
#include "common/alpha_test.glsl"

flat in vec4 g_edge0;
flat in vec4 g_edge1;
flat in vec4 g_edge2;
flat in vec4 g_plane;
flat in vec4 g_bounds;
flat in uint g_triangle;

uniform mat4 u_light_matrix_inverse;   // directional lights (orthographic: invertible)
layout(std430, binding = BINDING_PREPASS) buffer PrepassDepths { uvec2 prepass_depths[]; };

const float MARGIN = 0.01;      // texels

// The ray of the light's view through NDC point `ndc`: an origin and a direction away from the
// light. A positional light's ray is where the planes x = ndc.x w and y = ndc.y w of its
// matrix's rows meet, from the light itself (its matrix may be singular: the linear depth row
// can be a multiple of the w row); a directional light's starts at depth 0.
void corner_ray(vec2 ndc, out vec3 origin, out vec3 direction) {
#if LIGHT_POSITIONAL
    mat4 m = transpose(u_light_matrix);     // rows as columns: m[i] is row i
    direction = cross(m[0].xyz - ndc.x * m[3].xyz, m[1].xyz - ndc.y * m[3].xyz);
    if (dot(direction, m[3].xyz) < 0.0) direction = -direction;     // towards growing w
    origin = u_light_pos;
#else
    vec4 h = u_light_matrix_inverse * vec4(ndc, 0.0, 1.0);
    origin = h.xyz / h.w;
    direction = u_light_dir;
#endif
}

void main() {
    vec2 ndc = gl_FragCoord.xy * (2.0 / float(u_light_res)) - 1.0;
    if (any(lessThan(ndc, g_bounds.xy)) || any(greaterThan(ndc, g_bounds.zw))) discard;
    ivec2 t = ivec2(gl_FragCoord.xy);
    uint texel = grid_texel(u_grid_offset, t);
    float half_side = (0.5 + MARGIN) * 2.0 / float(u_light_res);
    // The occluder's nearest vertex depth: what a fragment carries (flat; SLOPED_ZCULL off).
    float nearest = gl_FragCoord.z;
    float lowest = 3.0e38, highest = -3.0e38;
    bool planar = true, covered = true;
    float facing = 0.0;
    for (int k = 0; k < 4; ++k) {
        vec2 corner = ndc + half_side * vec2((k & 1) == 0 ? -1.0 : 1.0, (k & 2) == 0 ? -1.0 : 1.0);
        vec3 origin, direction;
        corner_ray(corner, origin, direction);
        float closing = dot(g_plane.xyz, direction);
        // Every corner's ray must meet the plane from the same side, well away from parallel:
        // the plane's depth over the square is then bounded by its corners'.
        planar = planar && abs(closing) > 1e-6 * length(g_plane.xyz) * length(direction)
            && (k == 0 || sign(closing) == facing);
        facing = sign(closing);
        if (!planar) break;
        float along = -(dot(g_plane.xyz, origin) + g_plane.w) / closing;
#if LIGHT_POSITIONAL
        planar = along > 0.0;   // in front of the light
        if (!planar) break;
#endif
        vec3 hit = origin + along * direction;
        float depth = light_transform(hit).z;
        lowest = min(lowest, depth);
        highest = max(highest, depth);
        vec4 x = vec4(hit, 1.0);
        covered = covered && dot(g_edge0, x) > 0.0 && dot(g_edge1, x) > 0.0 && dot(g_edge2, x) > 0.0;
    }
    if (planar) nearest = max(nearest, lowest);
    atomicMin(prepass_depths[texel].x, floatBitsToUint(max(nearest, 0.0)));
#if ALPHA_TEST
    covered = covered && !triangle_alpha_tested(g_triangle);    // a cut-out may let light by
#endif
    if (planar && covered) atomicMin(prepass_depths[texel].y, floatBitsToUint(max(highest, 0.0)));
}
