// The SH evaluation of host/core/sh.h in GLSL, generated for one order (the normalised
// associated-Legendre recurrence unrolled, constants as literals), and test hooks that run it.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace prt::gl {

// The GLSL source of the SH evaluation at `order` (1 <= order <= kMaxShaderOrder, else
// std::invalid_argument), N = order^2:
//   void sh_evaluate(vec3 s, out float y[N]);
// with `derivative`:
//   void sh_evaluate_dw(vec3 s, vec3 w, out float y[N], out float dy[N]);
// dy = w . grad of the same polynomials, the GPU twin of render::sh_evaluate_with_derivative.
std::string sh_glsl_source(int order, bool derivative = false);

// Test hooks: run the generated GLSL on the GPU for every direction (through transform
// feedback). sh_evaluate_gpu returns directions.size() x order^2 floats; the derivative hook
// returns, per direction, the order^2 values y then the order^2 values dy (along ws[i]).
// Same precondition as sh::evaluate (unit directions); InternalError for ws of another size.
std::vector<float> sh_evaluate_gpu(int order, const std::vector<Eigen::Vector3f>& directions);
std::vector<float> sh_evaluate_with_derivative_gpu(int order,
                                                   const std::vector<Eigen::Vector3f>& directions,
                                                   const std::vector<Eigen::Vector3f>& ws);

}  // namespace prt::gl
