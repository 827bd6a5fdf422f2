#version 430
// Pass 1, G-buffer (paper 5.1): per-triangle geometric normal and base colour.
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;

in vec3 v_local[];
out vec3 g_local;
flat out vec3 g_normal;
flat out vec4 g_color;

layout(std430, binding = 0) readonly buffer FaceColors { uint face_rgba8[]; };

void main() {
    vec3 n = cross(v_local[1] - v_local[0], v_local[2] - v_local[0]);
    float len = length(n);
    if (!(len > 0.0)) return;   // degenerate after transform: nothing to see
    n /= len;
    vec4 color = unpackUnorm4x8(face_rgba8[gl_PrimitiveIDIn]);
    for (int i = 0; i < 3; ++i) {
        gl_Position = gl_in[i].gl_Position;
        g_local = v_local[i];
        g_normal = n;
        g_color = color;
        EmitVertex();
    }
    EndPrimitive();
}
