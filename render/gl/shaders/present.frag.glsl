#version 330 core
// render/cpu/tonemap.h's display(x) = srgb_encode(clamp(x 2^ev, 0, 1)), NaN -> 0, with the same
// constants; the unorm8 conversion of the target rounds to nearest. Nearest sampling by
// texelFetch: source texel floor((frag - origin) size / viewport), the identity at equal sizes.
uniform sampler2D u_source;
uniform vec4 u_viewport;
uniform float u_gain;  // 2^exposure_ev
out vec4 f_colour;
float encode(float x) {
  float u = isnan(x) ? 0.0 : clamp(x, 0.0, 1.0);
  return u <= 0.0031308 ? 12.92 * u : 1.055 * pow(u, 1.0 / 2.4) - 0.055;
}
void main() {
  ivec2 size = textureSize(u_source, 0);
  vec2 rel = (gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw;
  ivec2 texel = clamp(ivec2(floor(rel * vec2(size))), ivec2(0), size - 1);
  vec3 x = texelFetch(u_source, texel, 0).rgb * u_gain;
  f_colour = vec4(encode(x.r), encode(x.g), encode(x.b), 1.0);
}
