#version 430
// Pass 5, light-space conservative raster (paper 5.5, 6.1).
// Builds the occluder's four shadow-volume planes (three edge planes through the light and
// the triangle plane) once per triangle, and emits its conservative light-space footprint:
// the triangle dilated by a square of `u_dilation` texels (Hasselgren et al., GPU Gems 2,
// ch. 42). Usually that is the triangle of the three offset edge lines, with the fragment
// stage discarding what falls outside the dilated bounding box; for needle-sharp corners
// (long spikes) it is the bounding box clipped by the offset lines, computed exactly, which
// keeps every coordinate bounded.
// Each fragment gets the triangle's nearest light depth as a flat z, so early-z against the
// z-cull buffer drops fragments behind every sample of their texel.
layout(triangles) in;
layout(triangle_strip, max_vertices = 7) out;
#include "common/light.glsl"
#include "common/light_space.glsl"
#include "common/occluder_planes.glsl"

in vec3 v_local[];
flat out vec4 g_edge0;
flat out vec4 g_edge1;
flat out vec4 g_edge2;
flat out vec4 g_plane;
flat out vec4 g_bounds;         // NDC (min.xy, max.xy) the fragment stage clips to
flat out uint g_triangle;       // the triangle's index (for the speed-of-light recording)

uniform float u_dilation;       // texels
uniform float u_clip_w;         // positional lights: geometry with w below this is clipped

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

float cross2(vec2 a, vec2 b) { return a.x * b.y - a.y * b.x; }

void emit_vertex(vec2 ndc, float z) {
    gl_Position = vec4(ndc, z, 1.0);
    EmitVertex();
}

