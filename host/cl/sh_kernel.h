// Batched real-SH evaluation on an OpenCL device (kernels/sh_eval.cl) and its CPU twin.
//
// Both functions have one contract:
//   input   `directions`: unit vectors (within 1e-6; not renormalised), any count, including 0;
//   order   1 <= order <= PRT_MAX_SH_ORDER (32, kernels/prt_shared.h); otherwise
//           std::invalid_argument;
//   output  row-major directions.size() x order^2 floats: element [d * order^2 + l(l+1) + m] is
//           y_l^m(directions[d]) in the convention of host/core/sh.h.
// The twin runs the kernel's float algorithm operation for operation (see sh_eval.cl for the
// recurrence), so on a conforming device the two agree to the last bit or a few ulp; against the
// double-precision prt::sh::evaluate they differ by float rounding that grows with the band
// (measured bounds in tests/cl/sh_kernel_test.cpp).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "host/cl/cl_runtime.h"

namespace prt {

// Evaluates on `device`, building sh_eval.cl on first use (cached by the Device). Large batches
// are split into launches whose output buffer stays below the device's largest allocation and
// 256 MiB; max_directions_per_launch > 0 lowers the launch size further (tests use it to cover
// the split). Throws ClError for any failing OpenCL call.
std::vector<float> evaluate_sh_device(cl::Device& device, int order,
                                      const std::vector<Eigen::Vector3f>& directions,
                                      std::size_t max_directions_per_launch = 0);

// The CPU twin of sh_eval.cl: same contract and same float operations, single-threaded.
std::vector<float> evaluate_sh_twin(int order, const std::vector<Eigen::Vector3f>& directions);

}  // namespace prt
