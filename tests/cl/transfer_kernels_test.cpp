// Tests for host/cl/transfer_kernels.h: each kernel of kernels/transfer.cl against its CPU twin on
// every device (bit for bit), each twin against a straightforward double-precision computation
// (within a rigorous float rounding bound), rotate_sh against prt::sh::Rotation, gather_hits
// against a hand-computed case, glossy_gather against its twin and a double-precision reference,
// two devices against each other, argument checks, and timings; the double accumulation mode
// (kernel against twin bit for bit, accuracy at 10^6 samples against float mode, option parsing,
// double support on PoCL, timing).
//
// A machine without an OpenCL device FAILS the device tests (CI runs PoCL; no skips).
#include "host/cl/transfer_kernels.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/core/sh_rotation.h"
#include "kernels/prt_shared.h"

namespace {

// PoCL reads POCL_DEVICES once, at the first OpenCL call, so it is set in a static initialiser
// (before main and any OpenCL call) to get two devices ("basic" and "pthread") for the
// two-device test. Other platforms ignore it.
const bool kPoclDevicesSet = [] { return setenv("POCL_DEVICES", "basic pthread", 1) == 0; }();

constexpr double kPi = std::numbers::pi;

// ---- Tolerances ----

// Unit roundoff of float, 2^-24.
constexpr double kFloatU = 0x1p-24;

// Higham's gamma_n = n u / (1 - n u) ("Accuracy and Stability of Numerical Algorithms", 2nd ed.,
// section 3.1): n roundings of relative error <= u each compound to at most gamma_n. Recursive
// summation of n terms, each a product of p roundings, has |error| <= gamma_{n-1+p} sum |terms|
// (section 4.2 there). The twins' results are checked against that rigorous bound; a wrong index
// or sign changes a result by a sizeable fraction of sum |terms|, far above it.
double gamma_n(std::size_t n) {
  const double nu = static_cast<double>(n) * kFloatU;
  return nu / (1.0 - nu);
}

// Kernel vs twin: identical float operations in identical order with contraction off (header
// comments of transfer.cl), so a conforming device agrees to the bit; tests compare the bits
// (memcmp). project_visibility, gather_hits and glossy_gather use only +, * and comparisons,
// which OpenCL rounds correctly on every device; rotate_sh also divides and takes square roots, correctly rounded only with
// -cl-fp32-correctly-rounded-divide-sqrt (the host passes it when supported; PoCL does). Test
// data has no subnormal values, which a device may flush.
//
// rotate_sh on a device without correctly rounded division and sqrt (OpenCL 1.2 allows 2.5 and
// 3 ulp): the Euler factors move by a few ulp, which moves the result as rounding does;
// kRotateUlpsPerOrder below then bounds the difference.
bool needs_exact_rotate(const prt::cl::Device& d) {
  return d.info().fp32_correctly_rounded_divide_sqrt;
}

// Twin rotate_sh vs prt::sh::Rotation (double) applied to the same float input, per
// coefficient, relative to the vector's 2-norm: kRotateUlpsPerOrder * order * u * |c|.
// Why linear in order: an error delta in an Euler angle (~4 ulp: the quaternion's sqrt and
// divisions, the normalisations) moves band l by up to l * delta * |c_l| (the generator of
// rotations has norm l in band l); the complex powers e^{imt} pick up ~1 ulp per step m <= l;
// each band product sums 2l+1 terms of a unit-norm row, ~(2l+1) u |c_l| by the bound above;
// and the float input matrix deviates from its polar factor (what Rotation uses) by ~1 ulp, a
// rotation error of the same kind. Measured (random and singular rotations, tests below): at
// most 1.6 (order 3), 1.0 (order 5), 0.8 (order 10) times order u |c|; 8 leaves a 5x margin,
// while a wrong sign or angle anywhere gives errors of order |c| (~10^5 times the bound).
constexpr double kRotateUlpsPerOrder = 8.0;
double rotate_float_tol(int order, double norm) {
  return kRotateUlpsPerOrder * order * kFloatU * norm;
}

// The decomposition in double vs Rotation in double: both are ~1e-15 accurate per operation;
// measured 5e-14 at most over orders up to 32. 1e-12 as in tests/core/sh_rotation_test.cpp; a wrong
// factor or angle gives errors of order 0.1.
constexpr double kDecompositionTolerance = 1e-12;

// ---- Helpers ----

std::vector<prt::cl::Device> all_devices() {
  std::vector<prt::cl::Device> devices;
  for (const auto& info : prt::cl::list_devices()) devices.emplace_back(info);
  return devices;
}

// The device with the most compute units (PoCL's "pthread", multi-threaded) for timings.
prt::cl::Device& fastest(std::vector<prt::cl::Device>& devices) {
  return *std::max_element(devices.begin(), devices.end(), [](const auto& a, const auto& b) {
    return a.info().compute_units < b.info().compute_units;
  });
}

bool same_bits(const std::vector<float>& a, const std::vector<float>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(float)) == 0;
}

// First index where a and b differ in bits, or a.size().
std::size_t first_difference(const std::vector<float>& a, const std::vector<float>& b) {
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(&a[i], &b[i], sizeof(float)) != 0) return i;
  return a.size();
}

// Tables with entries of both signs and magnitudes 0.01 .. 1 (no subnormals), fixed seed.
prt::ProjectionTables random_tables(int samples, int cols, int rows, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> mag(0.01f, 1.0f);
  std::bernoulli_distribution neg(0.5);
  auto value = [&] { return neg(rng) ? -mag(rng) : mag(rng); };
  prt::ProjectionTables t;
  t.samples = samples;
  t.cols = cols;
  t.rows = rows;
  t.y.resize(static_cast<std::size_t>(samples) * cols);
  t.z.resize(static_cast<std::size_t>(samples) * rows);
  for (float& x : t.y) x = value();
  for (float& x : t.z) x = value();
  return t;
}

// Visibility with probability `p` per sample (0 and 1 give all-blocked and all-visible).
std::vector<std::uint8_t> random_visibility(std::size_t vertices, int samples, double p,
                                            std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution visible(p);
  std::vector<std::uint8_t> vis(vertices * static_cast<std::size_t>(samples));
  for (auto& b : vis) b = visible(rng) ? 1 : 0;
  return vis;
}

std::size_t out_floats(const prt::ProjectionTables& t, std::size_t vertices) {
  return vertices * static_cast<std::size_t>(std::max(t.rows, 1)) * t.cols;
}

// Straightforward double computation of the projection, and the Higham bound of each element.
void project_double(const prt::ProjectionTables& t, const std::vector<std::uint8_t>& vis,
                    std::size_t vertices, std::vector<double>& ref, std::vector<double>& bound) {
  const int rows = std::max(t.rows, 1);
  ref.assign(out_floats(t, vertices), 0.0);
  bound.assign(ref.size(), 0.0);
  const std::size_t s = static_cast<std::size_t>(t.samples);
  // Terms per element: S; roundings per term: 1 ((vis * z) is exact for vis in {0, 1}) or 0.
  const double g = gamma_n(s + 1);
  for (std::size_t v = 0; v < vertices; ++v) {
    for (int i = 0; i < rows; ++i) {
      for (int j = 0; j < t.cols; ++j) {
        double sum = 0, abs_sum = 0;
        for (std::size_t k = 0; k < s; ++k) {
          const double zi = t.rows > 0 ? double(t.z[k * t.rows + i]) : 1.0;
          const double term = double(vis[v * s + k]) * zi * double(t.y[k * t.cols + j]);
          sum += term;
          abs_sum += std::abs(term);
        }
        const std::size_t at = (v * rows + i) * t.cols + j;
        ref[at] = sum;
        bound[at] = g * abs_sum;
      }
    }
  }
}

Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  // A normalised 4D Gaussian is a uniform unit quaternion, hence a uniform rotation.
  return Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng))
      .normalized()
      .toRotationMatrix();
}

Eigen::Matrix3d rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}
Eigen::Matrix3d ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d about(const Eigen::Vector3d& axis, double a) {
  return Eigen::AngleAxisd(a, axis.normalized()).toRotationMatrix();
}

// Rotations at and near the Euler singularities (b = 0: a z-rotation; b = pi: a half turn
// about a horizontal axis), half turns (where Shepperd's method leaves the trace branch), the
// identity, and random ones.
std::vector<Eigen::Matrix3d> test_rotations() {
  std::vector<Eigen::Matrix3d> r = {
      Eigen::Matrix3d::Identity(),
      rz(0.3),
      rz(kPi),
      rz(-kPi / 2),
      ry(kPi),
      about({1, 0, 0}, kPi),
      about({1, 1, 0}, kPi),
      about({1, 1, 1}, kPi),
      about({0, 1, 1}, kPi),
      about({1, 0, 0}, kPi / 2),
      about({0, 1, 0}, -kPi / 2),
      about({0.3, -0.2, 0.9}, 2.5),
  };
  for (double b : {1e-7, 1e-5, 1e-3, kPi - 1e-3, kPi - 1e-5, kPi - 1e-7})
    r.push_back(rz(0.7) * ry(b) * rz(-2.1));
  for (double b : {1e-6, kPi - 1e-6}) r.push_back(rz(2.9) * ry(b) * rz(2.9));
  std::mt19937 rng(1998);  // any fixed seed (the Ivanic-Ruedenberg erratum's year)
  for (int i = 0; i < 40; ++i) r.push_back(random_rotation(rng));
  return r;
}

std::vector<float> to_row_major_float(const std::vector<Eigen::Matrix3d>& rs) {
  std::vector<float> out;
  for (const auto& m : rs)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) out.push_back(static_cast<float>(m(i, j)));
  return out;
}

