// The G-buffer (pass 1, glsl/gbuffer.frag) as the later passes read it, one texel per pixel:
// position (xyz scene-local, w = 1 where a surface is), unit geometric normal facing the camera,
// linear base colour.
layout(binding = UNIT_GPOSITION) uniform sampler2D u_gposition;
layout(binding = UNIT_GNORMAL) uniform sampler2D u_gnormal;
layout(binding = UNIT_GALBEDO) uniform sampler2D u_galbedo;
uniform ivec2 u_screen;         // its size in pixels: (width, rows of the band being rendered)
