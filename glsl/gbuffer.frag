#version 430
// Pass 1, G-buffer (paper 5.1): position at the pixel centre, camera-facing normal, colour.
in vec3 g_local;
flat in vec3 g_normal;
flat in vec4 g_color;
uniform vec3 u_eye_local;

layout(location = 0) out vec4 out_position;   // xyz scene-local, w = 1 where a surface is
layout(location = 1) out vec4 out_normal;     // unit geometric normal facing the camera
layout(location = 2) out vec4 out_albedo;     // linear base colour

void main() {
    vec3 n = dot(g_normal, u_eye_local - g_local) < 0.0 ? -g_normal : g_normal;
    out_position = vec4(g_local, 1.0);
    out_normal = vec4(n, 0.0);
    out_albedo = g_color;
}