Eigen::Matrix3d from_row_major(const float* r) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = r[3 * i + j];
  return m;
}

std::vector<float> random_floats(std::size_t n, std::uint32_t seed, float lo = -1.0f,
                                 float hi = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> d(lo, hi);
  std::vector<float> out(n);
  for (float& x : out) x = d(rng);
  return out;
}

// ---- project_visibility ----

const int kSampleCounts[] = {1, 7, 1024};

struct Shape {
  int cols;
  int rows;  // 0: vectors
};
const Shape kShapes[] = {{1, 0}, {25, 0}, {100, 0}, {25, 25}, {25, 9}, {36, 16}};

std::string describe(const Shape& s, int samples) {
  return (s.rows == 0 ? "vectors N_l=" + std::to_string(s.cols)
                      : "matrices " + std::to_string(s.rows) + "x" + std::to_string(s.cols)) +
         ", S=" + std::to_string(samples);
}

TEST(ProjectVisibility, TablesAreValidated) {
  prt::ProjectionTables t = random_tables(4, 3, 0, 1);
  float out[3];
  std::uint8_t vis[4] = {1, 1, 1, 1};
  t.cols = 0;
  EXPECT_THROW(prt::project_visibility_twin(t, vis, 1, out), std::invalid_argument);
  t = random_tables(4, 3, 0, 1);
  t.y.pop_back();
  EXPECT_THROW(prt::project_visibility_twin(t, vis, 1, out), std::invalid_argument);
  t = random_tables(4, 3, 2, 1);
  t.z.push_back(0.0f);
  EXPECT_THROW(prt::project_visibility_twin(t, vis, 1, out), std::invalid_argument);
  t = random_tables(4, 3, 2, 1);
  t.y[5] = std::numeric_limits<float>::infinity();
  EXPECT_THROW(prt::project_visibility_twin(t, vis, 1, out), std::invalid_argument);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  EXPECT_THROW(prt::TransferKernels(devices[0], t), std::invalid_argument);
}

TEST(ProjectVisibility, TwinMatchesDoubleReference) {
  for (const Shape& shape : kShapes) {
    for (int samples : kSampleCounts) {
      const auto t = random_tables(samples, shape.cols, shape.rows, 7);
      const std::size_t vertices = 5;
      const auto vis = random_visibility(vertices, samples, 0.6, 11);
      std::vector<float> out(out_floats(t, vertices), -1.0f);
      prt::project_visibility_twin(t, vis.data(), vertices, out.data());
      std::vector<double> ref, bound;
      project_double(t, vis, vertices, ref, bound);
      double worst = 0;  // in units of the bound
      for (std::size_t i = 0; i < out.size(); ++i) {
        const double err = std::abs(double(out[i]) - ref[i]);
        ASSERT_LE(err, bound[i]) << describe(shape, samples) << ", element " << i << ": twin "
                                 << out[i] << ", double " << ref[i];
        if (bound[i] > 0) worst = std::max(worst, err / bound[i]);
      }
      if (samples == 1024)
        std::cout << "[ measure  ] twin vs double, " << describe(shape, samples) << ": max error "
                  << worst << " of the Higham bound\n";
    }
  }
}

TEST(ProjectVisibility, TwinHandChecked) {
  // Two samples, two coefficients, one 1x2 matrix: sums of exactly representable values.
  prt::ProjectionTables t;
  t.samples = 3;
  t.cols = 2;
  t.y = {1.0f, 2.0f, 0.5f, -4.0f, 8.0f, 16.0f};
  const std::uint8_t vis[6] = {1, 0, 1, 0, 1, 1};  // vertex 0: samples 0, 2; vertex 1: 1, 2
  std::vector<float> out(4);
  prt::project_visibility_twin(t, vis, 2, out.data());
  EXPECT_EQ(out, (std::vector<float>{9.0f, 18.0f, 8.5f, 12.0f}));
  t.rows = 1;
  t.z = {2.0f, -1.0f, 0.25f};
  prt::project_visibility_twin(t, vis, 2, out.data());
  // vertex 0: 2 * (1, 2) + 0.25 * (8, 16); vertex 1: -1 * (0.5, -4) + 0.25 * (8, 16).
  EXPECT_EQ(out, (std::vector<float>{4.0f, 8.0f, 1.5f, 8.0f}));
}

TEST(ProjectVisibility, DegenerateInputs) {
  // S = 0: every sum is empty, zeros. V = 0: nothing written.
  const auto t0 = random_tables(0, 25, 9, 3);
  std::vector<float> out(out_floats(t0, 3), -1.0f);
  prt::project_visibility_twin(t0, nullptr, 3, out.data());
  EXPECT_TRUE(std::all_of(out.begin(), out.end(), [](float x) { return x == 0.0f; }));
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::TransferKernels k0(devices[0], t0);
  std::fill(out.begin(), out.end(), -1.0f);
  k0.project_visibility(nullptr, 3, out.data());
  EXPECT_TRUE(std::all_of(out.begin(), out.end(), [](float x) { return x == 0.0f; }));
  const auto t = random_tables(7, 25, 0, 3);
  prt::TransferKernels k(devices[0], t);
  float untouched = -1.0f;
  k.project_visibility(nullptr, 0, &untouched);
  prt::project_visibility_twin(t, nullptr, 0, &untouched);
  EXPECT_EQ(untouched, -1.0f);
}

TEST(ProjectVisibility, KernelMatchesTwinBitForBitOnEveryDevice) {
  ASSERT_TRUE(kPoclDevicesSet);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  for (auto& device : devices) {
    for (const Shape& shape : kShapes) {
      for (int samples : kSampleCounts) {
        const auto t = random_tables(samples, shape.cols, shape.rows, 17);
        prt::TransferKernels kernels(device, t);
        // 37 vertices: not a multiple of the work-group size; visibility random, all, none.
        const std::size_t vertices = 37;
        for (double p : {0.6, 1.0, 0.0}) {
          const auto vis = random_visibility(vertices, samples, p, 19);
          std::vector<float> twin(out_floats(t, vertices)), dev(twin.size(), -1.0f);
          prt::project_visibility_twin(t, vis.data(), vertices, twin.data());
          kernels.project_visibility(vis.data(), vertices, dev.data());
          const std::size_t at = first_difference(dev, twin);
          EXPECT_EQ(at, twin.size())
              << device.info().name << ", " << describe(shape, samples) << ", p " << p
              << ": element " << at << ": device " << dev[at] << ", twin " << twin[at];
        }
      }
    }
  }
}

TEST(ProjectVisibility, BuffersGrowAndSplitLaunchesGiveTheSameResult) {
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  const auto t = random_tables(300, 25, 9, 23);
  const auto vis = random_visibility(100, 300, 0.5, 29);
  std::vector<float> twin(out_floats(t, 100));
  prt::project_visibility_twin(t, vis.data(), 100, twin.data());
  prt::TransferKernels kernels(devices[0], t);
  // Growing batches, then a smaller one reusing the larger buffers.
  for (std::size_t n : {3u, 50u, 100u, 10u}) {
    std::vector<float> dev(out_floats(t, n));
    kernels.project_visibility(vis.data(), n, dev.data());
    EXPECT_TRUE(same_bits(dev, std::vector<float>(twin.begin(), twin.begin() + dev.size())))
        << n << " vertices";
  }
  // 7 vertices per launch: many launches and a partial last one (100 = 14 * 7 + 2).
  kernels.set_max_vertices_per_launch(7);
  std::vector<float> dev(twin.size());
  kernels.project_visibility(vis.data(), 100, dev.data());
  EXPECT_TRUE(same_bits(dev, twin));
}

// ---- rotate_sh ----

const int kRotateOrders[] = {1, 3, 5, 10};

TEST(RotateSh, DecompositionMatchesRotationInDouble) {
  // The math alone: quaternion -> z-y-z factors -> Z X- Z X+ Z, in double, against the
  // Ivanic-Ruedenberg rotation, on every basis vector (so every matrix entry is compared).
  double worst = 0;
  for (int order : {1, 3, 5, 10, 20, PRT_MAX_SH_ORDER}) {
    const int n2 = order * order;
    for (const auto& R : test_rotations()) {
      double r[9];
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[3 * i + j] = R(i, j);
      const prt::sh::Rotation rot(order, R);
      std::vector<double> e(static_cast<std::size_t>(n2)), expected(e.size());
      for (int b = 0; b < n2; ++b) {
        std::fill(e.begin(), e.end(), 0.0);
        e[static_cast<std::size_t>(b)] = 1.0;
        rot.apply(e.data(), expected.data());
        prt::rotate_sh_euler_double(order, r, e.data());
        for (int i = 0; i < n2; ++i) {
          const double err = std::abs(e[i] - expected[i]);
          worst = std::max(worst, err);
          ASSERT_LE(err, kDecompositionTolerance)
              << "order " << order << ", basis " << b << ", coefficient " << i << ", R =\n"
              << R;
        }
      }
    }
  }
  std::cout << "[ measure  ] Euler decomposition vs Rotation (double), orders <= "
            << PRT_MAX_SH_ORDER << ": max |diff| " << worst << "\n";
}

