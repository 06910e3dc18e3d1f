#version 330 core
// draw_colours(): one colour per vertex (attribute 9, gl_renderer.cpp kColourLocation, past the
// transfer shader's last weight attribute), with the transfer shader's gl_Position expression,
// declared invariant, so both programs rasterise identical depths.
layout(location = 0) in vec3 a_position;
layout(location = 9) in vec3 a_colour;
uniform mat4 u_view_projection;
out vec3 v_radiance;
invariant gl_Position;
void main() {
  v_radiance = a_colour;
  gl_Position = u_view_projection * vec4(a_position, 1.0);
}
