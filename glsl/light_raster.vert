#version 430
// Pass 5, light-space raster (paper 5.5): vertices pass through; the geometry stage does the work.
in vec3 in_position;
out vec3 v_local;

void main() {
    v_local = in_position;
    gl_Position = vec4(in_position, 1.0);
}
