#version 330 core
// The fragment colour is the interpolated vertex radiance (transfer.vert, colour.vert).
in vec3 v_radiance;
out vec4 f_colour;
void main() { f_colour = vec4(v_radiance, 1.0); }
