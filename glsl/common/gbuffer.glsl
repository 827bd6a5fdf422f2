// The G-buffer (pass 1, glsl/gbuffer.frag) as the later passes read it: one position texel per
// pixel, xyz scene-local and w the face seen there (bits FACE_BITS_BIAS + face; w = 0 where no
// surface is), and the scene's per-face unit normals and linear base colours, fetched by face.
#include "common/camera.glsl"
layout(binding = UNIT_GPOSITION) uniform sampler2D u_gposition;
layout(binding = UNIT_FACE_NORMALS) uniform sampler2D u_face_normals;   // RGB32F
layout(binding = UNIT_FACE_COLORS) uniform sampler2D u_face_colors;     // RGBA8
uniform ivec2 u_screen;         // its size in pixels: (width, rows of the band being rendered)

// The face seen at a G-buffer texel that holds a surface (gp.w != 0).
ivec2 face_texel(vec4 gp) {
    uint face = floatBitsToUint(gp.w) - FACE_BITS_BIAS;
    return ivec2(face % FACE_TEXTURE_WIDTH, face / FACE_TEXTURE_WIDTH);
}

// The unit geometric normal of the surface at a G-buffer texel, flipped to face the camera:
// the face's normal and the position pass 1 stored, the operations it once ran itself. Every
// pass computes the flip for itself, so `precise`: no compiler may fuse or reorder them
// differently in one pass than in another.
vec3 surface_normal(vec4 gp) {
    vec3 n = texelFetch(u_face_normals, face_texel(gp), 0).xyz;
    precise float facing = dot(n, u_eye_local - gp.xyz);
    return facing < 0.0 ? -n : n;
}

// RenderResult.normal at a G-buffer texel: the surface normal (w 0), or NaN where no surface is.
// Written by the shade pass (glsl/shade.frag), or for the rays method, which casts from it
// before it shades, by pass 1's normal image (glsl/gbuffer_normal.frag).
vec4 normal_output(vec4 gp) {
    const float not_a_number = uintBitsToFloat(0x7fc00000u);   // what the host's NaN clears to
    return gp.w == 0.0 ? vec4(vec3(not_a_number), 0.0) : vec4(surface_normal(gp), 0.0);
}

// The linear base colour of the surface at a G-buffer texel.
vec3 surface_albedo(vec4 gp) {
    return texelFetch(u_face_colors, face_texel(gp), 0).rgb;
}
