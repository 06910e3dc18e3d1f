// Tests for host/cl/sh_kernel.h: the sh_eval kernel against its CPU twin (every device), the twin
// against the double-precision reference prt::sh::evaluate and closed forms, and two devices
// against each other.
//
// A machine without an OpenCL device FAILS the device tests (CI runs PoCL; no skips).
#include "host/cl/sh_kernel.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <cstdlib>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include "host/core/sh.h"
#include "kernels/prt_shared.h"

namespace {

// PoCL reads POCL_DEVICES once, at the first OpenCL call, so it is set in a static initialiser
// (before main) to get two devices ("basic" and "pthread") for the two-device test. Other
// platforms ignore it.
const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "basic pthread", 1) == 0; }();

// Float rounding budget of the recurrence, absolute, per coefficient, for bands < order:
// order^2 * 2^-24 (2^-24: the unit roundoff of float). Why order^2: the forward three-term
// recurrence in l is neutrally stable, so the ~1 ulp rounded into each of its up to `order` steps
// is carried along rather than damped, and near the poles, where a z N_{l-1} and b N_{l-2} nearly
// cancel, each carried error is amplified by up to ~order; the complex power (x + i y)^m adds ~m
// ulp. Measured (twin vs prt::sh::evaluate in double at the same float point, 20000 random
// directions): 1.5e-8 at order 1, 2.7e-7 at 4, 1.8e-6 at 10, 1.8e-5 at 31, 1.9e-5 at 32, which is
// 3 to 4 times below this bound at every order.
double float_rounding_budget(int order) { return double(order) * order * 0x1p-24; }

// Twin (float) vs prt::sh::evaluate (double, error < 1e-13, host/core/sh.h): the twin's own rounding.
double twin_vs_double_tol(int order) { return float_rounding_budget(order); }

// Kernel vs twin. The two run the same float operations in the same order, with contraction off
// and correctly rounded division and sqrt (sh_eval.cl), so a conforming device matches bit for
// bit: PoCL measures 0 at every order. A device without correctly rounded division and sqrt
// (OpenCL 1.2 allows 2.5 and 3 ulp) perturbs the recurrence factors by a few ulp, which travel
// through the recurrence like rounding errors do: the same budget bounds that.
double kernel_vs_twin_tol(int order) { return float_rounding_budget(order); }

// Two devices running the same kernel on the same input: each is within kernel_vs_twin_tol of
// the twin, and in practice (PoCL's two drivers share one compiler) they agree exactly; the bound
// is the same budget.
double device_vs_device_tol(int order) { return float_rounding_budget(order); }

const int kOrders[] = {1, 4, 10, 31, PRT_MAX_SH_ORDER};

// Poles, axes, diagonals, points close to the poles (where sin theta underflows the complex
// power quickly) and many uniform random directions (fixed seed: reproducible).
std::vector<Eigen::Vector3f> test_directions() {
  std::vector<Eigen::Vector3f> dirs = {
      {0, 0, 1},       {0, 0, -1},       {1, 0, 0},     {-1, 0, 0},      {0, 1, 0},
      {0, -1, 0},      {1, 1, 0},        {1, -1, 0},    {1, 0, 1},       {0, 1, -1},
      {1, 1, 1},       {-1, -1, -1},     {1e-4f, 0, 1}, {0, -1e-4f, -1}, {3e-7f, 2e-7f, 1},
      {0.6f, 0.8f, 0}, {-0.8f, 0.6f, 0},
  };
  std::mt19937 rng(20030727);  // any fixed seed (SIGGRAPH 2003's opening day)
  std::normal_distribution<float> normal;
  for (int i = 0; i < 2000; ++i) dirs.emplace_back(normal(rng), normal(rng), normal(rng));
  for (auto& d : dirs) d.normalize();
  return dirs;
}

std::vector<prt::cl::Device> all_devices() {
  std::vector<prt::cl::Device> devices;
  for (const auto& info : prt::cl::list_devices()) devices.emplace_back(info);
  return devices;
}

// Maximum absolute difference, and where it is.
struct MaxDiff {
  double value = 0;
  std::size_t at = 0;
};
MaxDiff max_diff(const std::vector<float>& a, const std::vector<float>& b) {
  MaxDiff m;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const double d = std::abs(double(a[i]) - double(b[i]));
    if (!(d <= m.value)) m = {d, i};  // also catches NaN
  }
  return m;
}

TEST(ShKernel, OrderOutOfRangeThrows) {
  const std::vector<Eigen::Vector3f> dirs = {{0, 0, 1}};
  EXPECT_THROW(prt::evaluate_sh_twin(0, dirs), std::invalid_argument);
  EXPECT_THROW(prt::evaluate_sh_twin(PRT_MAX_SH_ORDER + 1, dirs), std::invalid_argument);
}

TEST(ShKernel, TwinEmptyInputGivesEmptyOutput) {
  EXPECT_TRUE(prt::evaluate_sh_twin(5, {}).empty());
}

