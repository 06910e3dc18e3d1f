#include "host/cl/dipole_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <random>

#include "host/bake/subsurface.h"
#include "host/core/error.h"
#include "host/mesh/mesh_gen.h"

namespace prt {
namespace {

const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "basic pthread", 1) == 0; }();

// PRT_EXP against std::exp: the reduction and the polynomial are good to a few float ulp.
constexpr double kExpRelTol = 4 * 5.96e-8;

TEST(DipoleKernel, ExpMatchesStdExp) {
  double worst = 0;
  for (int i = 0; i <= 200000; ++i) {
    const float x = -87.0f * static_cast<float>(i) / 200000.0f;
    const double want = std::exp(static_cast<double>(x));
    const double got = dipole_exp(x);
    worst = std::max(worst, std::abs(got - want) / want);
  }
  std::cout << "[ measure  ] PRT_EXP vs exp on [-87, 0]: max relative error " << worst << "\n";
  EXPECT_LE(worst, kExpRelTol);
  EXPECT_EQ(dipole_exp(0.0f), 1.0f);
  EXPECT_EQ(dipole_exp(-100.0f), 0.0f);
  EXPECT_NEAR(dipole_exp(5.0f), std::exp(5.0), kExpRelTol * std::exp(5.0));
}

// A sphere with random irradiance vectors, the medium's scale a few edges.
DipoleScene random_scene(int in_channels, int coeffs, const DipoleTreeOptions& tree = {}) {
  const Mesh sphere = make_sphere(3);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<float> irr(sphere.positions.size() * static_cast<std::size_t>(in_channels * coeffs));
  for (float& x : irr) x = u(rng);
  Medium m;
  m.sigma_s = Eigen::Vector3d(8, 10, 12);
  m.sigma_a = Eigen::Vector3d(0.5, 1, 4);
  return make_dipole_scene(sphere, m, irr, in_channels, coeffs, tree);
}

std::vector<cl::Device> all_devices() {
  std::vector<cl::Device> devices;
  for (const auto& info : cl::list_devices()) devices.emplace_back(info);
  return devices;
}

TEST(DipoleKernel, KernelMatchesTwinBitForBitOnEveryDevice) {
  ASSERT_TRUE(kPoclDevicesSet);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  for (int in : {1, 3}) {
    const DipoleScene s = random_scene(in, 9);
    const std::vector<float> twin = dipole_gather_twin(s, 0, s.vertices());
    for (auto& device : devices) {
      if (!device.info().fp32_correctly_rounded_divide_sqrt) continue;
      const std::vector<float> got = dipole_gather_device(device, s, 0, s.vertices());
      ASSERT_EQ(got.size(), twin.size());
      std::size_t differ = 0;
      for (std::size_t i = 0; i < got.size(); ++i) differ += got[i] != twin[i];
      EXPECT_EQ(differ, 0u) << device.info().name << ", " << in << " channels";
    }
  }
}

TEST(DipoleKernel, LaunchSplitsAndRangesGiveTheSameResult) {
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty());
  const DipoleScene s = random_scene(3, 4);
  const std::vector<float> whole = dipole_gather_device(devices[0], s, 0, s.vertices());
  EXPECT_EQ(dipole_gather_device(devices[0], s, 0, s.vertices(), 97), whole);
  const std::vector<float> part = dipole_gather_twin(s, 100, 50);
  EXPECT_EQ(part, std::vector<float>(whole.begin() + 100 * 12, whole.begin() + 150 * 12));
  EXPECT_TRUE(dipole_gather_device(devices[0], s, 5, 0).empty());
  EXPECT_THROW(dipole_gather_twin(s, s.vertices(), 1), InternalError);
}

TEST(DipoleKernel, BrokenScenesAreInternalErrors) {
  DipoleScene s = random_scene(1, 4);
  DipoleScene bad = s;
  bad.node_link[0] = 0;  // a node that skips to itself would loop
  EXPECT_THROW(check_dipole_scene(bad), InternalError);
  bad = s;
  bad.theta2 = 1.0f;  // a node could then contain the vertex it is added for
  EXPECT_THROW(check_dipole_scene(bad), InternalError);
  bad = s;
  bad.irradiance.pop_back();
  EXPECT_THROW(check_dipole_scene(bad), InternalError);
  EXPECT_NO_THROW(check_dipole_scene(s));
}

}  // namespace
}  // namespace prt
