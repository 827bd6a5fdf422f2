// The light frusta of a frame (paper 6.4): cascades that split the visible eye depths, or the
// six faces of a cube around a point light, as FRUSTUM_LAYOUT says.
#include "common/camera.glsl"
#include "common/light.glsl"

#ifndef FRUSTUM_LAYOUT
#error "FRUSTUM_LAYOUT must be defined (0 cascades, 1 cube)"
#endif
uniform int u_frustum_count;                     // fitted and hot-spot frusta together
uniform float u_cascade_splits[MAX_FRUSTA + 1];   // eye depths; the outer two are +-3e38
uniform mat4 u_light_matrices[MAX_FRUSTA];       // per frustum, rows x, y, linear depth, w

// Hot-spot frusta (Settings.hot_spots): after the u_base_frusta frusta the bounds pass fitted,
// up to MAX_HOT_SPOTS more, each over an NDC rectangle of its parent's grid
// (passes/hot_spots.py): a point of the parent inside the rectangle belongs to it instead.
uniform int u_base_frusta;
uniform uint u_fitted_frusta;   // bit f: frustum f was fitted (holds samples)
uniform int u_hot_count;
uniform int u_hot_parents[MAX_HOT_SPOTS];
uniform vec4 u_hot_rects[MAX_HOT_SPOTS];    // parent NDC (lo.xy, hi.xy)

vec4 light_transform_in(int f, vec3 p) {
    return u_light_matrices[f] * vec4(p, 1.0);
}

// The fitted frustum a point belongs to, hot spots aside.
int base_frustum_of(vec3 p) {
#if FRUSTUM_LAYOUT == LAYOUT_CUBE
    vec3 d = p - u_light_pos;       // cube faces +x, -x, +y, -y, +z, -z
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z) return d.y >= 0.0 ? 2 : 3;
    return d.z >= 0.0 ? 4 : 5;
#else
    float depth = dot(p - u_eye_local, u_view_forward);
    int f = 0;
    for (int i = 1; i < u_base_frusta; ++i) {
        if (depth >= u_cascade_splits[i]) f = i;
    }
    return f;
#endif
}

// The hot-spot frustum of frustum f that holds p, or f.
int hot_frustum_of(int f, vec3 p) {
    for (int h = 0; h < u_hot_count; ++h) {
        if (u_hot_parents[h] != f) continue;
        vec4 lc = light_transform_in(f, p);
        vec2 ndc = lc.xy / lc.w;
        vec4 rect = u_hot_rects[h];
        if (lc.w > 0.0 && all(greaterThanEqual(ndc, rect.xy)) && all(lessThan(ndc, rect.zw))) {
            return u_base_frusta + h;
        }
    }
    return f;
}

// The frustum a point belongs to.
int frustum_of(vec3 p) {
    return hot_frustum_of(base_frustum_of(p), p);
}

// The frusta a footprint with these corners touches, as a bit mask. Cascades are contiguous,
// so a footprint spanning two splits also belongs to the cascades between them. A footprint
// with every corner in one hot spot lies in it (a rectangle is convex); one partly in, or with
// corners in two hot spots (between which may lie a gap), goes into its fitted frusta too,
// whose grids hold all of it.
uint frusta_of_footprint(vec3 corners[4]) {
    uint mask = 0u, hot = 0u;
    bool outside = false;
    for (int k = 0; k < 4; ++k) {
        int f = base_frustum_of(corners[k]);
        mask |= 1u << uint(f);
        int g = hot_frustum_of(f, corners[k]);
        if (g != f) hot |= 1u << uint(g);
        else outside = true;
    }
#if FRUSTUM_LAYOUT == LAYOUT_CASCADES
    uint low = mask & (~mask + 1u);                       // lowest set bit
    uint high = 1u << uint(findMSB(mask));
    mask = (high << 1u) - low;                            // every bit from low to high
#endif
    return outside || bitCount(hot) > 1 ? mask | hot : hot;
}