TEST(RotateSh, TwinMatchesRotation) {
  const auto rotations = test_rotations();
  const std::vector<float> r = to_row_major_float(rotations);
  const std::size_t vertices = rotations.size();
  for (int order : kRotateOrders) {
    const int n2 = order * order;
    const int count = 3;
    std::vector<float> data = random_floats(vertices * count * n2, 31);
    const std::vector<float> input = data;
    prt::rotate_sh_twin(order, r.data(), vertices, count, data.data());
    double worst_ulps = 0;  // error / (order u |c|)
    for (std::size_t v = 0; v < vertices; ++v) {
      // The float matrix, as the twin saw it (Rotation takes its polar factor).
      const prt::sh::Rotation rot(order, from_row_major(r.data() + 9 * v));
      for (int t = 0; t < count; ++t) {
        const std::size_t at = (v * count + t) * n2;
        std::vector<double> in(input.begin() + at, input.begin() + at + n2), expected(in.size());
        rot.apply(in.data(), expected.data());
        double norm = 0;
        for (double x : in) norm += x * x;
        norm = std::sqrt(norm);
        for (int i = 0; i < n2; ++i) {
          const double err = std::abs(double(data[at + i]) - expected[i]);
          worst_ulps = std::max(worst_ulps, err / (order * kFloatU * norm));
          ASSERT_LE(err, rotate_float_tol(order, norm))
              << "order " << order << ", rotation " << v << ", vector " << t << ", coefficient "
              << i << ": twin " << data[at + i] << ", Rotation " << expected[i];
        }
      }
    }
    std::cout << "[ measure  ] rotate twin vs Rotation, order " << order << ": max error "
              << worst_ulps << " ulp x order x |c| (bound " << kRotateUlpsPerOrder << ")\n";
  }
}

TEST(RotateSh, RotatingBackRestoresTheInput) {
  // D(R^T) D(R) = I: a group property the factors must keep (catches a transposed X table).
  std::mt19937 rng(5);
  std::vector<Eigen::Matrix3d> fwd, back;
  for (int i = 0; i < 20; ++i) {
    fwd.push_back(random_rotation(rng));
    back.push_back(fwd.back().transpose());
  }
  const std::vector<float> rf = to_row_major_float(fwd), rb = to_row_major_float(back);
  const int order = 10, n2 = 100;
  std::vector<float> data = random_floats(20 * n2, 37);
  const std::vector<float> input = data;
  prt::rotate_sh_twin(order, rf.data(), 20, 1, data.data());
  prt::rotate_sh_twin(order, rb.data(), 20, 1, data.data());
  for (std::size_t v = 0; v < 20; ++v) {
    double norm = 0;
    for (int i = 0; i < n2; ++i) norm += double(input[v * n2 + i]) * input[v * n2 + i];
    for (int i = 0; i < n2; ++i)
      EXPECT_NEAR(data[v * n2 + i], input[v * n2 + i], 2 * rotate_float_tol(order, std::sqrt(norm)))
          << v << ", " << i;
  }
}

TEST(RotateSh, BadArgumentsThrow) {
  const std::vector<float> identity = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  const std::vector<float> scaled = {1.01f, 0, 0, 0, 1, 0, 0, 0, 1};
  const std::vector<float> reflection = {-1, 0, 0, 0, 1, 0, 0, 0, 1};
  std::vector<float> data(PRT_MAX_SH_ORDER * PRT_MAX_SH_ORDER, 1.0f);
  EXPECT_THROW(prt::rotate_sh_twin(0, identity.data(), 1, 1, data.data()), std::invalid_argument);
  EXPECT_THROW(prt::rotate_sh_twin(PRT_MAX_SH_ORDER + 1, identity.data(), 1, 1, data.data()),
               std::invalid_argument);
  EXPECT_THROW(prt::rotate_sh_twin(3, identity.data(), 1, -1, data.data()), std::invalid_argument);
  EXPECT_THROW(prt::rotate_sh_twin(3, scaled.data(), 1, 1, data.data()), std::invalid_argument);
  EXPECT_THROW(prt::rotate_sh_twin(3, reflection.data(), 1, 1, data.data()), std::invalid_argument);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::TransferKernels k(devices[0], random_tables(4, 4, 0, 1));
  EXPECT_THROW(k.rotate_sh(3, reflection.data(), 1, 1, data.data()), std::invalid_argument);
  EXPECT_THROW(k.rotate_sh(0, identity.data(), 1, 1, data.data()), std::invalid_argument);
  // Identity, count 0 and no vertices leave the data alone.
  const std::vector<float> before = data;
  k.rotate_sh(PRT_MAX_SH_ORDER, identity.data(), 1, 0, data.data());
  k.rotate_sh(PRT_MAX_SH_ORDER, identity.data(), 0, 1, data.data());
  EXPECT_EQ(data, before);
  // The identity: every Z factor is exactly 1, but X- X+ = I only within rounding.
  prt::rotate_sh_twin(PRT_MAX_SH_ORDER, identity.data(), 1, 1, data.data());
  for (std::size_t i = 0; i < data.size(); ++i)
    EXPECT_NEAR(data[i], before[i], rotate_float_tol(PRT_MAX_SH_ORDER, PRT_MAX_SH_ORDER)) << i;
}

TEST(RotateSh, KernelMatchesTwinOnEveryDevice) {
  ASSERT_TRUE(kPoclDevicesSet);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  const auto rotations = test_rotations();
  const std::vector<float> r = to_row_major_float(rotations);
  const std::size_t vertices = rotations.size();
  for (auto& device : devices) {
    prt::TransferKernels kernels(device, random_tables(4, 4, 0, 1));
    for (int order : {1, 3, 5, 10, PRT_MAX_SH_ORDER}) {
      for (int count : {1, 7, 36}) {
        const std::size_t n2 = static_cast<std::size_t>(order) * order;
        std::vector<float> twin = random_floats(vertices * count * n2, 41);
        std::vector<float> dev = twin;
        prt::rotate_sh_twin(order, r.data(), vertices, count, twin.data());
        kernels.rotate_sh(order, r.data(), vertices, count, dev.data());
        if (needs_exact_rotate(device)) {
          const std::size_t at = first_difference(dev, twin);
          EXPECT_EQ(at, twin.size())
              << device.info().name << ", order " << order << ", count " << count << ": element "
              << at << ": device " << dev[at] << ", twin " << twin[at];
        } else {
          for (std::size_t i = 0; i < twin.size(); ++i)
            EXPECT_NEAR(dev[i], twin[i], rotate_float_tol(order, 2.0 * order))
                << device.info().name << ", order " << order << ", element " << i;
        }
      }
    }
    // Split launches: same bits.
    std::vector<float> a = random_floats(vertices * 5 * 25, 43), b = a;
    kernels.rotate_sh(5, r.data(), vertices, 5, a.data());
    kernels.set_max_vertices_per_launch(7);
    kernels.rotate_sh(5, r.data(), vertices, 5, b.data());
    EXPECT_TRUE(same_bits(a, b)) << device.info().name;
  }
}

// ---- gather_hits ----

TEST(GatherHits, HandComputedTwoTriangles) {
  // A unit square split along its diagonal: triangles (0, 1, 2) and (0, 2, 3). prev rows of
  // width 2, chosen so every product and sum below is exact in float.
  const std::vector<std::uint32_t> triangles = {0, 1, 2, 0, 2, 3};
  const std::vector<float> prev = {
      1.0f, 10.0f,  // vertex 0
      2.0f, 20.0f,  // vertex 1
      4.0f, 40.0f,  // vertex 2
      8.0f, 80.0f,  // vertex 3
  };
  using Hit = prt::RayHit;
  const std::vector<Hit> hits = {
      // vertex 0: triangle 0 at (u, v) = (0.25, 0.5): 0.25 * v0 + 0.25 * v1 + 0.5 * v2
      //   = (0.25 + 0.5 + 2, ...) = (2.75, 27.5); a miss; triangle 1 at its corner t1 = v2
      //   (u = 1): (4, 40). Sum (6.75, 67.5).
      {0, 0.25f, 0.5f},
      {Hit::kNoHit, 0.9f, 0.9f},  // ignored, whatever its barycentrics
      {1, 1.0f, 0.0f},
      // vertex 1: triangle 1 at (0.5, 0.25): 0.25 v0 + 0.5 v2 + 0.25 v3 = (4.25, 42.5); two misses.
      {1, 0.5f, 0.25f},
      {Hit::kNoHit, 0.0f, 0.0f},
      {Hit::kNoHit, 0.0f, 0.0f},
      // vertex 2: no hit at all: zero.
      {Hit::kNoHit, 0.0f, 0.0f},
      {Hit::kNoHit, 0.0f, 0.0f},
      {Hit::kNoHit, 0.0f, 0.0f},
  };
  const float scale = 0.5f;
  const std::vector<float> expected = {3.375f, 33.75f, 2.125f, 21.25f, 0.0f, 0.0f};
  std::vector<float> out(6, -1.0f);
  prt::gather_hits_twin(hits.data(), 3, 3, triangles.data(), prev.data(), 2, scale, out.data());
  EXPECT_EQ(out, expected);
  std::fill(out.begin(), out.end(), -1.0f);
  prt::gather_hits_twin(hits.data(), 3, 3, triangles.data(), 2, prev.data(), 4, 2, scale,
                        out.data());
  EXPECT_EQ(out, expected);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  for (auto& device : devices) {
    prt::TransferKernels k(device, random_tables(4, 4, 0, 1));
    k.set_gather_source(triangles.data(), 2, prev.data(), 4, 2);
    std::fill(out.begin(), out.end(), -1.0f);
    k.gather_hits(hits.data(), 3, 3, scale, out.data());
    EXPECT_EQ(out, expected) << device.info().name;
  }
}

