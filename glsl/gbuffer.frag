#version 430
// Pass 1, G-buffer (paper 5.1): position at the pixel centre, camera-facing geometric normal,
// base colour. Face normals are precomputed per triangle (izbshadow/pipeline/scene_buffers.py),
// fetched by gl_PrimitiveID: exact, and no geometry stage.
#include "common/camera.glsl"
in vec3 v_local;

layout(std430, binding = BINDING_FACE_COLORS) readonly buffer FaceColors { uint face_rgba8[]; };
layout(std430, binding = BINDING_FACE_NORMALS) readonly buffer FaceNormals { float face_normals[]; };

layout(location = 0) out vec4 out_position;   // xyz scene-local, w = 1 where a surface is
layout(location = 1) out vec4 out_normal;     // unit geometric normal facing the camera
layout(location = 2) out vec4 out_albedo;     // linear base colour

void main() {
    uint face = uint(gl_PrimitiveID);
    vec3 n = vec3(face_normals[3u * face], face_normals[3u * face + 1u], face_normals[3u * face + 2u]);
    n = dot(n, u_eye_local - v_local) < 0.0 ? -n : n;
    out_position = vec4(v_local, 1.0);
    out_normal = vec4(n, 0.0);
    out_albedo = unpackUnorm4x8(face_rgba8[face]);
}
