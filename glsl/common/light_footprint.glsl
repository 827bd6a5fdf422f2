// An occluder triangle's conservative light-space footprint (paper 5.5, 6.1), shared by the
// light raster's geometry stage and the compute walk (glsl/light_walk.comp): the triangle
// dilated by a square of `u_dilation` texels (Hasselgren et al., GPU Gems 2, ch. 42), as a
// bounding box cut by up to three offset edge lines. A texel is visited when its centre lies in
// the footprint. PLANE_CULLING is Settings.plane_culling, SLOPED_ZCULL whether
// Settings.sloped_zcull applies.
#include "common/light.glsl"
#include "common/light_space.glsl"
#include "common/occluder_planes.glsl"

#ifndef PLANE_CULLING
#error "PLANE_CULLING must be defined (1: skip occluders with every sample on their light side)"
#endif
#ifndef SLOPED_ZCULL
#error "SLOPED_ZCULL must be defined (1: the z-cull depth follows the occluder's slope)"
#endif

uniform float u_dilation;       // texels
uniform float u_clip_w;         // positional lights: geometry with w below this is clipped
uniform vec3 u_sample_box_lo;   // scene-local box of the points this frustum tests
uniform vec3 u_sample_box_hi;
uniform vec3 u_sample_extent;   // per axis, the largest |coordinate| a test evaluates there

struct Footprint {
    vec4 edge0, edge1, edge2, plane;    // the occluder's planes (common/occluder_planes.glsl)
    vec4 bounds;        // NDC (min.xy, max.xy) of the dilated footprint
    vec3 lines[3];      // (n.xy, c): inside where dot(n, x) <= c; n is a unit vector
    int line_count;     // 3: offset edges (counter-clockwise); 2: a strip (collinear); 0: the box
    float depth_min;    // the triangle's nearest linear light depth
    // What the z-cull compares with a texel's furthest node: dot(depth_plane, (x, y, 1)) at the
    // texel centre's NDC (x, y) (footprint_depth). (0, 0, depth_min), or with SLOPED_ZCULL the
    // occluder's own sloped depth less its change over half a texel.
    vec3 depth_plane;
};

// The footprint's cheap first part: the corners in light NDC (`p`; clamped to the light plane
// for a clipped positional triangle), the nearest linear depth, and the NDC box grown by `h`.
// False when the triangle lies beyond the frustum's furthest sample or off its grid; the
// per-frustum triangle cull (glsl/triangle_cull.comp) needs no more than this.
bool footprint_box(vec3 a, vec3 b, vec3 c, float h, out vec2 p[3], out vec2 lo, out vec2 hi,
                   out float depth_min, out bool exact_triangle) {
    vec4 lc[3] = vec4[3](light_transform(a), light_transform(b), light_transform(c));
    depth_min = min(lc[0].z, min(lc[1].z, lc[2].z));
    exact_triangle = true;
    lo = vec2(1e30);
    hi = vec2(-1e30);
    if (depth_min > 1.0 + 1e-5) return false;     // behind the furthest sample of the frame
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
    for (int i = 0; i < 3; ++i) p[i] = lc[i].xy / max(lc[i].w, u_clip_w);
    if (kept == 0) return false;
    exact_triangle = kept == 3;
#else
    for (int i = 0; i < 3; ++i) { p[i] = lc[i].xy; lo = min(lo, p[i]); hi = max(hi, p[i]); }
#endif
    lo -= vec2(h);
    hi += vec2(h);
    return !(any(greaterThan(lo, vec2(1.0))) || any(lessThan(hi, vec2(-1.0))));
}

// The dilation margin of footprint_box, NDC units.
float footprint_margin() { return u_dilation * 2.0 / float(u_light_res) * (1.0 + 1e-4) + 1e-6; }

// True when every point of the frustum's sample box lies on the light's side of `plane` (the
// occluder's plane, light side positive, common/occluder_planes.glsl), by more than rounding:
// a shadow ray from there moves away from the plane (a positional light: the segment to it
// stays on one side), so this occluder shadows none of the frustum's samples. The slack covers
// the rounding of this sum and of the visibility test's own (each under 6 eps of the sum of
// the terms' sizes, bounded per axis by u_sample_extent).
bool samples_in_front(vec4 plane) {
    vec3 nearest = mix(u_sample_box_hi, u_sample_box_lo, step(0.0, plane.xyz));
    float slack = 1e-6 * (dot(abs(plane.xyz), u_sample_extent) + abs(plane.w));
    return dot(plane.xyz, nearest) + plane.w > slack;
}