TEST(GatherHits, DegenerateInputs) {
  // No samples: zeros. No vertices: nothing written. A source without triangles (and without
  // vertices) with every ray escaping: zeros.
  const std::vector<prt::RayHit> misses(2 * 3);  // default: kNoHit
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::TransferKernels k(devices[0], random_tables(4, 4, 0, 1));
  for (std::size_t vertex_count : {0u, 5u}) {
    const std::vector<float> prev(vertex_count * 3, 1.0f);
    std::vector<float> twin(2 * 3, -1.0f), dev(2 * 3, -1.0f);
    prt::gather_hits_twin(misses.data(), 2, 3, nullptr, 0, prev.data(), vertex_count, 3, 1.0f,
                          twin.data());
    k.set_gather_source(nullptr, 0, prev.data(), vertex_count, 3);
    k.gather_hits(misses.data(), 2, 3, 1.0f, dev.data());
    EXPECT_EQ(twin, std::vector<float>(6, 0.0f));
    EXPECT_EQ(dev, std::vector<float>(6, 0.0f));
    std::fill(dev.begin(), dev.end(), -1.0f);
    k.gather_hits(nullptr, 2, 0, 1.0f, dev.data());
    EXPECT_EQ(dev, std::vector<float>(6, 0.0f));
    std::fill(dev.begin(), dev.end(), -1.0f);
    k.gather_hits(nullptr, 0, 3, 1.0f, dev.data());
    prt::gather_hits_twin(nullptr, 0, 3, nullptr, prev.data(), 3, 1.0f, dev.data());
    EXPECT_EQ(dev, std::vector<float>(6, -1.0f));
  }
}

// A random mesh-like source: `vertex_count` rows, triangles of random distinct vertices, hits
// with probability p_hit, barycentrics uniform over the triangle.
struct GatherCase {
  std::size_t vertex_count = 0;
  std::vector<std::uint32_t> triangles;
  std::vector<float> prev;
  std::vector<prt::RayHit> hits;
};

GatherCase random_gather(std::size_t vertices, int samples, int width, double p_hit,
                         std::uint32_t seed) {
  GatherCase g;
  std::mt19937 rng(seed);
  g.vertex_count = 200;
  const std::size_t triangles = 300;
  std::uniform_int_distribution<std::uint32_t> vert(0,
                                                    static_cast<std::uint32_t>(g.vertex_count - 1));
  for (std::size_t t = 0; t < triangles; ++t) {
    std::uint32_t a = vert(rng), b = vert(rng), c = vert(rng);
    while (b == a) b = vert(rng);
    while (c == a || c == b) c = vert(rng);
    g.triangles.insert(g.triangles.end(), {a, b, c});
  }
  g.prev = random_floats(g.vertex_count * static_cast<std::size_t>(width), seed + 1, 0.01f, 2.0f);
  std::bernoulli_distribution hit(p_hit);
  std::uniform_int_distribution<std::uint32_t> tri(0, static_cast<std::uint32_t>(triangles - 1));
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  g.hits.resize(vertices * static_cast<std::size_t>(samples));
  for (auto& h : g.hits) {
    if (!hit(rng)) continue;  // default: kNoHit
    float u = unit(rng), v = unit(rng);
    if (u + v > 1.0f) {
      u = 1.0f - u;
      v = 1.0f - v;
    }
    h = {tri(rng), u, v};
  }
  return g;
}

TEST(GatherHits, TwinMatchesDoubleReference) {
  const float scale = 0.37f;
  for (int width : {1, 3, 25, 300}) {
    for (int samples : kSampleCounts) {
      const std::size_t vertices = 9;
      const GatherCase g = random_gather(vertices, samples, width, 0.5, 47);
      std::vector<float> out(vertices * width);
      prt::gather_hits_twin(g.hits.data(), vertices, samples, g.triangles.data(),
                            g.triangles.size() / 3, g.prev.data(), g.vertex_count, width, scale,
                            out.data());
      // Bound: per term the float barycentric (1 - u) - w (2 roundings, |error| <= 3 gamma_2
      // weighted by |p0|, since |1-u|, w, |b0| <= 1), three products and two additions
      // (gamma_3), the sum over S terms (gamma_{S-1}) and the scale (gamma_1); gamma_{S+6}
      // times the sum of |p0| (x3) + u |p1| + w |p2| covers all of them.
      const double g_bound = gamma_n(static_cast<std::size_t>(samples) + 6);
      double worst = 0;  // in units of the bound
      for (std::size_t v = 0; v < vertices; ++v) {
        for (int c = 0; c < width; ++c) {
          double sum = 0, abs_sum = 0;
          for (int k = 0; k < samples; ++k) {
            const prt::RayHit& h = g.hits[v * samples + k];
            if (h.prim == prt::RayHit::kNoHit) continue;
            const std::uint32_t* t = &g.triangles[3 * h.prim];
            const double p0 = g.prev[t[0] * width + c], p1 = g.prev[t[1] * width + c],
                         p2 = g.prev[t[2] * width + c];
            const double u = h.u, w = h.v;
            sum += (1.0 - u - w) * p0 + u * p1 + w * p2;
            abs_sum += 3 * std::abs(p0) + u * std::abs(p1) + w * std::abs(p2);
          }
          const double ref = scale * sum;
          const double err = std::abs(out[v * width + c] - ref), bound = g_bound * scale * abs_sum;
          ASSERT_LE(err, bound) << "width " << width << ", S " << samples << ", vertex " << v
                                << ", c " << c << ": twin " << out[v * width + c] << ", double "
                                << ref;
          if (bound > 0) worst = std::max(worst, err / bound);
        }
      }
      if (samples == 1024)
        std::cout << "[ measure  ] gather twin vs double, width " << width << ", S=1024: max error "
                  << worst << " of the Higham bound\n";
    }
  }
}

TEST(GatherHits, KernelMatchesTwinBitForBitOnEveryDevice) {
  ASSERT_TRUE(kPoclDevicesSet);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  const float scale = 1.0f / 1024.0f * 0.9f;
  for (auto& device : devices) {
    prt::TransferKernels kernels(device, random_tables(4, 4, 0, 1));
    for (int width : {1, 3, 25, 75, 300}) {
      for (int samples : kSampleCounts) {
        const std::size_t vertices = 37;
        for (double p : {0.5, 1.0, 0.0}) {
          const GatherCase g = random_gather(vertices, samples, width, p, 53);
          std::vector<float> twin(vertices * width), dev(twin.size(), -1.0f);
          prt::gather_hits_twin(g.hits.data(), vertices, samples, g.triangles.data(), g.prev.data(),
                                width, scale, twin.data());
          kernels.set_gather_source(g.triangles.data(), g.triangles.size() / 3, g.prev.data(),
                                    g.vertex_count, width);
          kernels.gather_hits(g.hits.data(), vertices, samples, scale, dev.data());
          const std::size_t at = first_difference(dev, twin);
          EXPECT_EQ(at, twin.size())
              << device.info().name << ", width " << width << ", S " << samples << ", p " << p
              << ": element " << at << ": device " << dev[at] << ", twin " << twin[at];
        }
      }
    }
    // Split launches.
    const GatherCase g = random_gather(100, 64, 30, 0.5, 59);
    kernels.set_gather_source(g.triangles.data(), g.triangles.size() / 3, g.prev.data(),
                              g.vertex_count, 30);
    std::vector<float> a(100 * 30), b(a.size());
    kernels.gather_hits(g.hits.data(), 100, 64, scale, a.data());
    kernels.set_max_vertices_per_launch(7);
    kernels.gather_hits(g.hits.data(), 100, 64, scale, b.data());
    EXPECT_TRUE(same_bits(a, b)) << device.info().name;
  }
}

TEST(GatherHits, BadIndicesThrow) {
  const std::vector<std::uint32_t> triangles = {0, 1, 2};
  const std::vector<float> prev(3 * 4, 1.0f);
  std::vector<prt::RayHit> hits = {{0, 0.1f, 0.2f}, {1, 0.1f, 0.2f}};  // triangle 1 is absent
  std::vector<float> out(2 * 4);
  EXPECT_THROW(prt::gather_hits_twin(hits.data(), 1, 2, triangles.data(), 1, prev.data(), 3, 4,
                                     1.0f, out.data()),
               std::invalid_argument);
  const std::vector<std::uint32_t> bad_triangles = {0, 1, 3};  // vertex 3 is absent
  EXPECT_THROW(prt::gather_hits_twin(hits.data(), 1, 1, bad_triangles.data(), 1, prev.data(), 3, 4,
                                     1.0f, out.data()),
               std::invalid_argument);
  EXPECT_THROW(
      prt::gather_hits_twin(hits.data(), 1, 1, triangles.data(), prev.data(), 0, 1.0f, out.data()),
      std::invalid_argument);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::TransferKernels k(devices[0], random_tables(4, 4, 0, 1));
  EXPECT_THROW(k.gather_hits(hits.data(), 1, 1, 1.0f, out.data()), std::logic_error);
  EXPECT_THROW(k.set_gather_source(bad_triangles.data(), 1, prev.data(), 3, 4),
               std::invalid_argument);
  k.set_gather_source(triangles.data(), 1, prev.data(), 3, 4);
  EXPECT_THROW(k.gather_hits(hits.data(), 1, 2, 1.0f, out.data()), std::invalid_argument);
  k.gather_hits(hits.data(), 1, 1, 1.0f, out.data());  // the valid first sample alone is fine
  // 0.7 * 1 + 0.1 * 1 + 0.2 * 1, rounded like the twin.
  std::vector<float> twin(4);
  prt::gather_hits_twin(hits.data(), 1, 1, triangles.data(), prev.data(), 4, 1.0f, twin.data());
  EXPECT_TRUE(same_bits(std::vector<float>(out.begin(), out.begin() + 4), twin));
}

// ---- glossy_gather ----

