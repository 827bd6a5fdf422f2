// Light description shared by every pass that shades or builds samples.
// Requires: LIGHT_POSITIONAL (0 = directional, 1 = spot/point), LIGHT_SPOT (0/1).
#ifndef LIGHT_POSITIONAL
#error "LIGHT_POSITIONAL must be defined (0 directional, 1 spot or point)"
#endif
#ifndef LIGHT_SPOT
#error "LIGHT_SPOT must be defined (0 or 1)"
#endif

uniform vec3 u_light_dir;     // the way light travels (directional), or the spot axis
uniform vec3 u_light_pos;     // scene-local light position (spot, point)
uniform float u_spot_cos;     // cosine of the spot cone's half angle

// Unit vector from p towards the light.
vec3 to_light(vec3 p) {
#if LIGHT_POSITIONAL
    return normalize(u_light_pos - p);
#else
    return -u_light_dir;
#endif
}

// 1 inside the spot cone (always 1 for other lights), else 0.
float spot_factor(vec3 p) {
#if LIGHT_SPOT
    return dot(normalize(p - u_light_pos), u_light_dir) > u_spot_cos ? 1.0 : 0.0;
#else
    return 1.0;
#endif
}

// A surface point is lit by the light at all only when it faces it (paper 6.5).
bool faces_light(vec3 p, vec3 n) {
    return dot(n, to_light(p)) > 0.0 && spot_factor(p) > 0.0;
}