#if SLOPED_ZCULL
// The occluder's own linear light depth over NDC, less its change over half a texel either
// way: at a texel centre, no more than the triangle's depth anywhere in that texel, where the
// texel's one sample lies (1 spp: a node in the texel its origin falls in; a directional
// light's depth is affine in NDC). False when the triangle is too thin in the light's view for
// its slope to be well conditioned; the nearest depth then stays.
bool sloped_depth(vec3 a, vec3 b, vec3 c, out vec3 plane) {
    vec3 p0 = light_transform(a).xyz, p1 = light_transform(b).xyz, p2 = light_transform(c).xyz;
    vec2 d1 = p1.xy - p0.xy, d2 = p2.xy - p0.xy;
    float det = cross2(d1, d2);
    float perimeter = length(d1) + length(d2) + distance(p1.xy, p2.xy);
    if (!(abs(det) > 1e-4 * perimeter * perimeter)) return false;
    float e1 = p1.z - p0.z, e2 = p2.z - p0.z;
    vec2 slope = vec2(e1 * d2.y - e2 * d1.y, d1.x * e2 - d2.x * e1) / det;
    float half_texel = (1.0 + 1e-3) / float(u_light_res);
    // The solve's rounding inside the triangle: a few eps times its condition (perimeter^2 /
    // area, at most 1e4 here) times its depth range.
    float depth_range = max(abs(e1), max(abs(e2), abs(e1 - e2)));
    float rounding = 1e-6 * perimeter * perimeter / abs(det) * depth_range;
    plane = vec3(slope, p0.z - dot(slope, p0.xy) - (abs(slope.x) + abs(slope.y)) * half_texel - rounding);
    return true;
}
#endif

// The z-cull's depth for the footprint at NDC `x`, lowered by the rounding of this sum (and
// of the raster's interpolation of it): may the occluder lie in front of a node there deeper
// than this?
float footprint_depth(Footprint fp, vec2 x) {
    float depth = dot(fp.depth_plane, vec3(x, 1.0));
    return depth - 1e-6 * (1.0 + dot(abs(fp.depth_plane), vec3(abs(x), 1.0)));
}

// False when the triangle can shadow nothing in this frustum: beyond its furthest sample,
// outside its grid, edge-on to the light, or (PLANE_CULLING) with every sample in front of it.
bool light_footprint(vec3 a, vec3 b, vec3 c, out Footprint fp) {
    float h = footprint_margin();
    vec2 p[3], lo, hi;
    bool exact_triangle;
    if (!footprint_box(a, b, c, h, p, lo, hi, fp.depth_min, exact_triangle)) return false;
    fp.bounds = vec4(max(lo, vec2(-1.0 - h)), min(hi, vec2(1.0 + h)));
    // Planes last: most triangles of a cascade fall outside its frustum and leave above.
    if (!occluder_planes(a, b, c, fp.edge0, fp.edge1, fp.edge2, fp.plane)) return false;
#if PLANE_CULLING
    if (samples_in_front(fp.plane)) return false;
#endif
    fp.depth_plane = vec3(0.0, 0.0, max(fp.depth_min, 0.0));
#if SLOPED_ZCULL
    vec3 sloped;
    if (sloped_depth(a, b, c, sloped)) fp.depth_plane = sloped;
#endif

    fp.line_count = 0;
    if (!exact_triangle) return true;
    float area2 = cross2(p[1] - p[0], p[2] - p[0]);
    float perimeter = distance(p[0], p[1]) + distance(p[1], p[2]) + distance(p[2], p[0]);
    if (abs(area2) > 1e-6 * perimeter * perimeter) {
        if (area2 < 0.0) { vec2 t = p[1]; p[1] = p[2]; p[2] = t; }
        for (int i = 0; i < 3; ++i) {
            vec2 e = p[(i + 1) % 3] - p[i];
            vec2 n = vec2(e.y, -e.x) / length(e);
            fp.lines[i] = vec3(n, dot(n, p[i]) + h * (abs(n.x) + abs(n.y)));
        }
        fp.line_count = 3;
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
        fp.lines[0] = vec3(side, dot(side, p[k]) + reach);
        fp.lines[1] = vec3(-side, -dot(side, p[k]) + reach);
        fp.line_count = 2;
    }
    return true;
}

// Whether an NDC point (a texel centre) lies in the footprint grown by `slack` (NDC units).
bool in_footprint(Footprint fp, vec2 x, float slack) {
    if (any(lessThan(x, fp.bounds.xy - slack)) || any(greaterThan(x, fp.bounds.zw + slack))) return false;
    bool inside = true;
    // A fixed count the compiler unrolls: a software driver's loop budget is not spent here.
    for (int i = 0; i < 3; ++i) {
        vec2 n = fp.lines[i].xy;
        if (i < fp.line_count) inside = inside && dot(n, x) <= fp.lines[i].z + slack * (abs(n.x) + abs(n.y));
    }
    return inside;
}