// A random glossy gather: `vertex_count` vertices with random frames (rotations), 100 triangles
// of random distinct vertices (so the last vertex, read from the padded copy, is hit often),
// random source matrices, random unit directions on the upper hemisphere, hits with probability
// p_hit and uniform barycentrics; tables with random z (S x rows) and y (S x cols).
struct GlossyCase {
  std::vector<float> frames, directions, source, view;
  std::vector<std::uint32_t> triangles;
  std::vector<prt::RayHit> hits;
  prt::ProjectionTables tables;
  prt::GlossySource src;
};

struct GlossyShape {
  int rows, cols, source_rows, view_order, channels;
  bool view_op;
};

std::string describe(const GlossyShape& g, int samples) {
  return std::to_string(g.rows) + "x" + std::to_string(g.cols) + " from " +
         std::to_string(g.source_rows) + " rows, view order " + std::to_string(g.view_order) +
         (g.view_op ? " (view operator)" : "") + ", " + std::to_string(g.channels) +
         " channel(s), S=" + std::to_string(samples);
}

GlossyCase random_glossy(const GlossyShape& shape, std::size_t vertex_count, std::size_t vertices,
                         int samples, double p_hit, std::uint32_t seed) {
  GlossyCase g;
  std::mt19937 rng(seed);
  for (std::size_t q = 0; q < vertex_count; ++q) {
    const Eigen::Matrix3d f = random_rotation(rng);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) g.frames.push_back(static_cast<float>(f(r, c)));
  }
  std::uniform_int_distribution<std::uint32_t> vert(0,
                                                    static_cast<std::uint32_t>(vertex_count - 1));
  for (int t = 0; t < 100; ++t) {
    std::uint32_t a = vert(rng), b = vert(rng), c = vert(rng);
    while (b == a) b = vert(rng);
    while (c == a || c == b) c = vert(rng);
    g.triangles.insert(g.triangles.end(), {a, b, c});
  }
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int k = 0; k < samples; ++k) {
    Eigen::Vector3d d(normal(rng), normal(rng), normal(rng));
    d.normalize();
    d.z() = std::abs(d.z());
    for (int i = 0; i < 3; ++i) g.directions.push_back(static_cast<float>(d[i]));
  }
  g.source =
      random_floats(vertex_count * shape.channels * shape.source_rows * shape.cols, seed + 1);
  const int ny = shape.view_order * shape.view_order;
  if (shape.view_op)
    g.view = random_floats(static_cast<std::size_t>(ny) * shape.source_rows, seed + 2, -0.5f, 0.5f);
  std::bernoulli_distribution hit(p_hit);
  std::uniform_int_distribution<std::uint32_t> tri(0, 99);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  g.hits.resize(vertices * static_cast<std::size_t>(samples));
  for (auto& h : g.hits) {
    if (!hit(rng)) continue;
    float u = unit(rng), v = unit(rng);
    if (u + v > 1.0f) {
      u = 1.0f - u;
      v = 1.0f - v;
    }
    h = {tri(rng), u, v};
  }
  g.tables = random_tables(samples, shape.cols, shape.rows, seed + 3);
  g.src.frames = g.frames.data();
  g.src.triangles = g.triangles.data();
  g.src.triangle_count = 100;
  g.src.directions = g.directions.data();
  g.src.source = g.source.data();
  g.src.vertex_count = vertex_count;
  g.src.channels = shape.channels;
  g.src.source_rows = shape.source_rows;
  g.src.view_order = shape.view_order;
  g.src.view_operator = shape.view_op ? g.view.data() : nullptr;
  return g;
}

// The shapes: exit 25 x 25 (the benchmark's), non-square exit 9 x 25 in RGB, incident 16 x 16
// with a view operator, a 1 x 4 row (4-lane vectors), 1 x 1 (one float per vertex read with 4
// lanes: the padded tail copy holds the last 4 vertices), and 36 x 36 (two row blocks, three
// chunks).
const GlossyShape kGlossyShapes[] = {{25, 25, 25, 5, 1, false}, {9, 25, 9, 3, 3, false},
                                     {16, 16, 16, 4, 1, true},  {1, 4, 1, 1, 1, false},
                                     {1, 1, 1, 1, 1, false},    {36, 36, 36, 6, 1, false}};

// The float SH recurrence of glossy_gather against sh::evaluate (double) at the normalised
// direction, per coefficient: the direction's own rounding (3 products and 2 sums per
// component, twice) and ~2 roundings per recurrence step grow with the band; measured 1.5e-8
// (order 1), 2.1e-7 (3), 1.7e-6 (6), 5.7e-6 (10; v is not renormalised, and |v| - 1 ~ 3e-7
// moves band 9 by ~9 x 3e-7 relative). 2e-6 per order leaves a margin of 3.5 to 10.
constexpr double kShTolerancePerOrder = 2e-6;

TEST(GlossyGather, TwinEvaluatesTheShBasisAtTheHitVertex) {
  // Source = identity (N_e = N_l), one sample hitting a triangle at its first vertex (u = w = 0),
  // z = 1: out = y(v) with v = F_q^T (-F_p s), which must be host/core/sh.h's basis.
  for (int order : {1, 3, 6, 10}) {
    const int n = order * order;
    GlossyShape shape{1, n, n, order, 1, false};
    GlossyCase g = random_glossy(shape, 3, 1, 1, 0.0, 5);
    g.triangles = {1, 2, 0};
    g.src.triangle_count = 1;
    g.source.assign(3 * static_cast<std::size_t>(n) * n, 0.0f);
    for (std::size_t q = 0; q < 3; ++q)
      for (int a = 0; a < n; ++a) g.source[(q * n + a) * n + a] = 1.0f;
    g.tables.z = {1.0f};
    double worst = 0;
    int checked = 0;
    std::mt19937 rng(order);
    for (int trial = 0; trial < 200; ++trial) {
      // New frames until the hit vertex faces the ray.
      for (std::size_t q = 0; q < 3; ++q) {
        const Eigen::Matrix3d f = random_rotation(rng);
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) g.frames[9 * q + 3 * r + c] = static_cast<float>(f(r, c));
      }
      g.hits = {{0, 0.0f, 0.0f}};
      std::vector<float> out(static_cast<std::size_t>(n), -1.0f);
      prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), 0, 1, out.data());
      Eigen::Matrix3d fp, fq;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          fp(r, c) = g.frames[3 * r + c];
          fq(r, c) = g.frames[9 + 3 * r + c];
        }
      const Eigen::Vector3d s(g.directions[0], g.directions[1], g.directions[2]);
      const Eigen::Vector3d v = fq.transpose() * (-(fp * s));
      if (v.z() <= 1e-3) {  // below the horizon (or too close to decide): nothing gathered
        if (v.z() < -1e-3) {
          for (float x : out) ASSERT_EQ(x, 0.0f);
        }
        continue;
      }
      const std::vector<double> y = prt::sh::evaluate(order, v.normalized());
      for (int a = 0; a < n; ++a) {
        worst = std::max(worst, std::abs(out[a] - y[a]));
        ASSERT_NEAR(out[a], y[a], kShTolerancePerOrder * order)
            << "order " << order << ", coefficient " << a;
      }
      ++checked;
    }
    EXPECT_GT(checked, 50);
    std::cout << "[ measure  ] glossy twin SH vs sh::evaluate, order " << order << ": max |diff| "
              << worst << "\n";
  }
}

TEST(GlossyGather, TwinMatchesDoubleReference) {
  constexpr double kY[] = {0.28209479177387814, 0.4886025119029199, 0.6307831305050401,
                           0.7463526651802308,  0.8462843753216345, 0.9356025796273889,
                           1.0171072362820548,  1.0925484305920792, 1.1631066229203197,
                           1.2296226898414839};  // sqrt((2l+1)/(4 pi)), l = 0..9
  for (const GlossyShape& shape : kGlossyShapes) {
    for (int samples : {7, 1024}) {
      const std::size_t V = 40, first = 3, n = 9;
      const GlossyCase g = random_glossy(shape, V, n, samples, 0.6, 71);
      const std::size_t R = shape.rows, N = shape.cols, E = shape.source_rows, C = shape.channels;
      const int ny = shape.view_order * shape.view_order;
      std::vector<float> out(n * C * R * N, -1.0f);
      prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), first, n, out.data());
      const double gamma =
          static_cast<double>(static_cast<std::size_t>(samples) + E +
                              static_cast<std::size_t>(ny + 4 * shape.view_order + 16)) *
          kFloatU;
      double worst = 0;  // in units of the bound
      for (std::size_t v = 0; v < n; ++v) {
        std::vector<double> ref(C * R * N, 0.0), bound(ref.size(), 0.0);
        const float* f = &g.frames[9 * (first + v)];
        Eigen::Matrix3d fp;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) fp(r, c) = f[3 * r + c];
        for (int k = 0; k < samples; ++k) {
          const prt::RayHit h = g.hits[v * samples + k];
          if (h.prim == prt::RayHit::kNoHit) continue;
          const float* sk = &g.directions[3 * k];
          const Eigen::Vector3d e = -(fp * Eigen::Vector3d(sk[0], sk[1], sk[2]));
          // The horizon decision as the twin takes it, in float.
          const float ef[3] = {-((f[0] * sk[0] + f[1] * sk[1]) + f[2] * sk[2]),
                               -((f[3] * sk[0] + f[4] * sk[1]) + f[5] * sk[2]),
                               -((f[6] * sk[0] + f[7] * sk[1]) + f[8] * sk[2])};
          const double w[3] = {1.0 - double(h.u) - double(h.v), h.u, h.v};
          for (int i = 0; i < 3; ++i) {
            const std::uint32_t q = g.triangles[3 * h.prim + i];
            const float* fq = &g.frames[9 * q];
            if (!((fq[2] * ef[0] + fq[5] * ef[1]) + fq[8] * ef[2] > 0.0f)) continue;
            Eigen::Matrix3d fqd;
            for (int r = 0; r < 3; ++r)
              for (int c = 0; c < 3; ++c) fqd(r, c) = fq[3 * r + c];
            const Eigen::Vector3d dir = fqd.transpose() * e;
            const std::vector<double> y = prt::sh::evaluate(shape.view_order, dir.normalized());
            std::vector<double> u(E), ubar(E);
            for (std::size_t a = 0; a < E; ++a) {
              if (!shape.view_op) {
                u[a] = y[a];
                ubar[a] = kY[prt::sh::band_of(static_cast<int>(a))];
                continue;
              }
              u[a] = ubar[a] = 0;
              for (int b = 0; b < ny; ++b) {
                u[a] += y[b] * g.view[b * E + a];
                ubar[a] += std::abs(g.view[b * E + a]) * kY[prt::sh::band_of(b)];
              }
            }
            for (std::size_t c = 0; c < C; ++c)
              for (std::size_t j = 0; j < N; ++j) {
                double gij = 0, gabs = 0;
                for (std::size_t a = 0; a < E; ++a) {
                  const double m = g.source[((q * C + c) * E + a) * N + j];
                  gij += u[a] * m;
                  gabs += ubar[a] * std::abs(m);
                }
                for (std::size_t o = 0; o < R; ++o) {
                  const double zo = g.tables.z[k * R + o];
                  ref[(c * R + o) * N + j] += zo * w[i] * gij;
                  bound[(c * R + o) * N + j] += std::abs(zo) * std::abs(w[i]) * gabs;
                }
              }
          }
        }
        for (std::size_t i = 0; i < ref.size(); ++i) {
          const double err = std::abs(out[v * ref.size() + i] - ref[i]);
          const double b = gamma * bound[i];
          ASSERT_LE(err, b) << describe(shape, samples) << ", vertex " << v << ", element " << i
                            << ": twin " << out[v * ref.size() + i] << ", double " << ref[i];
          if (b > 0) worst = std::max(worst, err / b);
        }
      }
      if (samples == 1024)
        std::cout << "[ measure  ] glossy twin vs double, " << describe(shape, samples)
                  << ": max error " << worst << " of the bound\n";
    }
  }
}

