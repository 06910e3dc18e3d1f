#version 330 core
// The world direction through the pixel centre: the inverse view-projection maps the pixel's
// points on the near (z_ndc = -1) and far (z_ndc = +1) planes back to world space. Then the
// equirect convention of host/core/sh_projection.h (equirect_uv): u = atan2(y, x) / 2 pi wrapped to
// [0, 1), v = theta / pi with theta = atan2(|(x, y)|, z) (= acos(z / |s|), better conditioned
// near the poles). Texture row 0 is the map's row 0 (the zenith), so t = v with no flip.
uniform mat4 u_clip_to_world;
uniform mat3 u_env_from_world;
uniform vec4 u_viewport;  // x, y, width, height
uniform float u_scale;
uniform sampler2D u_map;
out vec4 f_colour;
const float kPi = 3.14159265358979;
void main() {
  vec2 ndc = 2.0 * (gl_FragCoord.xy - u_viewport.xy) / u_viewport.zw - 1.0;
  vec4 near_point = u_clip_to_world * vec4(ndc, -1.0, 1.0);
  vec4 far_point = u_clip_to_world * vec4(ndc, 1.0, 1.0);
  vec3 d = far_point.xyz / far_point.w - near_point.xyz / near_point.w;
  vec3 s = u_env_from_world * d;
  float u = atan(s.y, s.x) / (2.0 * kPi);
  if (u < 0.0) u += 1.0;
  float v = atan(length(s.xy), s.z) / kPi;
  f_colour = vec4(u_scale * texture(u_map, vec2(u, v)).rgb, 1.0);
}
