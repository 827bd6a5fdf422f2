// The G-buffer (pass 1, glsl/gbuffer.frag) as the later passes read it, one texel per pixel.
layout(binding = UNIT_GPOSITION) uniform sampler2D u_gposition;  // xyz scene-local, w = 1 where a surface is
layout(binding = UNIT_GNORMAL) uniform sampler2D u_gnormal;      // unit geometric normal facing the camera
layout(binding = UNIT_GALBEDO) uniform sampler2D u_galbedo;      // linear base colour
uniform ivec2 u_screen;         // its size in pixels: (width, rows of the band being rendered)
