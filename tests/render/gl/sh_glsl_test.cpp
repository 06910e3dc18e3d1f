// The generated GLSL SH evaluation (render/gl/sh_glsl.h) on a real OpenGL 3.3 context: values at
// every order the shaders use against host/core/sh.h, and the directional derivative against its
// CPU twin (render/cpu/lobe.h).
#include "render/gl/sh_glsl.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "host/core/sh.h"
#include "render/cpu/lobe.h"
#include "render/cpu/renderer_limits.h"
#include "render/gl/gl_context.h"

namespace {

// |GLSL float SH - sh::evaluate (double)| per coefficient of band l, unit directions, at every
// order up to kMaxShaderOrder: kShTolerancePerBand (l + 1). The float recurrence rounds each of
// its l steps (2^-24 relative, values up to 1.2 in band 9, steps amplified up to ~3 near the
// poles) and the direction itself is float; a GPU adds its own rounding (FMA contraction,
// reordering). Measured on llvmpipe: 4.3e-7 worst at order 5, 1.5e-6 at order 9, 2.0e-6 at 10.
constexpr double kShTolerancePerBand = 4e-7;
double sh_tolerance(int l) { return kShTolerancePerBand * (l + 1); }
// The same for the directional derivative along a unit w (render/cpu/lobe.h), whose band-l values
// reach ~l^2 / 2: relative to that scale, per band, kShTolerancePerBand (l + 1)^3.
double sh_derivative_tolerance(int l) { return kShTolerancePerBand * (l + 1) * (l + 1) * (l + 1); }

std::vector<Eigen::Vector3f> test_directions() {
  std::mt19937 rng(11);
  std::normal_distribution<double> g;
  std::vector<Eigen::Vector3f> dirs = {{1, 0, 0},  {0, 1, 0},  {0, 0, 1},
                                       {-1, 0, 0}, {0, -1, 0}, {0, 0, -1}};
  for (int i = 0; i < 500; ++i)
    dirs.push_back(Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized().cast<float>());
  return dirs;
}

// The generated GLSL at every order the shaders use, against the CPU recurrence.
TEST(ShGlsl, GlslShMatchesHostEvaluateAtEveryOrder) {
  prt::gl::Context context;
  const std::vector<Eigen::Vector3f> dirs = test_directions();
  for (int order = 1; order <= prt::gl::kMaxShaderOrder; ++order) {
    const std::size_t n = static_cast<std::size_t>(order * order);
    const std::vector<float> gpu = prt::gl::sh_evaluate_gpu(order, dirs);
    ASSERT_EQ(gpu.size(), dirs.size() * n);
    double worst = 0;
    for (std::size_t p = 0; p < dirs.size(); ++p) {
      // The reference at the float direction the GPU saw (renormalised in double).
      const std::vector<double> y = prt::sh::evaluate(order, dirs[p].cast<double>().normalized());
      for (std::size_t i = 0; i < n; ++i) {
        worst = std::max(worst, std::abs(gpu[p * n + i] - y[i]));
        ASSERT_NEAR(gpu[p * n + i], y[i], sh_tolerance(prt::sh::band_of(static_cast<int>(i))))
            << "order " << order << " direction " << dirs[p].transpose() << " coefficient " << i;
      }
    }
    std::printf("order %2d: worst |GLSL - sh::evaluate| %.2e\n", order, worst);
  }
}

TEST(ShGlsl, GlslShDerivativeMatchesCpuTwin) {
  prt::gl::Context context;
  const std::vector<Eigen::Vector3f> dirs = test_directions();
  std::vector<Eigen::Vector3f> ws;
  std::mt19937 rng(12);
  std::normal_distribution<float> g;
  for (std::size_t p = 0; p < dirs.size(); ++p)  // unit, not orthogonal to the direction
    ws.push_back(Eigen::Vector3f(g(rng), g(rng), g(rng)).normalized());
  for (int order : {1, 2, 5, 8, prt::gl::kMaxShaderOrder}) {
    const std::size_t n = static_cast<std::size_t>(order * order);
    const std::vector<float> gpu = prt::gl::sh_evaluate_with_derivative_gpu(order, dirs, ws);
    ASSERT_EQ(gpu.size(), dirs.size() * 2 * n);
    std::vector<double> y(n), dy(n);
    double worst = 0;
    for (std::size_t p = 0; p < dirs.size(); ++p) {
      prt::render::sh_evaluate_with_derivative(order, dirs[p].cast<double>().normalized(),
                                               ws[p].cast<double>(), y.data(), dy.data());
      for (std::size_t i = 0; i < n; ++i) {
        const int l = prt::sh::band_of(static_cast<int>(i));
        ASSERT_NEAR(gpu[p * 2 * n + i], y[i], sh_tolerance(l)) << "order " << order << " y " << i;
        const double error = std::abs(gpu[p * 2 * n + n + i] - dy[i]);
        worst = std::max(worst, error / ((l + 1) * (l + 1) * (l + 1)));
        ASSERT_LE(error, sh_derivative_tolerance(l))
            << "order " << order << " direction " << dirs[p].transpose() << " dy " << i << ": gpu "
            << gpu[p * 2 * n + n + i] << " cpu " << dy[i];
      }
    }
    std::printf("order %2d: worst |GLSL dy - CPU dy| / (l + 1)^3 %.2e\n", order, worst);
  }
}

}  // namespace
