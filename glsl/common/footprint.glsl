// Multi-sample pixels (paper 4, 5.1): the pixel footprint ("uQuad") on the tangent plane.
// A sample at sub-pixel offset o (pixels, x right, y down) lies where the eye ray
//     D(o) = D0 + o.x * Dx + o.y * Dy
// meets the plane through P' = P + N * bias with normal N:
//     S(o) = E + D(o) * h / dot(N, D(o)),   h = dot(N, P' - E).
// The G-buffer's position and normal plus the camera rebuild it; the build pass stores
// (D0, kind) and the frame (dot(N, D0), dot(N, Dx), dot(N, Dy), h) per pixel.
uniform vec3 u_ray_base;      // D at image point (0, 0), the top-left corner (scene-local)
uniform vec3 u_ray_dx;        // dD / d(image x), per pixel
uniform vec3 u_ray_dy;        // dD / d(image y), per pixel (image y runs down)

// Eye ray direction through the centre of GL pixel `pix` (GL rows start at the bottom).
vec3 pixel_ray(ivec2 pix, int height) {
    return u_ray_base + (float(pix.x) + 0.5) * u_ray_dx + (float(height - 1 - pix.y) + 0.5) * u_ray_dy;
}

// Point on the footprint at offset o. frame = (dot(N, D0), dot(N, Dx), dot(N, Dy), h).
// The denominator is kept at least 1/20 of the centre's: a footprint seen almost edge-on is
// clamped to 20x the centre ray's distance (only where insertion looks, never the test).
vec3 footprint_point(vec3 eye, vec3 d0, vec4 frame, vec2 o) {
    float facing = frame.x + o.x * frame.y + o.y * frame.z;
    facing = min(facing, 0.05 * frame.x);
    return eye + (d0 + o.x * u_ray_dx + o.y * u_ray_dy) * (frame.w / facing);
}
