#include "host/cl/dipole_kernel.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "host/core/error.h"

#include "host/cl/twin_rounding.h"

namespace prt {
namespace {

constexpr std::size_t kDefaultChunk = 16384;

float host_sqrt(float x) { return std::sqrt(x); }
float host_rint(float x) { return std::rint(x); }
float host_ldexp(float x, int e) { return std::ldexp(x, e); }

// dipole.cl's dipole_add.
void dipole_add(float* o, float d2, float scale, const float* v, int coeffs, int in_channels,
                const float* ch) {
  for (int c = 0; c < 3; ++c) {
    float w;
    PRT_DIPOLE_PROFILE(d2, ch[PRT_DIPOLE_CHANNEL_FLOATS * c], ch[PRT_DIPOLE_CHANNEL_FLOATS * c + 1],
                       ch[PRT_DIPOLE_CHANNEL_FLOATS * c + 2],
                       ch[PRT_DIPOLE_CHANNEL_FLOATS * c + 3], w, host_sqrt, host_rint,
                       host_ldexp);
    w = w * scale;
    const float* vc = v + (in_channels == 1 ? 0 : c) * coeffs;
    float* oc = o + c * coeffs;
    for (int i = 0; i < coeffs; ++i) oc[i] = oc[i] + w * vc[i];
  }
}

void check_range(std::size_t first, std::size_t count, const DipoleScene& s) {
  if (first > s.vertices() || count > s.vertices() - first)
    throw InternalError("dipole gather: vertices [" + std::to_string(first) + ", " +
                        std::to_string(first + count) + ") outside the scene's " +
                        std::to_string(s.vertices()));
}

}  // namespace

float dipole_exp(float x) {
  float out;
  PRT_EXP(x, out, host_rint, host_ldexp);
  return out;
}

void check_dipole_scene(const DipoleScene& s) {
  const auto fail = [](const std::string& what) {
    throw InternalError("dipole gather: " + what);
  };
  if (s.coeffs < 1) fail("no coefficients");
  if (s.in_channels != 1 && s.in_channels != 3) fail("in_channels must be 1 or 3");
  const std::size_t V = s.vertices(), N = s.nodes();
  const std::size_t width = static_cast<std::size_t>(s.in_channels * s.coeffs);
  if (s.points.size() != 4 * V || s.irradiance.size() != V * width ||
      s.self_weight.size() != 3 * V || s.node_geom.size() != 4 * N || s.node_link.size() != 2 * N)
    fail("array sizes disagree");
  if (s.aggregates.size() % width != 0) fail("aggregates are not whole vectors");
  const std::int64_t aggregates = static_cast<std::int64_t>(s.aggregates.size() / width);
  for (std::size_t n = 0; n < N; ++n) {
    const std::int64_t skip = s.node_link[2 * n], item = s.node_link[2 * n + 1];
    if (skip <= static_cast<std::int64_t>(n) || skip > static_cast<std::int64_t>(N))
      fail("node " + std::to_string(n) + " skips to " + std::to_string(skip));
    if (item >= static_cast<std::int64_t>(V) || (item < 0 && -1 - item >= aggregates))
      fail("node " + std::to_string(n) + " names item " + std::to_string(item));
  }
  if (!(s.theta2 >= 0 && s.theta2 < 1)) fail("theta2 must be in [0, 1)");
}

std::vector<float> dipole_gather_twin(const DipoleScene& s, std::size_t first,
                                      std::size_t count) {
  check_dipole_scene(s);
  check_range(first, count, s);
  const int coeffs = s.coeffs, in = s.in_channels;
  const std::size_t width = static_cast<std::size_t>(in * coeffs);
  const int nodes = static_cast<int>(s.nodes());
  std::vector<float> out(count * 3 * static_cast<std::size_t>(coeffs));
  const float cutoff2 = s.cutoff * s.cutoff;
  for (std::size_t g = 0; g < count; ++g) {
    const int p = static_cast<int>(first + g);
    float* o = out.data() + g * 3 * static_cast<std::size_t>(coeffs);
    const float* tp = s.irradiance.data() + static_cast<std::size_t>(p) * width;
    for (int c = 0; c < 3; ++c) {
      const float w = s.self_weight[3 * static_cast<std::size_t>(p) + static_cast<std::size_t>(c)];
      const float* vc = tp + (in == 1 ? 0 : c) * coeffs;
      for (int i = 0; i < coeffs; ++i) o[c * coeffs + i] = w * vc[i];
    }
    const float* q = s.points.data() + 4 * static_cast<std::size_t>(p);
    int n = 0;
    while (n < nodes) {
      const float* geo = s.node_geom.data() + 4 * static_cast<std::size_t>(n);
      const std::int32_t skip = s.node_link[2 * static_cast<std::size_t>(n)];
      const std::int32_t item = s.node_link[2 * static_cast<std::size_t>(n) + 1];
      const float dx = geo[0] - q[0], dy = geo[1] - q[1], dz = geo[2] - q[2];
      const float d2 = dx * dx + dy * dy + dz * dz;
      if (item >= 0) {
        if (item != p && d2 <= cutoff2)
          dipole_add(o, d2, s.points[4 * static_cast<std::size_t>(item) + 3],
                     s.irradiance.data() + static_cast<std::size_t>(item) * width, coeffs, in,
                     s.channel);
        n = n + 1;
        continue;
      }
      const float rad = geo[3];
      if (rad * rad < s.theta2 * d2 && rad < s.size_limit) {
        dipole_add(o, d2, 1.0f, s.aggregates.data() + static_cast<std::size_t>(-1 - item) * width,
                   coeffs, in, s.channel);
        n = skip;
        continue;
      }
      const float reach = s.cutoff + rad;
      n = d2 > reach * reach ? skip : n + 1;
    }
  }
  return out;
}

std::vector<float> dipole_gather_device(cl::Device& device, const DipoleScene& s,
                                        std::size_t first, std::size_t count, std::size_t chunk) {
  check_dipole_scene(s);
  check_range(first, count, s);
  const std::size_t row = 3 * static_cast<std::size_t>(s.coeffs);
  std::vector<float> out(count * row);
  if (count == 0) return out;
  if (chunk == 0) chunk = kDefaultChunk;
  chunk = std::min(chunk, count);
  const std::string options = device.info().fp32_correctly_rounded_divide_sqrt
                                  ? "-cl-fp32-correctly-rounded-divide-sqrt"
                                  : "";
  ::cl::Program program = device.build("dipole.cl", options);
  ::cl::Kernel kernel = cl::checked("creating kernel dipole_gather",
                                    [&] { return ::cl::Kernel(program, "dipole_gather"); });
  ::cl::Context& ctx = device.context();
  // Zero-sized buffers are invalid in OpenCL: an empty array uploads one padding element.
  const auto upload = [&](const char* what, const void* data, std::size_t bytes) {
    return cl::checked(std::string("dipole_gather ") + what + " buffer", [&] {
      static const float pad[4] = {};
      return ::cl::Buffer(ctx, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes ? bytes : sizeof pad,
                          const_cast<void*>(bytes ? data : pad));
    });
  };
  ::cl::Buffer points = upload("points", s.points.data(), s.points.size() * sizeof(float));
  ::cl::Buffer irr = upload("irradiance", s.irradiance.data(), s.irradiance.size() * sizeof(float));
  ::cl::Buffer self = upload("self", s.self_weight.data(), s.self_weight.size() * sizeof(float));
  ::cl::Buffer geom = upload("node", s.node_geom.data(), s.node_geom.size() * sizeof(float));
  ::cl::Buffer link = upload("link", s.node_link.data(), s.node_link.size() * sizeof(std::int32_t));
  ::cl::Buffer agg = upload("aggregate", s.aggregates.data(), s.aggregates.size() * sizeof(float));
  ::cl::Buffer ch = upload("channel", s.channel, sizeof s.channel);
  ::cl::Buffer result = cl::checked("dipole_gather output buffer", [&] {
    return ::cl::Buffer(ctx, CL_MEM_WRITE_ONLY, chunk * row * sizeof(float));
  });
  ::cl::CommandQueue& queue = device.queue();
  for (std::size_t b = 0; b < count; b += chunk) {
    const std::size_t n = std::min(chunk, count - b);
    cl::checked("dipole_gather launch of " + std::to_string(n) + " vertices on '" +
                    device.info().name + "'",
                [&] {
                  int a = 0;
                  kernel.setArg(a++, static_cast<cl_int>(first + b));
                  kernel.setArg(a++, static_cast<cl_int>(n));
                  kernel.setArg(a++, static_cast<cl_int>(s.nodes()));
                  kernel.setArg(a++, static_cast<cl_int>(s.coeffs));
                  kernel.setArg(a++, static_cast<cl_int>(s.in_channels));
                  kernel.setArg(a++, points);
                  kernel.setArg(a++, irr);
                  kernel.setArg(a++, self);
                  kernel.setArg(a++, geom);
                  kernel.setArg(a++, link);
                  kernel.setArg(a++, agg);
                  kernel.setArg(a++, ch);
                  kernel.setArg(a++, s.theta2);
                  kernel.setArg(a++, s.size_limit);
                  kernel.setArg(a++, s.cutoff);
                  kernel.setArg(a++, result);
                  queue.enqueueNDRangeKernel(kernel, ::cl::NullRange, ::cl::NDRange(n),
                                             ::cl::NullRange);
                  queue.enqueueReadBuffer(result, CL_TRUE, 0, n * row * sizeof(float),
                                          out.data() + b * row);
                });
  }
  return out;
}

}  // namespace prt
