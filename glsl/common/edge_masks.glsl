// The edge-mask lookup table (paper 4, Figure 3): a line a*x + b*y + c >= 0 in a pixel's
// sub-pixel offset space -> the mask of samples on that side. Rows are the normal's diamond
// angle, columns the L1-normalised distance c / (|a| + |b|) over [-0.5, 0.5]. Built on the
// host from the sample pattern (izbshadow/sampling.py, same formulas).
// A storage buffer, not a texture: a software driver (llvmpipe) loads from it far more cheaply
// than it runs a texelFetch.
#include "common/visibility_mask.glsl"

layout(std430, binding = BINDING_EDGE_MASKS) readonly buffer EdgeMasks { uint edge_masks[]; };
uniform ivec2 u_edge_mask_size;     // (distances, angles)

// Monotone pseudo-angle of (a, b) in [0, 4): cheaper than atan2, same ordering.
float diamond_angle(float a, float b, float l1) {
    float t = b / l1;
    return a >= 0.0 ? (b >= 0.0 ? t : 4.0 + t) : 2.0 - t;
}

uint edge_mask(float a, float b, float c) {
    float l1 = abs(a) + abs(b);
    if (!(l1 > 0.0)) return c >= 0.0 ? FULL_MASK : 0u;
    float dist = c / l1;
    if (dist >= 0.5) return FULL_MASK;
    if (dist <= -0.5) return 0u;
    ivec2 size = u_edge_mask_size;
    // In [0, size.y]; the top end is angle 4, the same as 0. Not `% size.y`: a software driver
    // divides lane by lane, and this runs four times a test.
    int row = int(floor(diamond_angle(a, b, l1) * 0.25 * float(size.y)));
    row = row >= size.y ? row - size.y : row;
    int column = clamp(int(floor((dist + 0.5) * float(size.x))), 0, size.x - 1);
    return edge_masks[row * size.x + column];
}