void main() {
    vec3 a = v_local[0], b = v_local[1], c = v_local[2];
    vec4 lc[3] = vec4[3](light_transform(a), light_transform(b), light_transform(c));
    float depth_min = min(lc[0].z, min(lc[1].z, lc[2].z));
    if (depth_min > 1.0 + 1e-5) return;     // behind the furthest sample of the frame

    // Light-space footprint, in NDC.
    float h = u_dilation * 2.0 / float(u_light_res) * (1.0 + 1e-4) + 1e-6;
    vec2 p[3];
    bool exact_triangle = true;
    vec2 lo = vec2(1e30), hi = vec2(-1e30);
#if LIGHT_POSITIONAL
    // Clip against w >= u_clip_w first; a clipped triangle is covered by its bounding box.
    vec3 q[3] = vec3[3](lc[0].xyw, lc[1].xyw, lc[2].xyw);
    int kept = 0;
    for (int i = 0; i < 3; ++i) {
        vec3 cur = q[i], nxt = q[(i + 1) % 3];
        bool cin = cur.z >= u_clip_w, nin = nxt.z >= u_clip_w;
        if (cin) { vec2 s = cur.xy / cur.z; lo = min(lo, s); hi = max(hi, s); ++kept; }
        if (cin != nin) {
            vec3 x = mix(cur, nxt, (u_clip_w - cur.z) / (nxt.z - cur.z));
            vec2 s = x.xy / x.z; lo = min(lo, s); hi = max(hi, s);
        }
    }
    if (kept == 0) return;
    exact_triangle = kept == 3;
    for (int i = 0; i < 3; ++i) p[i] = lc[i].xy / max(lc[i].w, u_clip_w);
#else
    for (int i = 0; i < 3; ++i) { p[i] = lc[i].xy; lo = min(lo, p[i]); hi = max(hi, p[i]); }
#endif
    lo -= vec2(h);
    hi += vec2(h);
    if (any(greaterThan(lo, vec2(1.0))) || any(lessThan(hi, vec2(-1.0)))) return;
    lo = max(lo, vec2(-1.0 - h));
    hi = min(hi, vec2(1.0 + h));
    // Planes last: most triangles of a cascade fall outside its frustum and leave above.
    vec4 edge0, edge1, edge2, plane;
    if (!occluder_planes(a, b, c, edge0, edge1, edge2, plane)) return;   // edge-on to the light

    vec4 bounds = vec4(lo, hi);
    float z = 2.0 * max(depth_min - 1e-6, 0.0) - 1.0;
    if (exact_triangle) {
        // Offset-edge triangle: cheap, unless a corner is so sharp that its spike would
        // raster far outside the bounding box (then the clipped polygon below is used).
        float area2 = cross2(p[1] - p[0], p[2] - p[0]);
        if (area2 < 0.0) { vec2 t = p[1]; p[1] = p[2]; p[2] = t; area2 = -area2; }
        vec2 normal[3];
        float offset[3];
        for (int i = 0; i < 3; ++i) {
            vec2 e = p[(i + 1) % 3] - p[i];
            normal[i] = vec2(e.y, -e.x) / max(length(e), 1e-30);
            offset[i] = dot(normal[i], p[i]) + h * (abs(normal[i].x) + abs(normal[i].y));
        }
        bool sharp = !(area2 > 0.0);
        vec2 corner[3];
        for (int i = 0; i < 3; ++i) {
            vec2 a = normal[(i + 2) % 3], b = normal[i];
            // Sine of the corner angle: below 0.01 the spike would reach ~70 texels, and the
            // exact clipped polygon is cheaper than rasterising it.
            float det = cross2(a, b);
            sharp = sharp || det < 0.01;
            float ca = offset[(i + 2) % 3], cb = offset[i];
            corner[i] = vec2(ca * b.y - cb * a.y, a.x * cb - b.x * ca) / det;
        }
        if (!sharp) {
            for (int i = 0; i < 3; ++i) {
                g_edge0 = edge0; g_edge1 = edge1; g_edge2 = edge2; g_plane = plane; g_bounds = bounds;
                g_triangle = uint(gl_PrimitiveIDIn);
                emit_vertex(corner[i], z);
            }
            EndPrimitive();
            return;
        }
    }

    poly_count = 4;
    poly[0] = lo; poly[1] = vec2(hi.x, lo.y); poly[2] = hi; poly[3] = vec2(lo.x, hi.y);
    if (exact_triangle) {
        float area2 = cross2(p[1] - p[0], p[2] - p[0]);
        float perimeter = distance(p[0], p[1]) + distance(p[1], p[2]) + distance(p[2], p[0]);
        if (abs(area2) > 1e-6 * perimeter * perimeter) {
            float orient = area2 > 0.0 ? 1.0 : -1.0;
            for (int i = 0; i < 3; ++i) {
                vec2 e = p[(i + 1) % 3] - p[i];
                vec2 outward = orient * vec2(e.y, -e.x) / length(e);
                clip_polygon(outward, dot(outward, p[i]) + h * (abs(outward.x) + abs(outward.y)));
            }
        } else if (perimeter > 0.0) {
            // Collinear in light space: a strip around the longest edge.
            int k = 0;
            float best = 0.0;
            for (int i = 0; i < 3; ++i) {
                float len = distance(p[i], p[(i + 1) % 3]);
                if (len > best) { best = len; k = i; }
            }
            vec2 e = p[(k + 1) % 3] - p[k];
            vec2 side = vec2(e.y, -e.x) / length(e);
            float spread = abs(dot(side, p[(k + 2) % 3] - p[k]));
            float reach = h * (abs(side.x) + abs(side.y)) + spread;
            clip_polygon(side, dot(side, p[k]) + reach);
            clip_polygon(-side, dot(-side, p[k]) + reach);
        }
    }
    if (poly_count < 3) return;

    // Convex polygon as a zig-zag triangle strip: 0, 1, n-1, 2, n-2, ...
    int front = 1, back = poly_count - 1;
    for (int i = 0; i < poly_count; ++i) {
        int idx = i == 0 ? 0 : ((i & 1) == 1 ? front++ : back--);
        g_edge0 = edge0; g_edge1 = edge1; g_edge2 = edge2; g_plane = plane;
        g_triangle = uint(gl_PrimitiveIDIn);
        g_bounds = vec4(-4.0, -4.0, 4.0, 4.0);     // already clipped
        emit_vertex(poly[idx], z);
    }
    EndPrimitive();
}
