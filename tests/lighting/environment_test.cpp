// Tests for host/lighting/environment.h: loading maps (every refusal names the path: missing,
// truncated, not 2:1, large negative pixels; small negatives clamped), the built-in environment
// (its function, its map, its projection), SH lighting of maps (constant map, band-limited
// map against the exact projection with a derived midpoint-rule bound and its O(1/H^2)
// convergence), the up-axis rotations and evaluate_lighting. Maps are written with
// host/io/image_io.h into a per-test temporary directory.
#include "host/lighting/environment.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/io/image_io.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "render/cpu/shading.h"
#include "tests/test_maps.h"
#include "tests/test_support.h"

namespace {

using prt::Image;
using prt::lighting::Environment;
using prt::lighting::Lighting;
using namespace prt::test;  // NOLINT(google-build-using-namespace)

constexpr double kPi = std::numbers::pi;

// Float rounding of coefficients of magnitude <= 4 (2^-24 relative), summed over at most 25 basis
// functions of magnitude <= 1: below 1e-5 with margin.
constexpr double kFloatTolerance = 1e-5;

Image constant_map(int w, int h, float r, float g, float b) {
  Image m;
  m.width = w;
  m.height = h;
  m.rgb.resize(3 * static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
  for (std::size_t q = 0; q < m.rgb.size(); q += 3) {
    m.rgb[q] = r;
    m.rgb[q + 1] = g;
    m.rgb[q + 2] = b;
  }
  return m;
}

// The function documented above default_environment in render/cpu/shading.cpp, written out again.
Eigen::Vector3d documented_sky(const Eigen::Vector3d& s) {
  const Eigen::Vector3d sky(0.55, 0.65, 0.85), sun(0.8, 0.65, 0.45);
  const double h = 0.5 * (1.0 + s.dot(Eigen::Vector3d(0.4, 0.3, 0.85).normalized()));
  return sky * (0.7 + 0.3 * s.z()) + sun * std::pow(h, 4);
}

std::vector<Eigen::Vector3d> directions(int count) {
  std::vector<Eigen::Vector3d> out;
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < count; ++i) {  // Fibonacci sphere
    const double z = 1.0 - 2.0 * (i + 0.5) / count, rho = std::sqrt(1.0 - z * z);
    out.emplace_back(rho * std::cos(golden * i), rho * std::sin(golden * i), z);
  }
  out.emplace_back(0, 0, 1);
  out.emplace_back(0, 0, -1);
  return out;
}

class EnvironmentFiles : public TempDirTest {
 protected:
  EnvironmentFiles() : TempDirTest("environment") {}
};

// A delta-like light: a disc of angular radius kSharpRadius around `centre` at kSharpValue, the
// rest of the map black, at W x H = 256 x 128 (a pixel is 1.4 degrees).
constexpr double kSharpRadius = 4.0 * kPi / 180.0;
constexpr float kSharpValue = 1000.0f;
Environment sharp_light(const Eigen::Vector3d& centre) {
  Image m = constant_map(256, 128, 0, 0, 0);
  for (int y = 0; y < m.height; ++y)
    for (int x = 0; x < m.width; ++x) {
      const Eigen::Vector3d s =
          prt::sh::equirect_direction((x + 0.5) / m.width, (y + 0.5) / m.height).normalized();
      if (std::acos(std::clamp(s.dot(centre.normalized()), -1.0, 1.0)) <= kSharpRadius)
        for (int c = 0; c < 3; ++c) m.pixel(x, y)[c] = kSharpValue;
    }
  return Environment{"sharp", std::move(m), false};
}

// ---- Loading -----------------------------------------------------------------------------------

TEST_F(EnvironmentFiles, LoadsExrAndHdr) {
  const Image m = constant_map(16, 8, 0.5f, 0.25f, 2.0f);  // exact in half and in RGBE
  prt::write_exr(path("sky.exr"), m);
  prt::write_hdr(path("sky.hdr"), m);
  for (const std::string name : {"sky.exr", "sky.hdr"}) {
    const Environment env = prt::lighting::load_environment(path(name));
    EXPECT_EQ(env.name, path(name));
    EXPECT_FALSE(env.builtin);
    EXPECT_EQ(env.map.width, 16);
    EXPECT_EQ(env.map.height, 8);
    EXPECT_EQ(env.map.rgb, m.rgb) << name;
  }
}

TEST_F(EnvironmentFiles, MissingFileIsRefusedNamingThePath) {
  expect_input_error([&] { prt::lighting::load_environment(path("absent.exr")); },
                     path("absent.exr"), "cannot open");
}

TEST_F(EnvironmentFiles, TruncatedFilesAreRefused) {
  const Image m = constant_map(64, 32, 1.0f, 0.5f, 0.25f);
  prt::write_exr(path("full.exr"), m, prt::ExrCompression::None);
  prt::write_hdr(path("full.hdr"), m);
  for (const std::string ext : {"exr", "hdr"}) {
    const std::string bytes = read_bytes(path("full." + ext));
    ASSERT_GT(bytes.size(), 200u);
    const std::string cut = path("cut." + ext);
    write_bytes(cut, bytes.substr(0, bytes.size() / 2));
    expect_input_error([&] { prt::lighting::load_environment(cut); }, cut, "");
  }
}

TEST_F(EnvironmentFiles, MapThatIsNotTwoToOneIsRefused) {
  for (const auto& [w, h] : {std::pair{16, 16}, std::pair{17, 8}, std::pair{8, 16}}) {
    prt::write_exr(path("square.exr"), constant_map(w, h, 1, 1, 1));
    expect_input_error([&] { prt::lighting::load_environment(path("square.exr")); },
                       path("square.exr"), "not an equirectangular map");
  }
}

TEST_F(EnvironmentFiles, LargeNegativePixelsAreRefusedSmallOnesClamped) {
  Image m = constant_map(8, 4, 1.0f, 1.0f, 1.0f);
  // -1/1024 ~ -9.8e-4 (exact in half): within kNegativeTolerance = 1e-3 of the largest value 1.
  m.pixel(3, 1)[2] = -1.0f / 1024.0f;
  prt::write_exr(path("small.exr"), m);
  const Environment env = prt::lighting::load_environment(path("small.exr"));
  EXPECT_EQ(env.map.pixel(3, 1)[2], 0.0f);
  EXPECT_EQ(*std::min_element(env.map.rgb.begin(), env.map.rgb.end()), 0.0f);

  // -1/512 ~ -2e-3 is twice the tolerance: refused, with where it is.
  m.pixel(5, 2)[0] = -1.0f / 512.0f;
  prt::write_exr(path("large.exr"), m);
  expect_input_error([&] { prt::lighting::load_environment(path("large.exr")); }, path("large.exr"),
                     "negative");
  expect_input_error([&] { prt::lighting::load_environment(path("large.exr")); }, path("large.exr"),
                     "x 5, y 2");
  // Scaled with the map: the same pixel is tolerated in a map 4x brighter.
  for (float& v : m.rgb)
    if (v > 0) v = 4.0f;
  prt::write_exr(path("bright.exr"), m);
  EXPECT_EQ(prt::lighting::load_environment(path("bright.exr")).map.pixel(5, 2)[0], 0.0f);
}

// A pixel near float's largest value would make the SH lighting overflow float (the renderer
// drew 64% black, the reference printed inf): refused naming the pixel; 1e29 is accepted.
TEST_F(EnvironmentFiles, RadianceThatWouldOverflowTheLightingIsRefused) {
  // Radiance .hdr (RGBE) holds values up to about 1.7e38; the EXR writer stores half floats.
  Image m = constant_map(8, 4, 1.0f, 1.0f, 1.0f);
  m.pixel(6, 1)[1] = 1e35f;
  prt::write_hdr(path("huge.hdr"), m);
  expect_input_error([&] { prt::lighting::load_environment(path("huge.hdr")); }, path("huge.hdr"),
                     "(x 6, y 1) is above 1e30: its SH lighting would overflow float");
  m.pixel(6, 1)[1] = 1e29f;
  prt::write_hdr(path("bright.hdr"), m);
  const Environment env = prt::lighting::load_environment(path("bright.hdr"));
  const prt::lighting::Lighting l = prt::lighting::environment_lighting(env, 10);
  for (float c : l.rgb) EXPECT_TRUE(std::isfinite(c));
}

// ---- The built-in environment ------------------------------------------------------------------

TEST(EnvironmentBuiltin, RadianceIsTheDocumentedFunction) {
  for (const Eigen::Vector3d& s : directions(500)) {
    const Eigen::Vector3d got = prt::lighting::default_environment_radiance(s);
    EXPECT_LT((got - documented_sky(s)).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_GE(got.minCoeff(), 0.0);
  }
}

TEST(EnvironmentBuiltin, MapSamplesPixelCentres) {
  const Image m = prt::lighting::default_environment_map(32, 16);
  ASSERT_EQ(m.width, 32);
  ASSERT_EQ(m.height, 16);
  ASSERT_EQ(m.rgb.size(), 3u * 32u * 16u);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 32; ++x) {
      const Eigen::Vector3d s = prt::sh::equirect_direction((x + 0.5) / 32, (y + 0.5) / 16);
      const Eigen::Vector3d want = documented_sky(s.normalized());
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(m.pixel(x, y)[c], want[c], 1e-6);
    }
  // Row 0 is the zenith (brighter), the last row the nadir.
  EXPECT_GT(m.pixel(0, 0)[2], m.pixel(0, 15)[2]);
  EXPECT_THROW(prt::lighting::default_environment_map(0, 16), std::invalid_argument);
  EXPECT_THROW(prt::lighting::default_environment_map(32, -1), std::invalid_argument);
}

TEST(EnvironmentBuiltin, BuiltinIsTheDefaultMapAndExactLighting) {
  const Environment env = prt::lighting::builtin_environment();
  EXPECT_EQ(env.name, "built-in sky");
  EXPECT_TRUE(env.builtin);
  EXPECT_EQ(env.map.width, prt::lighting::kDefaultMapWidth);
  EXPECT_EQ(env.map.height, prt::lighting::kDefaultMapHeight);
  EXPECT_EQ(env.map.rgb, prt::lighting::default_environment_map(prt::lighting::kDefaultMapWidth,
                                                                prt::lighting::kDefaultMapHeight)
                             .rgb);
  for (int order : {1, 3, 5, 8}) {
    const Lighting l = prt::lighting::environment_lighting(env, order);
    EXPECT_EQ(l.order, order);
    EXPECT_EQ(l.rgb, prt::lighting::default_environment(order).rgb) << "order " << order;
  }
}

// Exact at low orders too: default_environment(order) is the truncation of the order-8
// projection (the quadrature is exact at every order, so coefficients agree).
TEST(EnvironmentBuiltin, LowOrdersAreTruncationsOfTheExactProjection) {
  const Lighting high = prt::lighting::default_environment(8);
  for (int order = 1; order <= 5; ++order) {
    const Lighting low = prt::lighting::default_environment(order);
    const std::size_t n = static_cast<std::size_t>(order * order);
    for (std::size_t c = 0; c < 3; ++c)
      for (std::size_t j = 0; j < n; ++j)
        EXPECT_NEAR(low.rgb[c * n + j], high.rgb[c * 64 + j], 1e-6)
            << "order " << order << " channel " << c << " coefficient " << j;
  }
}

TEST(EnvironmentBuiltin, EvaluateLightingOfOrder5IsTheFunction) {
  // The function has band 4: the order-5 sum is the function itself, up to float coefficients.
  const Lighting l = prt::lighting::default_environment(5);
  for (const Eigen::Vector3d& s : directions(400)) {
    const Eigen::Vector3d got = prt::lighting::evaluate_lighting(l, s);
    const Eigen::Vector3d want = prt::lighting::default_environment_radiance(s);
    EXPECT_LT((got - want).cwiseAbs().maxCoeff(), kFloatTolerance);
    // Not normalised first: evaluate_lighting normalises.
    EXPECT_LT((prt::lighting::evaluate_lighting(l, 3.0 * s) - got).cwiseAbs().maxCoeff(), 1e-12);
  }
}

// The sampled map projected by project_equirect against the exact projection. Bound: the map is
// the midpoint rule in theta on cells of h = pi / H (azimuth exact: |m| < W), whose error per
// coefficient is at most (h^2 / 24) int_S^2 max |d^2/dtheta^2 (L y_i)| ds. Along a meridian
// L y_i is a trigonometric polynomial of degree <= band(L) + (order - 1), so by Bernstein's
// inequality |g''| <= deg^2 max |L| max |y_i|, with max |y_i| <= sqrt((2 l + 1) / (4 pi)) for
// band l <= order - 1. Loose but derived; the measured error is also checked to fall like
// 1 / H^2 (a half-pixel shift would make it 1 / H).
double midpoint_bound(int order, int band, double max_l, int height) {
  const double h = kPi / height, degree = band + (order - 1.0);
  const double max_y = std::sqrt((2.0 * (order - 1) + 1.0) / (4.0 * kPi));
  return h * h / 24.0 * 4.0 * kPi * degree * degree * max_l * max_y;
}
// The default environment: band 4, max |L| <= 0.85 + 0.8 (sky plus sun, blue channel).
double default_bound(int order, int height) { return midpoint_bound(order, 4, 0.85 + 0.8, height); }

double map_projection_error(int order, int width, int height) {
  prt::lighting::Environment env{"sampled", prt::lighting::default_environment_map(width, height),
                                 false};
  const Lighting got = prt::lighting::environment_lighting(env, order);
  const Lighting want = prt::lighting::default_environment(order);
  EXPECT_EQ(got.rgb.size(), want.rgb.size());
  double worst = 0;
  for (std::size_t q = 0; q < want.rgb.size(); ++q)
    worst = std::max(worst, std::abs(double{got.rgb[q]} - double{want.rgb[q]}));
  return worst;
}

TEST(EnvironmentLighting, SampledDefaultMapMatchesExactProjection) {
  const int order = 5;
  const double coarse = map_projection_error(order, 256, 128);
  const double fine = map_projection_error(order, 512, 256);
  EXPECT_LT(coarse, default_bound(order, 128));
  EXPECT_LT(fine, default_bound(order, 256));
  // Second order: halving h divides the error by ~4 (3 leaves room for float rounding).
  EXPECT_GT(coarse / fine, 3.0) << "coarse " << coarse << " fine " << fine;
}

TEST(EnvironmentLighting, ConstantMapIsCoefficientZero) {
  const float c[3] = {0.75f, 1.5f, 0.125f};
  const Environment env{"constant", constant_map(64, 32, c[0], c[1], c[2]), false};
  const int order = 4;
  const Lighting l = prt::lighting::environment_lighting(env, order);
  ASSERT_EQ(l.order, order);
  ASSERT_EQ(l.rgb.size(), 48u);
  for (std::size_t ch = 0; ch < 3; ++ch) {
    // Exact solid-angle weights: coefficient 0 to float rounding.
    EXPECT_NEAR(l.rgb[ch * 16], c[ch] * 2.0 * std::sqrt(kPi), kFloatTolerance);
    // The others: zero up to the midpoint rule in theta (m != 0 exactly zero: uniform azimuths).
    for (std::size_t j = 1; j < 16; ++j) {
      EXPECT_NEAR(l.rgb[ch * 16 + j], 0.0, midpoint_bound(order, 0, c[ch], 32));
      if (j != 2 && j != 6 && j != 12) {
        EXPECT_NEAR(l.rgb[ch * 16 + j], 0.0, kFloatTolerance) << "coefficient " << j;
      }
    }
  }
}

TEST(EnvironmentLighting, BadOrdersAndSizesAreRefused) {
  const Environment env = prt::lighting::builtin_environment();
  expect_input_error([&] { prt::lighting::environment_lighting(env, 0); }, "lighting", "order 0");
  const Environment map{"m", constant_map(8, 4, 1, 1, 1), false};
  expect_input_error([&] { prt::lighting::environment_lighting(map, prt::sh::kMaxOrder + 1); },
                     "lighting", "outside");
  Lighting l = prt::lighting::default_environment(3);
  l.rgb.pop_back();
  expect_input_error([&] { prt::lighting::evaluate_lighting(l, Eigen::Vector3d::UnitZ()); },
                     "lighting", "needs 27");
  const Lighting ok = prt::lighting::default_environment(3);
  EXPECT_THROW(prt::lighting::evaluate_lighting(ok, Eigen::Vector3d::Zero()),
               std::invalid_argument);
}

// ---- Up axis -----------------------------------------------------------------------------------

// ---- Ringing windows ---------------------------------------------------------------------------

TEST(EnvironmentWindow, ScalesEveryBandByTheWindowFactor) {
  constexpr int kOrder = 6;
  for (const Environment& env :
       {prt::lighting::builtin_environment(), sharp_light(Eigen::Vector3d(1, 1, 0.5))}) {
    const Lighting plain = prt::lighting::environment_lighting(env, kOrder);
    EXPECT_EQ(prt::lighting::environment_lighting(env, kOrder, prt::sh::Window::None).rgb,
              plain.rgb);
    for (prt::sh::Window w : {prt::sh::Window::Hanning, prt::sh::Window::Lanczos}) {
      const Lighting windowed = prt::lighting::environment_lighting(env, kOrder, w);
      ASSERT_EQ(windowed.rgb.size(), plain.rgb.size());
      for (std::size_t c = 0; c < 3; ++c)
        for (int j = 0; j < kOrder * kOrder; ++j) {
          const std::size_t i = c * kOrder * kOrder + static_cast<std::size_t>(j);
          const double f = prt::sh::window_factor(w, prt::sh::band_of(j), kOrder);
          EXPECT_NEAR(windowed.rgb[i], plain.rgb[i] * f, kFloatTolerance * std::abs(plain.rgb[i]))
              << env.name << " " << prt::sh::to_string(w) << " " << i;
        }
    }
  }
}

// The SH reconstruction of a delta-like light rings: it goes negative around the light. A
// window trades that for blur, so its negative lobe is shallower; the light's own direction
// stays the brightest. Order 8, minimum over 4000 directions of the red channel.
TEST(EnvironmentWindow, HanningAndLanczosReduceTheRingingOfASharpLight) {
  constexpr int kOrder = 8;
  const Eigen::Vector3d centre = Eigen::Vector3d(0.3, -0.5, 0.8).normalized();
  const Environment env = sharp_light(centre);
  const std::vector<Eigen::Vector3d> dirs = directions(4000);
  struct Extremes {
    double min, max, at_centre;
  };
  const auto extremes = [&](prt::sh::Window w) {
    const Lighting l = prt::lighting::environment_lighting(env, kOrder, w);
    Extremes e{1e300, -1e300, prt::lighting::evaluate_lighting(l, centre)[0]};
    for (const Eigen::Vector3d& s : dirs) {
      const double v = prt::lighting::evaluate_lighting(l, s)[0];
      e.min = std::min(e.min, v);
      e.max = std::max(e.max, v);
    }
    return e;
  };
  const Extremes none = extremes(prt::sh::Window::None);
  const Extremes hanning = extremes(prt::sh::Window::Hanning);
  const Extremes lanczos = extremes(prt::sh::Window::Lanczos);
  // Unwindowed, the negative lobe is a sizeable fraction of the peak (not rounding).
  ASSERT_LT(none.min, -0.05 * none.at_centre);
  EXPECT_GT(hanning.min, none.min);
  EXPECT_GT(lanczos.min, none.min);
  // Relative to the peak too, at most half as deep (measured: none -0.14 of the peak, Hanning
  // -0.03, Lanczos -0.04; a window that merely scaled everything down would not pass).
  EXPECT_GT(hanning.min / hanning.at_centre, 0.5 * none.min / none.at_centre);
  EXPECT_GT(lanczos.min / lanczos.at_centre, 0.5 * none.min / none.at_centre);
  for (const Extremes& e : {none, hanning, lanczos}) EXPECT_GE(e.at_centre, 0.99 * e.max);
}

// scene_lighting is the environment's (windowed) lighting in the world frame of the up axis:
// L_world(up_rotation(up) s) = L_env(s).
TEST(EnvironmentWindow, SceneLightingIsTheRotatedWindowedLighting) {
  constexpr int kOrder = 5;
  const Environment env = sharp_light(Eigen::Vector3d(0.2, 0.4, 0.9));
  for (char up : {'x', 'y', 'z'}) {
    const Lighting env_frame =
        prt::lighting::environment_lighting(env, kOrder, prt::sh::Window::Hanning);
    const Lighting world = prt::lighting::scene_lighting(env, kOrder, up, prt::sh::Window::Hanning);
    const Eigen::Matrix3d q = prt::lighting::up_rotation(up);
    double peak = 0;
    for (const Eigen::Vector3d& s : directions(200))
      peak = std::max(peak, prt::lighting::evaluate_lighting(env_frame, s).norm());
    for (const Eigen::Vector3d& s : directions(200))
      EXPECT_LT((prt::lighting::evaluate_lighting(world, q * s) -
                 prt::lighting::evaluate_lighting(env_frame, s))
                    .norm(),
                kFloatTolerance * peak)
          << up;
  }
}

TEST(EnvironmentUp, MapsZOntoTheAxisAndIsARotation) {
  const struct {
    char axis;
    Eigen::Vector3d z_to, also_from, also_to;  // also_from -> also_to, as documented
  } cases[] = {
      {'z', Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitX()},
      {'y', Eigen::Vector3d::UnitY(), Eigen::Vector3d::UnitY(), -Eigen::Vector3d::UnitZ()},
      {'x', Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitX(), -Eigen::Vector3d::UnitZ()}};
  for (const auto& c : cases) {
    const Eigen::Matrix3d r = prt::lighting::up_rotation(c.axis);
    EXPECT_LT((r * Eigen::Vector3d::UnitZ() - c.z_to).norm(), 1e-15) << c.axis;
    EXPECT_LT((r * c.also_from - c.also_to).norm(), 1e-15) << c.axis;
    EXPECT_LT((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 1e-15) << c.axis;
    EXPECT_NEAR(r.determinant(), 1.0, 1e-15) << c.axis;
  }
  // 'y' is -90 degrees about +x, 'x' +90 degrees about +y.
  EXPECT_LT((prt::lighting::up_rotation('y') -
             Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix())
                .norm(),
            1e-15);
  EXPECT_LT((prt::lighting::up_rotation('x') -
             Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitY()).toRotationMatrix())
                .norm(),
            1e-15);
}

TEST(EnvironmentUp, OtherLettersAreRefused) {
  for (char c : {'w', 'X', '-', '\0'})
    expect_input_error([&] { prt::lighting::up_rotation(c); }, "up", "x, y or z");
}

TEST(Environment, DownsampleKeepsTheIntegralAndConstants) {
  // A map with a bright sun and a gradient: the solid-angle-weighted sum over the sphere, and so
  // the SH band 0, is the same after a 4x shrink; a constant map stays that constant.
  prt::Image map = sun_map(64, 32, 40, 9, 0.5f, 200.0f, 2);
  for (int y = 0; y < map.height; ++y)
    for (int x = 0; x < map.width; ++x) map.pixel(x, y)[1] += 0.01f * static_cast<float>(y);
  const prt::Image small = prt::lighting::downsample_equirect(map, 4);
  ASSERT_EQ(small.width, 16);
  ASSERT_EQ(small.height, 8);
  const Eigen::MatrixX3d a = prt::sh::project_equirect(1, map), b = prt::sh::project_equirect(1, small);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(b(0, c), a(0, c), 1e-5 * std::abs(a(0, c))) << c;
  prt::Image flat;
  flat.width = 8;
  flat.height = 4;
  flat.rgb.assign(96, 0.25f);
  for (float v : prt::lighting::downsample_equirect(flat, 2).rgb) EXPECT_FLOAT_EQ(v, 0.25f);
  EXPECT_THROW(prt::lighting::downsample_equirect(map, 3), prt::InputError);
  EXPECT_THROW(prt::lighting::downsample_equirect(map, 0), prt::InputError);
}

}  // namespace