TEST(ShKernel, TwinMatchesClosedFormsOfTheConvention) {
  // host/core/sh.h: no Condon-Shortley phase, band 1 = sqrt(3/(4 pi)) (y, z, x). Closed forms of bands
  // 0..2 (e.g. Sloan, "Stupid SH Tricks", appendix, with the phase removed).
  const double pi = std::numbers::pi;
  const Eigen::Vector3f s = Eigen::Vector3f(0.3f, -0.5f, 0.7f).normalized();
  const double x = s.x(), y = s.y(), z = s.z();
  const std::vector<float> v = prt::evaluate_sh_twin(3, {s});
  const double expected[9] = {
      0.5 * std::sqrt(1 / pi),
      std::sqrt(3 / (4 * pi)) * y,
      std::sqrt(3 / (4 * pi)) * z,
      std::sqrt(3 / (4 * pi)) * x,
      0.5 * std::sqrt(15 / pi) * x * y,
      0.5 * std::sqrt(15 / pi) * y * z,
      0.25 * std::sqrt(5 / pi) * (3 * z * z - 1),
      0.5 * std::sqrt(15 / pi) * x * z,
      0.25 * std::sqrt(15 / pi) * (x * x - y * y),
  };
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(v[i], expected[i], twin_vs_double_tol(3)) << i;
}

TEST(ShKernel, TwinMatchesDoubleReference) {
  const auto dirs = test_directions();
  for (int order : kOrders) {
    const std::vector<float> twin = prt::evaluate_sh_twin(order, dirs);
    const int n2 = order * order;
    std::vector<double> ref(static_cast<std::size_t>(n2));
    double worst = 0;
    for (std::size_t d = 0; d < dirs.size(); ++d) {
      prt::sh::evaluate(order, dirs[d].cast<double>(), ref.data());
      for (int i = 0; i < n2; ++i) {
        const double diff = std::abs(twin[d * n2 + i] - ref[i]);
        worst = std::max(worst, diff);
        ASSERT_LE(diff, twin_vs_double_tol(order))
            << "order " << order << ", direction " << d << " (" << dirs[d].transpose()
            << "), coefficient " << i << " (band " << prt::sh::band_of(i) << ")";
      }
    }
    std::cout << "[ measure  ] twin vs double, order " << order << ": max |diff| " << worst
              << " (bound " << twin_vs_double_tol(order) << ")\n";
  }
}

TEST(ShKernel, KernelMatchesTwinOnEveryDevice) {
  ASSERT_TRUE(kPoclDevicesSet);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  const auto dirs = test_directions();
  for (auto& device : devices) {
    for (int order : kOrders) {
      const std::vector<float> twin = prt::evaluate_sh_twin(order, dirs);
      const std::vector<float> gpu = prt::evaluate_sh_device(device, order, dirs);
      ASSERT_EQ(gpu.size(), twin.size());
      const MaxDiff m = max_diff(gpu, twin);
      const std::size_t n2 = static_cast<std::size_t>(order * order);
      EXPECT_LE(m.value, kernel_vs_twin_tol(order))
          << device.info().name << ", order " << order << ": direction " << m.at / n2
          << ", coefficient " << m.at % n2 << ": device " << gpu[m.at] << ", twin " << twin[m.at];
      std::cout << "[ measure  ] " << device.info().name << " vs twin, order " << order
                << ": max |diff| " << m.value << "\n";
    }
  }
}

TEST(ShKernel, SplitLaunchesGiveTheSameResult) {
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  const auto dirs = test_directions();
  const int order = 6;
  const std::vector<float> whole = prt::evaluate_sh_device(devices[0], order, dirs);
  // 7 directions per launch: many launches and a partial last one (2017 = 288 * 7 + 1).
  const std::vector<float> split = prt::evaluate_sh_device(devices[0], order, dirs, 7);
  EXPECT_EQ(whole, split);
  EXPECT_TRUE(prt::evaluate_sh_device(devices[0], order, {}).empty());
  EXPECT_THROW(prt::evaluate_sh_device(devices[0], 0, dirs), std::invalid_argument);
}

TEST(ShKernel, TwoDevicesAgree) {
  auto devices = all_devices();
  ASSERT_GE(devices.size(), 2u)
      << "needs two OpenCL devices; with PoCL, POCL_DEVICES=\"basic pthread\" (set by this test)";
  const auto dirs = test_directions();
  for (int order : {10, 31}) {
    const std::vector<float> a = prt::evaluate_sh_device(devices[0], order, dirs);
    const std::vector<float> b = prt::evaluate_sh_device(devices[1], order, dirs);
    const MaxDiff m = max_diff(a, b);
    EXPECT_LE(m.value, device_vs_device_tol(order))
        << devices[0].info().name << " vs " << devices[1].info().name << ", order " << order;
  }
}

}  // namespace
