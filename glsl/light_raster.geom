#version 430
// Pass 5, light-space conservative raster (paper 5.5, 6.1).
// Emits the occluder's conservative footprint (common/light_footprint.glsl) with its four
// shadow-volume planes. Usually that is the triangle of the three offset edge lines, with the
// fragment stage discarding what falls outside the dilated bounding box; for needle-sharp
// corners (long spikes), collinear or clipped triangles it is the bounding box cut by the
// footprint's lines, computed exactly, which keeps every coordinate bounded.
// Each fragment gets the triangle's nearest light depth as a flat z (or with SLOPED_ZCULL its
// own depth less its slope over half a texel), so early-z against the z-cull buffer drops
// fragments behind every sample of their texel.
layout(triangles) in;
layout(triangle_strip, max_vertices = 7) out;
#ifndef CULLED
#error "CULLED must be defined (1: drawn from glsl/triangle_cull.comp's list of kept triangles)"
#endif
#include "common/light_space.glsl"
#include "common/light_footprint.glsl"

in vec3 v_local[];
flat out vec4 g_edge0;
flat out vec4 g_edge1;
flat out vec4 g_edge2;
flat out vec4 g_plane;
flat out vec4 g_bounds;         // NDC (min.xy, max.xy) the fragment stage clips to
flat out uint g_triangle;       // the triangle's index (for the speed-of-light recording)

// Texels the rasteriser itself dilates by (GL_NV_conservative_raster: 0.5; else 0), which
// the fragment stage's box test must allow for.
uniform float u_hardware_dilation;
#if CULLED
// The scene index of each kept triangle: gl_PrimitiveIDIn then counts the kept ones only.
layout(std430, binding = BINDING_CULL_TRIANGLES) readonly buffer KeptTriangles { uint kept_triangles[]; };
#endif

const int MAX_POLY = 7;
vec2 poly[MAX_POLY];
int poly_count;

// Clips the convex polygon `poly` to dot(n, x) <= c.
void clip_polygon(vec2 n, float c) {
    vec2 result[MAX_POLY];
    int count = 0;
    for (int i = 0; i < poly_count; ++i) {
        vec2 cur = poly[i];
        vec2 nxt = poly[(i + 1) % poly_count];
        float dc = dot(n, cur) - c;
        float dn = dot(n, nxt) - c;
        if (dc <= 0.0 && count < MAX_POLY) result[count++] = cur;
        if ((dc <= 0.0) != (dn <= 0.0) && count < MAX_POLY) {
            result[count++] = mix(cur, nxt, dc / (dc - dn));
        }
    }
    poly_count = count;
    for (int i = 0; i < count; ++i) poly[i] = result[i];
}

uint triangle_id;   // this triangle's index in the scene

void emit_vertex(Footprint fp, vec2 ndc, vec4 bounds) {
    g_edge0 = fp.edge0; g_edge1 = fp.edge1; g_edge2 = fp.edge2; g_plane = fp.plane;
    g_bounds = bounds;
    g_triangle = triangle_id;
    // Affine in NDC, so interpolated exactly; depth clamping keeps what leaves [0, 1].
    gl_Position = vec4(ndc, 2.0 * footprint_depth(fp, ndc) - 1.0, 1.0);
    EmitVertex();
}

void main() {
#if CULLED
    triangle_id = kept_triangles[gl_PrimitiveIDIn];
#else
    triangle_id = uint(gl_PrimitiveIDIn);
#endif
    Footprint fp;
    if (!light_footprint(v_local[0], v_local[1], v_local[2], fp)) return;
    if (fp.line_count == 3) {
        // Offset-edge triangle: cheap, unless a corner is so sharp that its spike would
        // raster far outside the bounding box (then the clipped polygon below is used).
        vec2 corner[3];
        bool sharp = false;
        for (int i = 0; i < 3; ++i) {
            vec3 a = fp.lines[(i + 2) % 3], b = fp.lines[i];
            // Sine of the corner angle: below 0.01 the spike would reach tens of texels past
            // the dilated box, and the exact clipped polygon is cheaper than rasterising it.
            float det = cross2(a.xy, b.xy);
            sharp = sharp || det < 0.01;
            corner[i] = vec2(a.z * b.y - b.z * a.y, a.x * b.z - b.x * a.z) / det;
        }
        if (!sharp) {
            float grow = u_hardware_dilation * 2.0 / float(u_light_res);
            vec4 bounds = fp.bounds + vec4(-grow, -grow, grow, grow);
            for (int i = 0; i < 3; ++i) emit_vertex(fp, corner[i], bounds);
            EndPrimitive();
            return;
        }
    }

    vec2 lo = fp.bounds.xy, hi = fp.bounds.zw;
    poly_count = 4;
    poly[0] = lo; poly[1] = vec2(hi.x, lo.y); poly[2] = hi; poly[3] = vec2(lo.x, hi.y);
    for (int i = 0; i < fp.line_count; ++i) clip_polygon(fp.lines[i].xy, fp.lines[i].z);
    if (poly_count < 3) return;

    // Convex polygon as a zig-zag triangle strip: 0, 1, n-1, 2, n-2, ...
    int front = 1, back = poly_count - 1;
    for (int i = 0; i < poly_count; ++i) {
        int idx = i == 0 ? 0 : ((i & 1) == 1 ? front++ : back--);
        emit_vertex(fp, poly[idx], vec4(-4.0, -4.0, 4.0, 4.0));     // already clipped
    }
    EndPrimitive();
}