TEST(GlossyGather, KernelMatchesTwinBitForBitOnEveryDevice) {
  ASSERT_TRUE(kPoclDevicesSet);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  for (auto& device : devices) {
    for (const GlossyShape& shape : kGlossyShapes) {
      for (int samples : {1, 7, 300}) {
        // 37 vertices from vertex 5 of 50: not a multiple of the work-group size, an offset
        // batch, and the last vertex among the hit ones.
        const std::size_t V = 50, first = 5, n = 37;
        GlossyCase g = random_glossy(shape, V, n, samples, 0.7, 79);
        prt::TransferKernels kernels(device, g.tables);
        kernels.set_glossy_source(g.src);
        const std::size_t per = static_cast<std::size_t>(shape.channels) * shape.rows * shape.cols;
        for (double p : {0.7, 1.0, 0.0}) {
          // Other hits on the same source (the kernels hold its memory: keep g's arrays).
          if (p != 0.7) g.hits = random_glossy(shape, V, n, samples, p, 79).hits;
          std::vector<float> twin(n * per), dev(twin.size(), -1.0f);
          prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), first, n, twin.data());
          kernels.glossy_gather(g.hits.data(), first, n, dev.data());
          const std::size_t at = first_difference(dev, twin);
          EXPECT_EQ(at, twin.size())
              << device.info().name << ", " << describe(shape, samples) << ", p " << p
              << ": element " << at << ": device " << dev[at] << ", twin " << twin[at];
        }
        if (samples == 300) {
          // Split launches and a batch at the end of the mesh: same bits.
          std::vector<float> a(n * per), b(a.size());
          kernels.glossy_gather(g.hits.data(), V - n, n, a.data());
          kernels.set_max_vertices_per_launch(6);
          kernels.glossy_gather(g.hits.data(), V - n, n, b.data());
          EXPECT_TRUE(same_bits(a, b)) << device.info().name << ", " << describe(shape, samples);
          // Released batch buffers grow again.
          kernels.release_buffers();
          std::fill(b.begin(), b.end(), -1.0f);
          kernels.glossy_gather(g.hits.data(), V - n, n, b.data());
          EXPECT_TRUE(same_bits(a, b)) << device.info().name << ", after release_buffers";
          std::vector<float> twin(a.size());
          prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), V - n, n, twin.data());
          EXPECT_TRUE(same_bits(a, twin)) << device.info().name << ", " << describe(shape, samples);
        }
      }
    }
  }
}

TEST(GlossyGather, DegenerateInputsAndBadArgumentsThrow) {
  const GlossyShape shape{9, 9, 9, 3, 1, false};
  GlossyCase g = random_glossy(shape, 20, 4, 5, 0.5, 83);
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::TransferKernels k(devices[0], g.tables);
  std::vector<float> out(4 * 81, -1.0f);
  EXPECT_THROW(k.glossy_gather(g.hits.data(), 0, 4, out.data()), std::logic_error);
  // Vertices past the source, a prim past the triangles, a triangle naming a missing vertex,
  // a view order that does not match the source rows, no z table.
  EXPECT_THROW(prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), 17, 4, out.data()),
               std::invalid_argument);
  k.set_glossy_source(g.src);
  EXPECT_THROW(k.glossy_gather(g.hits.data(), 17, 4, out.data()), std::invalid_argument);
  std::vector<prt::RayHit> bad = g.hits;
  bad[3] = {100, 0.1f, 0.1f};
  EXPECT_THROW(prt::glossy_gather_twin(g.src, g.tables, bad.data(), 0, 4, out.data()),
               std::invalid_argument);
  EXPECT_THROW(k.glossy_gather(bad.data(), 0, 4, out.data()), std::invalid_argument);
  GlossyCase h = g;
  h.src = g.src;
  std::vector<std::uint32_t> tris = g.triangles;
  tris[7] = 20;
  h.src.triangles = tris.data();
  EXPECT_THROW(prt::glossy_gather_twin(h.src, g.tables, g.hits.data(), 0, 4, out.data()),
               std::invalid_argument);
  EXPECT_THROW(k.set_glossy_source(h.src), std::invalid_argument);
  h.src = g.src;
  h.src.view_order = 2;
  EXPECT_THROW(prt::glossy_gather_twin(h.src, g.tables, g.hits.data(), 0, 4, out.data()),
               std::invalid_argument);
  h.src.view_order = prt::kMaxGlossyViewOrder + 1;
  EXPECT_THROW(prt::glossy_gather_twin(h.src, g.tables, g.hits.data(), 0, 4, out.data()),
               std::invalid_argument);
  prt::ProjectionTables vectors = random_tables(5, 9, 0, 1);
  EXPECT_THROW(prt::glossy_gather_twin(g.src, vectors, g.hits.data(), 0, 4, out.data()),
               std::invalid_argument);
  prt::TransferKernels kv(devices[0], vectors);
  EXPECT_THROW(kv.set_glossy_source(g.src), std::invalid_argument);
  // A failed set leaves no source; a valid one works again, and clearing removes it.
  EXPECT_THROW(k.glossy_gather(g.hits.data(), 0, 4, out.data()), std::logic_error);
  k.set_glossy_source(g.src);
  k.glossy_gather(g.hits.data(), 0, 4, out.data());
  // No vertices: nothing written. No samples: zeros.
  std::vector<float> untouched(81, -1.0f);
  k.glossy_gather(nullptr, 20, 0, untouched.data());
  prt::glossy_gather_twin(g.src, g.tables, nullptr, 20, 0, untouched.data());
  EXPECT_EQ(untouched, std::vector<float>(81, -1.0f));
  GlossyCase z = random_glossy(shape, 20, 2, 0, 0.5, 89);
  prt::TransferKernels k0(devices[0], z.tables);
  k0.set_glossy_source(z.src);
  std::vector<float> zeros(2 * 81, -1.0f), zeros_twin(2 * 81, -1.0f);
  k0.glossy_gather(nullptr, 0, 2, zeros.data());
  prt::glossy_gather_twin(z.src, z.tables, nullptr, 0, 2, zeros_twin.data());
  EXPECT_EQ(zeros, std::vector<float>(2 * 81, 0.0f));
  EXPECT_EQ(zeros_twin, std::vector<float>(2 * 81, 0.0f));
  k.clear_glossy_source();
  EXPECT_THROW(k.glossy_gather(g.hits.data(), 0, 4, out.data()), std::logic_error);
}

// ---- Two devices ----

TEST(TransferKernels, TwoDevicesAgree) {
  auto devices = all_devices();
  ASSERT_GE(devices.size(), 2u)
      << "needs two OpenCL devices; with PoCL, POCL_DEVICES=\"basic pthread\" (set by this test)";
  // The kernels are deterministic (each output element is one work item's sequential sum), so
  // two conforming devices agree to the bit.
  const std::size_t vertices = 61;
  for (const Shape& shape : {Shape{100, 0}, Shape{25, 25}}) {
    const auto t = random_tables(1024, shape.cols, shape.rows, 61);
    const auto vis = random_visibility(vertices, 1024, 0.6, 67);
    std::vector<float> a(out_floats(t, vertices)), b(a.size());
    prt::TransferKernels(devices[0], t).project_visibility(vis.data(), vertices, a.data());
    prt::TransferKernels(devices[1], t).project_visibility(vis.data(), vertices, b.data());
    EXPECT_TRUE(same_bits(a, b)) << "project " << describe(shape, 1024);
  }
  const auto t = random_tables(4, 4, 0, 1);
  prt::TransferKernels k0(devices[0], t), k1(devices[1], t);
  {
    const auto rotations = test_rotations();
    const std::vector<float> r = to_row_major_float(rotations);
    std::vector<float> a = random_floats(rotations.size() * 3 * 100, 71), b = a;
    k0.rotate_sh(10, r.data(), rotations.size(), 3, a.data());
    k1.rotate_sh(10, r.data(), rotations.size(), 3, b.data());
    EXPECT_TRUE(same_bits(a, b)) << "rotate order 10";
  }
  {
    const GatherCase g = random_gather(vertices, 1024, 300, 0.5, 73);
    std::vector<float> a(vertices * 300), b(a.size());
    k0.set_gather_source(g.triangles.data(), g.triangles.size() / 3, g.prev.data(), g.vertex_count,
                         300);
    k1.set_gather_source(g.triangles.data(), g.triangles.size() / 3, g.prev.data(), g.vertex_count,
                         300);
    k0.gather_hits(g.hits.data(), vertices, 1024, 0.001f, a.data());
    k1.gather_hits(g.hits.data(), vertices, 1024, 0.001f, b.data());
    EXPECT_TRUE(same_bits(a, b)) << "gather width 300";
  }
}

