// The SH evaluation in GLSL (render/gl/sh_glsl.h): generated per order, with its GPU test hooks.
#include "render/gl/sh_glsl.h"

#include <cmath>
#include <cstdio>
#include <exception>
#include <stdexcept>

#include "host/core/error.h"
#include "render/cpu/renderer_limits.h"
#include "render/gl/gl_program.h"

namespace prt::gl {
namespace {

// A GLSL float literal that reads back to the nearest float of v (9 significant digits).
std::string glsl_float(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9e", v);
  return buf;
}

// The generated GLSL SH evaluation (sh_glsl_source): the normalised associated-
// Legendre recurrence of host/core/sh.cpp unrolled for one order, its constants as literals.
//   y_l^m = sqrt(2) Q_l^m(z) {Re, Im} (x + i y)^m   (y_l^0 = Q_l^0),
//   Q_m^m = sqrt((2m + 1) / (2m)) Q_{m-1}^{m-1},  Q_0^0 = 1 / sqrt(4 pi),
//   Q_{m+1}^m = sqrt(2m + 3) z Q_m^m,  Q_l^m = a (z Q_{l-1}^m - b Q_{l-2}^m),
//   a = sqrt((4 l^2 - 1) / (l^2 - m^2)), b = sqrt(((l - 1)^2 - m^2) / (4 (l - 1)^2 - 1)).
// The sqrt(2) of m > 0 is folded into Q_1^1's factor (every later Q_m^m inherits it). With
// `derivative`, also dy = w . grad of the same polynomials (render/cpu/lobe.h
// sh_evaluate_with_derivative, its CPU twin): dp_m = dp_{m-1} (x + i y) + p_{m-1} (w_x + i w_y),
// Q'_{m+1}^m = sqrt(2m + 3) Q_m^m, Q'_l = a (Q_{l-1} + z Q'_{l-1} - b Q'_{l-2}).
std::string generate_sh_glsl(int order, bool derivative) {
  const int n = order * order;
  std::string s;
  s += derivative ? "void sh_evaluate_dw(vec3 s, vec3 w, out float y[" + std::to_string(n) +
                        "], out float dy[" + std::to_string(n) + "]) {\n"
                  : "void sh_evaluate(vec3 s, out float y[" + std::to_string(n) + "]) {\n";
  s += "  float z = s.z;\n  vec2 xy = s.xy, p = vec2(1.0, 0.0);\n";
  s += "  float qmm = " + glsl_float(0.28209479177387814) + ";\n  float q0, q1, q2;\n";
  if (derivative) s += "  vec2 wxy = w.xy, dp = vec2(0.0);\n  float d0, d1, d2;\n";
  auto emit = [&](int l, int m, const std::string& q, const std::string& d) {
    const std::string i = std::to_string(l * (l + 1) + m), k = std::to_string(l * (l + 1) - m);
    if (m == 0) {
      s += "  y[" + i + "] = " + q + ";\n";
      if (derivative) s += "  dy[" + i + "] = " + (d.empty() ? "0.0" : "w.z * " + d) + ";\n";
      return;
    }
    s += "  y[" + i + "] = " + q + " * p.x;\n  y[" + k + "] = " + q + " * p.y;\n";
    if (derivative) {
      const std::string wd = d.empty() ? "" : "w.z * " + d + " * ";
      s += "  dy[" + i + "] = " + (d.empty() ? "" : wd + "p.x + ") + q + " * dp.x;\n";
      s += "  dy[" + k + "] = " + (d.empty() ? "" : wd + "p.y + ") + q + " * dp.y;\n";
    }
  };
  for (int m = 0; m < order; ++m) {
    if (m > 0) {
      if (derivative)
        s += "  dp = vec2(dp.x * xy.x - dp.y * xy.y + p.x * wxy.x - p.y * wxy.y, "
             "dp.x * xy.y + dp.y * xy.x + p.x * wxy.y + p.y * wxy.x);\n";
      s += "  p = vec2(p.x * xy.x - p.y * xy.y, p.x * xy.y + p.y * xy.x);\n";
      const double diag = std::sqrt((2.0 * m + 1.0) / (2.0 * m)) * (m == 1 ? std::sqrt(2.0) : 1.0);
      s += "  qmm *= " + glsl_float(diag) + ";\n";
    }
    emit(m, m, "qmm", "");
    if (m + 1 >= order) continue;
    const std::string sub = glsl_float(std::sqrt(2.0 * m + 3.0));
    s += "  q2 = qmm;\n  q1 = " + sub + " * z * qmm;\n";
    if (derivative) s += "  d2 = 0.0;\n  d1 = " + sub + " * qmm;\n";
    emit(m + 1, m, "q1", derivative ? "d1" : "");
    for (int l = m + 2; l < order; ++l) {
      const double dl = l, dm = m;
      const std::string a = glsl_float(std::sqrt((4.0 * dl * dl - 1.0) / (dl * dl - dm * dm)));
      const std::string b = glsl_float(
          std::sqrt(((dl - 1.0) * (dl - 1.0) - dm * dm) / (4.0 * (dl - 1.0) * (dl - 1.0) - 1.0)));
      s += "  q0 = " + a + " * (z * q1 - " + b + " * q2);\n";
      if (derivative) s += "  d0 = " + a + " * (q1 + z * d1 - " + b + " * d2);\n";
      emit(l, m, "q0", derivative ? "d0" : "");
      s += "  q2 = q1;\n  q1 = q0;\n";
      if (derivative) s += "  d2 = d1;\n  d1 = d0;\n";
    }
  }
  s += "}\n";
  return s;
}

}  // namespace

std::string sh_glsl_source(int order, bool derivative) {
  if (order < 1 || order > kMaxShaderOrder)
    throw std::invalid_argument("sh_glsl_source: order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxShaderOrder) + "]");
  return generate_sh_glsl(order, derivative);
}

namespace {

// The test hooks: `values` floats per direction (y, then dy with w), read back 16 at a time
// (four vec4 varyings, within GL 3.3's 64 interleaved components) by one transform-feedback
// draw per block of 16, the block chosen by a uniform.
std::vector<float> sh_gpu(int order, const std::vector<Eigen::Vector3f>& directions,
                          const std::vector<Eigen::Vector3f>* ws) {
  const int n = order * order;
  const int values = ws ? 2 * n : n;
  const std::string N = std::to_string(n), V = std::to_string(values);
  std::string vs =
      "#version 330 core\nlayout(location = 0) in vec3 a_direction;\n"
      "layout(location = 1) in vec3 a_w;\nuniform int u_block;\n"
      "out vec4 v_sh0, v_sh1, v_sh2, v_sh3;\n" +
      sh_glsl_source(order, ws != nullptr) + "void main() {\n  float y[" + N +
      "];\n  float all_values[" + V + "];\n";
  if (ws)
    vs += "  float dy[" + N +
          "];\n  sh_evaluate_dw(a_direction, a_w, y, dy);\n"
          "  for (int j = 0; j < " +
          N + "; ++j) { all_values[j] = y[j]; all_values[" + N + " + j] = dy[j]; }\n";
  else
    vs += "  sh_evaluate(a_direction, y);\n  for (int j = 0; j < " + N +
          "; ++j) all_values[j] = y[j];\n";
  vs +=
      "  float o[16];\n  for (int e = 0; e < 16; ++e) {\n    int j = 16 * u_block + e;\n"
      "    o[e] = j < " +
      V + " ? all_values[min(j, " + V +
      " - 1)] : 0.0;\n  }\n"
      "  v_sh0 = vec4(o[0], o[1], o[2], o[3]);\n  v_sh1 = vec4(o[4], o[5], o[6], o[7]);\n"
      "  v_sh2 = vec4(o[8], o[9], o[10], o[11]);\n  v_sh3 = vec4(o[12], o[13], o[14], o[15]);\n"
      "  gl_Position = vec4(0.0, 0.0, 0.0, 1.0);\n}\n";
  const GLuint shader = compile_shader(GL_VERTEX_SHADER, vs, "sh_evaluate_gpu");
  GLuint program = 0;
  try {
    program = link_program({shader}, {"v_sh0", "v_sh1", "v_sh2", "v_sh3"}, "sh_evaluate_gpu");
  } catch (...) {
    glDeleteShader(shader);
    throw;
  }
  glDeleteShader(shader);
  GLuint vao = 0, feedback = 0;
  glGenVertexArrays(1, &vao);
  glBindVertexArray(vao);
  std::vector<GLuint> buffers;
  upload_vec3s(directions, 0, &buffers);
  upload_vec3s(ws ? *ws : std::vector<Eigen::Vector3f>(directions.size(), Eigen::Vector3f::Zero()),
               1, &buffers);
  glUseProgram(program);
  const std::size_t count = directions.size();
  std::vector<float> out(count * static_cast<std::size_t>(values));
  std::exception_ptr failure;
  for (int block = 0; block * 16 < values && !failure; ++block) {
    glUniform1i(glGetUniformLocation(program, "u_block"), block);
    try {
      const std::vector<float> captured = capture_points(count, 16, &feedback);
      for (std::size_t p = 0; p < count; ++p)
        for (int e = 0; e < 16 && block * 16 + e < values; ++e)
          out[p * static_cast<std::size_t>(values) + static_cast<std::size_t>(block * 16 + e)] =
              captured[p * 16 + static_cast<std::size_t>(e)];
    } catch (...) {
      failure = std::current_exception();
    }
  }
  glUseProgram(0);
  glBindVertexArray(0);
  glDeleteBuffers(static_cast<GLsizei>(buffers.size()), buffers.data());
  if (feedback) glDeleteBuffers(1, &feedback);
  glDeleteVertexArrays(1, &vao);
  glDeleteProgram(program);
  if (failure) std::rethrow_exception(failure);
  return out;
}

}  // namespace

std::vector<float> sh_evaluate_gpu(int order, const std::vector<Eigen::Vector3f>& directions) {
  return sh_gpu(order, directions, nullptr);
}

std::vector<float> sh_evaluate_with_derivative_gpu(int order,
                                                   const std::vector<Eigen::Vector3f>& directions,
                                                   const std::vector<Eigen::Vector3f>& ws) {
  if (ws.size() != directions.size())
    throw InternalError("sh_evaluate_with_derivative_gpu: " + std::to_string(ws.size()) +
                        " vectors w for " + std::to_string(directions.size()) + " directions");
  return sh_gpu(order, directions, &ws);
}

}  // namespace prt::gl
