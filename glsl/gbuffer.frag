#version 430
// Pass 1, G-buffer (paper 5.1): per pixel, the scene-local position at its centre and the face
// seen there (gl_PrimitiveID: the scene is drawn in one call). The later passes fetch the face's
// normal and colour themselves (common/gbuffer.glsl): one target to write, not three.
in vec3 v_local;

layout(location = 0) out vec4 out_position;   // xyz scene-local, w = face (bits FACE_BITS_BIAS + face)

void main() {
    out_position = vec4(v_local, uintBitsToFloat(uint(gl_PrimitiveID) + FACE_BITS_BIAS));
}
