#version 430
// Shadow-map baseline (paper 2): store the linear light depth of the nearest surface.
in float v_depth;

void main() {
    gl_FragDepth = clamp(v_depth, 0.0, 1.0);
}