// ---- Timings ----

template <class F>
double seconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Best of `runs` (the first call after construction also compiles PoCL's work-group function;
// it is run once untimed).
template <class F>
double best_of(int runs, F&& f) {
  f();
  double best = 1e30;
  for (int i = 0; i < runs; ++i) best = std::min(best, seconds(f));
  return best;
}

TEST(TransferKernels, Timings) {
  // The bake's batch shape: 4096 vertices x 1024 samples (4M rays, ~0.4 to 0.8 s of Embree on
  // two cores). Reported, not asserted: timings depend on the machine. Times are whole calls
  // (upload, kernel, read back) on the device with the most compute units, and the
  // single-threaded twin.
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::cl::Device& device = fastest(devices);
  const std::size_t vertices = 4096;
  const int samples = 1024;
  const auto vis = random_visibility(vertices, samples, 0.6, 79);
  for (const Shape& shape : {Shape{25, 0}, Shape{100, 0}, Shape{25, 25}}) {
    const auto t = random_tables(samples, shape.cols, shape.rows, 83);
    prt::TransferKernels kernels(device, t);
    std::vector<float> dev(out_floats(t, vertices)), twin(dev.size());
    const double td =
        best_of(3, [&] { kernels.project_visibility(vis.data(), vertices, dev.data()); });
    const double tt =
        best_of(1, [&] { prt::project_visibility_twin(t, vis.data(), vertices, twin.data()); });
    EXPECT_TRUE(same_bits(dev, twin));
    const double macs = double(vertices) * samples * std::max(shape.rows, 1) * shape.cols;
    std::cout << "[ measure  ] project " << describe(shape, samples)
              << ", 4096 vertices: " << device.info().name << " " << td * 1e3 << " ms ("
              << macs / td * 1e-9 << " G nominal multiply-adds/s: V S N_r N_l / time), twin "
              << tt * 1e3 << " ms\n";
  }
  {
    prt::TransferKernels kernels(device, random_tables(4, 4, 0, 1));
    std::mt19937 rng(89);
    std::vector<Eigen::Matrix3d> rs;
    for (std::size_t v = 0; v < vertices; ++v) rs.push_back(random_rotation(rng));
    const std::vector<float> r = to_row_major_float(rs);
    for (const auto& shape : {std::pair{5, 25}, std::pair{10, 3}}) {
      const int order = shape.first, count = shape.second;  // clang 14 cannot capture bindings
      std::vector<float> data = random_floats(vertices * count * order * order, 97);
      std::vector<float> copy = data;
      const double td =
          best_of(3, [&] { kernels.rotate_sh(order, r.data(), vertices, count, data.data()); });
      const double tt =
          best_of(1, [&] { prt::rotate_sh_twin(order, r.data(), vertices, count, copy.data()); });
      std::cout << "[ measure  ] rotate order " << order << " x " << count
                << " vectors, 4096 vertices: " << device.info().name << " " << td * 1e3
                << " ms, twin " << tt * 1e3 << " ms\n";
    }
  }
  {
    prt::TransferKernels kernels(device, random_tables(4, 4, 0, 1));
    const int width = 300;
    const GatherCase g = random_gather(vertices, samples, width, 0.4, 101);
    kernels.set_gather_source(g.triangles.data(), g.triangles.size() / 3, g.prev.data(),
                              g.vertex_count, width);
    std::vector<float> dev(vertices * width), twin(dev.size());
    const double td = best_of(
        3, [&] { kernels.gather_hits(g.hits.data(), vertices, samples, 0.001f, dev.data()); });
    const double tt = best_of(1, [&] {
      prt::gather_hits_twin(g.hits.data(), vertices, samples, g.triangles.data(), g.prev.data(),
                            width, 0.001f, twin.data());
    });
    EXPECT_TRUE(same_bits(dev, twin));
    std::cout << "[ measure  ] gather width 300, 40% hits, 4096 vertices x 1024 samples: "
              << device.info().name << " " << td * 1e3 << " ms, twin " << tt * 1e3 << " ms\n";
  }
  for (bool view_op : {false, true}) {
    // The glossy bounce of the benchmark (exit 25 x 25) and its incident twin (view operator),
    // 512 vertices x 1024 samples at 40% hits.
    const GlossyShape shape{25, 25, 25, 5, 1, view_op};
    const std::size_t n = 512;
    const GlossyCase g = random_glossy(shape, 2000, n, samples, 0.4, 103);
    prt::TransferKernels kernels(device, g.tables);
    kernels.set_glossy_source(g.src);
    std::vector<float> dev(n * 625), twin(dev.size());
    const double td = best_of(3, [&] { kernels.glossy_gather(g.hits.data(), 0, n, dev.data()); });
    const double tt = seconds(
        [&] { prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), 0, n, twin.data()); });
    EXPECT_TRUE(same_bits(dev, twin));
    std::cout << "[ measure  ] glossy gather 25x25" << (view_op ? " with view operator" : "")
              << ", 40% hits, 512 vertices x 1024 samples: " << device.info().name << " "
              << td * 1e3 << " ms (" << 0.4 * n * samples / td * 1e-6 << " M hits/s), twin "
              << tt * 1e3 << " ms\n";
  }
}

// ---- Double accumulation ----

TEST(TransferKernelsDouble, ParseAndToStringRoundTrip) {
  for (prt::Accumulation a : {prt::Accumulation::Float, prt::Accumulation::Double})
    EXPECT_EQ(prt::parse_accumulation(prt::to_string(a)), a);
  EXPECT_STREQ(prt::to_string(prt::Accumulation::Float), "float");
  EXPECT_STREQ(prt::to_string(prt::Accumulation::Double), "double");
  try {
    prt::parse_accumulation("half");
    FAIL() << "parse_accumulation(\"half\") did not throw";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), "accumulate");
    EXPECT_TRUE(e.is_value());
    EXPECT_NE(e.problem().find("half"), std::string::npos) << e.what();
    EXPECT_NE(e.problem().find("float|double"), std::string::npos) << e.what();
  }
}

// PoCL (the CI device) supports doubles on its CPU devices; the double tests below rely on it, so
// a PoCL without them FAILS here. A device without doubles refuses the double kernels with the
// documented InputError (the others build them in the tests below).
TEST(TransferKernelsDouble, SupportedOnPocl) {
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device: install an OpenCL ICD (CI uses PoCL)";
  int pocl = 0;
  const auto t = random_tables(4, 4, 0, 1);
  for (auto& device : devices) {
    const bool is_pocl =
        device.info().platform.find("Portable Computing Language") != std::string::npos;
    if (is_pocl) {
      ++pocl;
      EXPECT_TRUE(prt::supports_double(device)) << device.info().name;
    }
    if (!prt::supports_double(device)) {
      try {
        prt::TransferKernels k(device, t, prt::Accumulation::Double);
        ADD_FAILURE() << device.info().name << ": Double without fp64 did not throw";
      } catch (const prt::InputError& e) {
        EXPECT_EQ(e.subject(), "accumulate");
    EXPECT_TRUE(e.is_value());
        EXPECT_NE(e.problem().find(device.info().name), std::string::npos) << e.what();
      }
    }
  }
  EXPECT_GT(pocl, 0) << "no PoCL device (the CI device) among the OpenCL devices";
}

// The device of the double tests: the one with the most compute units among those with doubles
// (PoCL's "pthread"), or null. One device: each kernel build costs ~0.5 s on PoCL without its
// kernel cache, and the float tests above already compare devices.
prt::cl::Device* double_device(std::vector<prt::cl::Device>& devices) {
  prt::cl::Device* best = nullptr;
  for (auto& d : devices)
    if (prt::supports_double(d) && (!best || d.info().compute_units > best->info().compute_units))
      best = &d;
  return best;
}

// Sample counts of the double tests: one partial block, one whole block, and 2500 = two whole
// blocks and a partial one (S > kSumBlock).
const int kDoubleSampleCounts[] = {7, 1024, 2500};

