#version 430
// Pass 1's normal image (RenderResult.normal) for the rays method, which reads the surface back
// before it shades; the other methods' shade pass writes the same image (glsl/shade.frag).
#include "common/gbuffer.glsl"

layout(location = 0) out vec4 out_normal;

void main() {
    out_normal = normal_output(texelFetch(u_gposition, ivec2(gl_FragCoord.xy), 0));
}
