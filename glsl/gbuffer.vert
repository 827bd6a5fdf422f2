#version 430
// Pass 1, eye-space z-prepass + G-buffer (paper 5.1): vertex stage.
in vec3 in_position;            // scene-local
uniform mat4 u_view_proj;       // camera, scene-local
out vec3 v_local;

void main() {
    v_local = in_position;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