TEST(TransferKernelsDouble, ProjectKernelMatchesTwinBitForBit) {
  static_assert(prt::kSumBlock < 2500, "2500 samples must span several blocks");
  auto devices = all_devices();
  prt::cl::Device* device = double_device(devices);
  ASSERT_NE(device, nullptr) << "no OpenCL device with doubles (CI uses PoCL)";
  const std::size_t vertices = 13;  // not a multiple of the work-group size
  // Vectors (16 lanes) and matrices (row blocks); 4-lane vectors: MillionSamples below.
  for (const Shape& shape : {Shape{25, 0}, Shape{25, 9}}) {
    for (int samples : kDoubleSampleCounts) {
      const auto t = random_tables(samples, shape.cols, shape.rows, 131);
      const auto vis = random_visibility(vertices, samples, 0.6, 137);
      std::vector<float> twin(out_floats(t, vertices));
      prt::project_visibility_twin(t, vis.data(), vertices, twin.data(), prt::Accumulation::Double);
      // The double twin against the double reference: one float rounding of the result, the
      // products' own rounding (one, for matrices; none for vectors, whose terms are y), and
      // the double sum (gamma_{S+1} at 2^-53, negligible: 2^-53 (S + 1) < 2^-40).
      std::vector<double> ref, bound;
      project_double(t, vis, vertices, ref, bound);
      for (std::size_t i = 0; i < twin.size(); ++i) {
        const double abs_sum = bound[i] / gamma_n(static_cast<std::size_t>(samples) + 1);
        const double tol =
            kFloatU * std::abs(ref[i]) + (shape.rows > 0 ? kFloatU : 0x1p-40) * abs_sum;
        ASSERT_LE(std::abs(double(twin[i]) - ref[i]), tol)
            << describe(shape, samples) << ", element " << i;
      }
      prt::TransferKernels kernels(*device, t, prt::Accumulation::Double);
      std::vector<float> dev(twin.size(), -1.0f);
      kernels.project_visibility(vis.data(), vertices, dev.data());
      const std::size_t at = first_difference(dev, twin);
      EXPECT_EQ(at, twin.size()) << device->info().name << ", " << describe(shape, samples)
                                 << ": element " << at << ": device " << dev[at] << ", twin "
                                 << twin[at];
    }
  }
}

TEST(TransferKernelsDouble, GatherKernelMatchesTwinBitForBit) {
  auto devices = all_devices();
  prt::cl::Device* device = double_device(devices);
  ASSERT_NE(device, nullptr) << "no OpenCL device with doubles (CI uses PoCL)";
  const float scale = 1.0f / 1024.0f * 0.9f;
  const std::size_t vertices = 13;
  prt::TransferKernels kernels(*device, random_tables(4, 4, 0, 1), prt::Accumulation::Double);
  // One lane block per work item (width 3, mostly padding) and four (300).
  for (int width : {3, 300}) {
    for (int samples : kDoubleSampleCounts) {
      const GatherCase g = random_gather(vertices, samples, width, 0.5, 139);
      std::vector<float> twin(vertices * width), dev(twin.size(), -1.0f);
      prt::gather_hits_twin(g.hits.data(), vertices, samples, g.triangles.data(),
                            g.triangles.size() / 3, g.prev.data(), g.vertex_count, width, scale,
                            twin.data(), prt::Accumulation::Double);
      kernels.set_gather_source(g.triangles.data(), g.triangles.size() / 3, g.prev.data(),
                                g.vertex_count, width);
      kernels.gather_hits(g.hits.data(), vertices, samples, scale, dev.data());
      const std::size_t at = first_difference(dev, twin);
      EXPECT_EQ(at, twin.size()) << device->info().name << ", width " << width << ", S " << samples
                                 << ": element " << at << ": device " << dev[at] << ", twin "
                                 << twin[at];
    }
  }
}

TEST(TransferKernelsDouble, GlossyKernelMatchesTwinBitForBit) {
  auto devices = all_devices();
  prt::cl::Device* device = double_device(devices);
  ASSERT_NE(device, nullptr) << "no OpenCL device with doubles (CI uses PoCL)";
  // Exit 25 x 25 (the benchmark's) and incident 16 x 16 with the view operator.
  for (const GlossyShape& shape :
       {GlossyShape{25, 25, 25, 5, 1, false}, GlossyShape{16, 16, 16, 4, 1, true}}) {
    for (int samples : {7, 2500}) {
      const std::size_t V = 30, first = 3, n = 9;
      const GlossyCase g = random_glossy(shape, V, n, samples, 0.7, 149);
      const std::size_t per = static_cast<std::size_t>(shape.channels) * shape.rows * shape.cols;
      std::vector<float> twin(n * per);
      prt::glossy_gather_twin(g.src, g.tables, g.hits.data(), first, n, twin.data(),
                              prt::Accumulation::Double);
      prt::TransferKernels kernels(*device, g.tables, prt::Accumulation::Double);
      kernels.set_glossy_source(g.src);
      std::vector<float> dev(twin.size(), -1.0f);
      kernels.glossy_gather(g.hits.data(), first, n, dev.data());
      const std::size_t at = first_difference(dev, twin);
      EXPECT_EQ(at, twin.size()) << device->info().name << ", " << describe(shape, samples)
                                 << ": element " << at << ": device " << dev[at] << ", twin "
                                 << twin[at];
    }
  }
}

// A million near-constant terms (the case of tests/bake/bake_test.cpp BakeExtremes, where float sums
// drift): project_visibility vectors with every sample visible, so each term is a table entry
// and the exact sum is the long double sum of the entries (exact: entries in [0.05, 0.75] have
// ulps >= 2^-28, sums stay below 2^20, 48 bits < long double's 64). Double mode is within one
// float rounding (2^-24 relative; 2^-23 asserted) and beats float mode; kernel == twin in both.
TEST(TransferKernelsDouble, MillionSamplesWithinAFloatRounding) {
  auto devices = all_devices();
  prt::cl::Device* device = double_device(devices);
  ASSERT_NE(device, nullptr) << "no OpenCL device with doubles (CI uses PoCL)";
  const int samples = 1000000;
  const int cols = 4;  // one 4-lane vector: no padding of the 16 MB table
  prt::ProjectionTables t;
  t.samples = samples;
  t.cols = cols;
  t.y.resize(static_cast<std::size_t>(samples) * cols);
  const float base[cols] = {0.1f, 0.3f, 1.0f / 3.0f, 0.7f};
  std::mt19937 rng(151);
  std::uniform_real_distribution<float> noise(-0.05f, 0.05f);
  for (int k = 0; k < samples; ++k) {
    for (int j = 0; j < cols; ++j)
      t.y[static_cast<std::size_t>(k) * cols + j] = base[j] * (1.0f + noise(rng));
  }
  const std::vector<std::uint8_t> vis(static_cast<std::size_t>(samples), 1);
  std::vector<long double> exact(cols, 0.0L);
  for (int k = 0; k < samples; ++k)
    for (int j = 0; j < cols; ++j) exact[j] += t.y[static_cast<std::size_t>(k) * cols + j];
  std::vector<float> twin_f(cols), twin_d(cols);
  prt::project_visibility_twin(t, vis.data(), 1, twin_f.data(), prt::Accumulation::Float);
  prt::project_visibility_twin(t, vis.data(), 1, twin_d.data(), prt::Accumulation::Double);
  double err_f = 0, err_d = 0;  // relative, largest over the columns
  for (int j = 0; j < cols; ++j) {
    err_f = std::max(err_f, static_cast<double>(std::abs((twin_f[j] - exact[j]) / exact[j])));
    err_d = std::max(err_d, static_cast<double>(std::abs((twin_d[j] - exact[j]) / exact[j])));
  }
  std::cout << "[ measure  ] 10^6 near-constant terms, relative error against the exact sum: "
            << "float " << err_f << " (" << err_f / kFloatU << " u), double " << err_d << " ("
            << err_d / kFloatU << " u), u = 2^-24\n";
  EXPECT_LE(err_d, 2 * kFloatU);
  EXPECT_LT(err_d, err_f);
  for (prt::Accumulation acc : {prt::Accumulation::Float, prt::Accumulation::Double}) {
    prt::TransferKernels kernels(*device, t, acc);
    std::vector<float> dev(cols, -1.0f);
    kernels.project_visibility(vis.data(), 1, dev.data());
    EXPECT_TRUE(same_bits(dev, acc == prt::Accumulation::Double ? twin_d : twin_f))
        << prt::to_string(acc);
  }
}

// Median of `runs` timed calls after one untimed (PoCL compiles the work-group function on the
// first launch).
template <class F>
double median_of(int runs, F&& f) {
  f();
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) t.push_back(seconds(f));
  std::sort(t.begin(), t.end());
  return t[t.size() / 2];
}

TEST(TransferKernelsDouble, ProjectVectorsTimings) {
  // The bake's batch shape (as TransferKernels.Timings): vectors N_l = 25, 4096 vertices x 1024
  // samples, whole calls on the device with the most compute units. Reported, not asserted.
  auto devices = all_devices();
  ASSERT_FALSE(devices.empty()) << "no OpenCL device";
  prt::cl::Device& device = fastest(devices);
  ASSERT_TRUE(prt::supports_double(device)) << device.info().name;
  const std::size_t vertices = 4096;
  const int samples = 1024;
  const auto vis = random_visibility(vertices, samples, 0.6, 157);
  const auto t = random_tables(samples, 25, 0, 163);
  double ms[2] = {};
  for (prt::Accumulation acc : {prt::Accumulation::Float, prt::Accumulation::Double}) {
    prt::TransferKernels kernels(device, t, acc);
    std::vector<float> dev(out_floats(t, vertices)), twin(dev.size());
    ms[acc == prt::Accumulation::Double] =
        1e3 * median_of(9, [&] { kernels.project_visibility(vis.data(), vertices, dev.data()); });
    prt::project_visibility_twin(t, vis.data(), vertices, twin.data(), acc);
    EXPECT_TRUE(same_bits(dev, twin)) << prt::to_string(acc);
  }
  std::cout << "[ measure  ] project vectors N_l=25, 4096 vertices x 1024 samples, median of 9: "
            << device.info().name << " float " << ms[0] << " ms, double " << ms[1] << " ms\n";
}

}  // namespace
