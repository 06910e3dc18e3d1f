#version 330 core
// Clip-space corners (-1, -1), (3, -1), (-1, 3): the triangle's inscribed square is the screen.
// z = w puts every fragment at window depth 1 (the far plane, the cleared depth).
invariant gl_Position;
void main() {
  vec2 p = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
  gl_Position = vec4(p, 1.0, 1.0);
}
