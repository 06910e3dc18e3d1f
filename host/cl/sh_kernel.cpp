#include "host/cl/sh_kernel.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "host/core/sh.h"
#include "kernels/prt_shared.h"

#include "host/cl/twin_rounding.h"

namespace prt {
namespace {

static_assert(PRT_MAX_SH_ORDER <= sh::kMaxOrder,
              "the kernels must not evaluate orders the host SH code cannot check");
// The kernel reads directions as packed float triples; std::vector<Eigen::Vector3f> must be
// exactly that in memory to be uploaded as is.
static_assert(sizeof(Eigen::Vector3f) == PRT_DIRECTION_FLOATS * sizeof(float),
              "Eigen::Vector3f is not a packed float triple");

// Upper bound on one launch's output buffer. Keeps host and device memory per launch bounded
// and each launch short (display GPUs kill kernels that run for more than about two seconds);
// 256 MiB is 65536 directions at order 32.
constexpr std::size_t kMaxLaunchBytes = std::size_t{256} << 20;

void check_order(int order) {
  if (order < 1 || order > PRT_MAX_SH_ORDER)
    throw std::invalid_argument("SH order " + std::to_string(order) + " outside 1.." +
                                std::to_string(PRT_MAX_SH_ORDER));
}

}  // namespace

std::vector<float> evaluate_sh_twin(int order, const std::vector<Eigen::Vector3f>& directions) {
  check_order(order);
  const std::size_t n2 = static_cast<std::size_t>(PRT_SH_NUM_COEFFS(order));
  std::vector<float> out(directions.size() * n2);
  // kernels/sh_eval.cl's recurrence (prt_shared.h PRT_SH_RECURRENCE with its float factors):
  // std::sqrt(float) and float division are correctly rounded IEEE operations on the host, and
  // contraction is off (above).
  for (std::size_t d = 0; d < directions.size(); ++d) {
    const float x = directions[d].x();
    const float y = directions[d].y();
    const float z = directions[d].z();
    float* row = out.data() + d * n2;
#define PRT_SH_STORE_ROW(i, v) (row[(i)] = (v))
    PRT_SH_RECURRENCE(float, 0.0f, 1.0f, order, x, y, z, PRT_SH_NMM, PRT_SH_FA, PRT_SH_FB,
                      PRT_SH_STORE_ROW);
#undef PRT_SH_STORE_ROW
  }
  return out;
}

std::vector<float> evaluate_sh_device(cl::Device& device, int order,
                                      const std::vector<Eigen::Vector3f>& directions,
                                      std::size_t max_directions_per_launch) {
  check_order(order);
  const std::size_t n2 = static_cast<std::size_t>(PRT_SH_NUM_COEFFS(order));
  std::vector<float> out(directions.size() * n2);
  if (directions.empty()) return out;

  // Correctly rounded division and sqrt make the kernel round like the twin; devices that lack
  // them (allowed by OpenCL 1.2: 2.5 ulp division, 3 ulp sqrt) differ by a few ulp.
  const std::string options = device.info().fp32_correctly_rounded_divide_sqrt
                                  ? "-cl-fp32-correctly-rounded-divide-sqrt"
                                  : "";
  ::cl::Program program = device.build("sh_eval.cl", options);
  ::cl::Kernel kernel =
      cl::checked("creating kernel sh_eval", [&] { return ::cl::Kernel(program, "sh_eval"); });

  const std::size_t row_bytes = n2 * sizeof(float);
  const std::size_t max_bytes = std::min<std::uint64_t>(device.info().max_alloc, kMaxLaunchBytes);
  std::size_t chunk = std::max<std::size_t>(1, max_bytes / row_bytes);
  if (max_directions_per_launch > 0) chunk = std::min(chunk, max_directions_per_launch);
  chunk = std::min(chunk, directions.size());

  ::cl::CommandQueue& queue = device.queue();
  // Buffers sized for one full launch, reused by every launch.
  ::cl::Buffer in = cl::checked("sh_eval input buffer", [&] {
    return ::cl::Buffer(device.context(), CL_MEM_READ_ONLY, chunk * sizeof(Eigen::Vector3f));
  });
  ::cl::Buffer result = cl::checked("sh_eval output buffer", [&] {
    return ::cl::Buffer(device.context(), CL_MEM_WRITE_ONLY, chunk * row_bytes);
  });
  for (std::size_t first = 0; first < directions.size(); first += chunk) {
    const std::size_t count = std::min(chunk, directions.size() - first);
    cl::checked("sh_eval launch of " + std::to_string(count) + " directions at order " +
                    std::to_string(order) + " on '" + device.info().name + "'",
                [&] {
                  queue.enqueueWriteBuffer(in, CL_TRUE, 0, count * sizeof(Eigen::Vector3f),
                                           directions[first].data());
                  kernel.setArg(0, in);
                  kernel.setArg(1, static_cast<cl_int>(count));
                  kernel.setArg(2, static_cast<cl_int>(order));
                  kernel.setArg(3, result);
                  queue.enqueueNDRangeKernel(kernel, ::cl::NullRange, ::cl::NDRange(count),
                                             ::cl::NullRange);
                  // Blocking read: also completes the write and the kernel (in-order queue).
                  queue.enqueueReadBuffer(result, CL_TRUE, 0, count * row_bytes,
                                          out.data() + first * n2);
                });
  }
  return out;
}

}  // namespace prt
