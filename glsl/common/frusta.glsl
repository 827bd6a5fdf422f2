// The light frusta of a frame (paper 6.4): cascades that split the visible eye depths, or the
// six faces of a cube around a point light, as FRUSTUM_LAYOUT says.
#include "common/camera.glsl"
#include "common/light.glsl"

#ifndef FRUSTUM_LAYOUT
#error "FRUSTUM_LAYOUT must be defined (0 cascades, 1 cube)"
#endif
uniform int u_frustum_count;
uniform float u_cascade_splits[MAX_FRUSTA + 1];   // eye depths; the outer two are +-3e38
uniform mat4 u_light_matrices[MAX_FRUSTA];       // per frustum, rows x, y, linear depth, w

// The frustum a point belongs to.
int frustum_of(vec3 p) {
#if FRUSTUM_LAYOUT == LAYOUT_CUBE
    vec3 d = p - u_light_pos;       // cube faces +x, -x, +y, -y, +z, -z
    vec3 a = abs(d);
    if (a.x >= a.y && a.x >= a.z) return d.x >= 0.0 ? 0 : 1;
    if (a.y >= a.z) return d.y >= 0.0 ? 2 : 3;
    return d.z >= 0.0 ? 4 : 5;
#else
    float depth = dot(p - u_eye_local, u_view_forward);
    int f = 0;
    for (int i = 1; i < u_frustum_count; ++i) {
        if (depth >= u_cascade_splits[i]) f = i;
    }
    return f;
#endif
}

// The frusta a footprint with these corners touches, as a bit mask. Cascades are contiguous,
// so a footprint spanning two splits also belongs to the cascades between them.
uint frusta_of_footprint(vec3 corners[4]) {
    uint mask = 0u;
    for (int k = 0; k < 4; ++k) mask |= 1u << uint(frustum_of(corners[k]));
#if FRUSTUM_LAYOUT == LAYOUT_CASCADES
    uint low = mask & (~mask + 1u);                       // lowest set bit
    uint high = 1u << uint(findMSB(mask));
    mask = (high << 1u) - low;                            // every bit from low to high
#endif
    return mask;
}

vec4 light_transform_in(int f, vec3 p) {
    return u_light_matrices[f] * vec4(p, 1.0);
}
