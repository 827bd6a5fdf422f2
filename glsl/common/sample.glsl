// Shadow-ray origins: the pixel's surface point moved off the surface along its normal.
// The same formula is izbshadow.reference.ray_origins (keep the two identical).
#include "common/camera.glsl"

uniform float u_pixel_angle;    // 2 / (proj[1][1] * H): one pixel's size at unit depth
uniform float u_ray_offset;     // Settings.ray_offset, in pixel footprints

vec3 ray_origin(vec3 p, vec3 n) {
    float eye_depth = dot(p - u_eye_local, u_view_forward);
    float magnitude = max(abs(p.x), max(abs(p.y), abs(p.z)));
    float bias = u_ray_offset * eye_depth * u_pixel_angle + 1e-6 * magnitude;
    // At most half-way to the camera's side of the surface: a plane raised past the camera
    // (a large offset on far, grazing surfaces) would put the 8-32-spp footprint behind it.
    bias = min(bias, 0.5 * dot(n, u_eye_local - p));
    return p + n * bias;
}
