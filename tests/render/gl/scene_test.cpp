// Image-level tests of one frame (render/gl/scene.h) under Xvfb/Mesa: the paper's multi-pass loop
// against the single pass on the 8-bit output, CPCA approaching the uncompressed transfer as
// n' and m_c grow, light rotation against a rotated environment, the background, the
// diagnostic modes, light order 10, transferred-incident files (the incident bake rendered with
// a material against the exit bake of that material, both baked here by prt::bake on a
// generated sphere), and clear errors. Meshes are generated (host/mesh/mesh_gen.h) and transfer is
// built here, so nothing depends on files outside the build.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>
#include <cmath>
#include <numbers>
#include <random>
#include <set>

#include "host/bake/bake.h"
#include "host/core/brdf.h"
#include "host/cpca/cpca.h"
#include "host/cpca/supercluster.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/mesh/mesh_frames.h"
#include "host/mesh/mesh_gen.h"
#include "host/core/sh.h"
#include "host/core/sh_rotation.h"
#include "host/lighting/environment.h"
#include "render/cpu/false_colour.h"
#include "render/gl/gl_context.h"
#include "render/gl/gl_renderer.h"
#include "render/gl/scene.h"

#include "host/cpca/supercluster.h"
#include "render/cpu/shading.h"
#include "render/cpu/tonemap.h"

namespace {

using prt::BakeFile;
using prt::CpcaFile;
using prt::TransferKind;
namespace gl = prt::gl;
namespace render = prt::render;
namespace lighting = prt::lighting;

// One hidden-window context for every test in this file.
class SceneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { context_ = new gl::Context(gl::ContextOptions{}); }
  static void TearDownTestSuite() {
    delete context_;
    context_ = nullptr;
  }
  static gl::Context* context_;
};
gl::Context* SceneTest::context_ = nullptr;

// A bake on a generated sphere (2562 vertices) whose transfer lies in a 4-dimensional space:
// T_p = R_0 + x_p R_1 + y_p R_2 + z_p R_3, with fixed random matrices R_a offset so that the
// radiance is mostly positive. So global PCA with n' = 3 is exact, and CPCA error falls with
// n' and m_c.
BakeFile sphere_bake(TransferKind kind, int light_order, int exit_order, unsigned seed) {
  BakeFile f;
  f.mesh = prt::make_mesh("sphere");
  prt::compute_frames(f.mesh);
  prt::BakeHeader& h = f.header;
  h.kind = kind;
  h.vertices = static_cast<std::uint32_t>(f.mesh.positions.size());
  h.triangles = static_cast<std::uint32_t>(f.mesh.triangles.size());
  h.channels = 1;
  h.light_order = static_cast<std::uint32_t>(light_order);
  h.exit_order = kind == TransferKind::Exit ? static_cast<std::uint32_t>(exit_order) : 0;
  h.rays = 64;
  h.bounces = 0;
  h.material = kind == TransferKind::Exit ? "phong:8" : "lambert";
  h.projection = "ls";
  h.options_json = "{}";
  h.mesh_checksum = prt::mesh_checksum(f.mesh);
  const std::size_t dims = std::size_t{h.rows()} * h.cols();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-0.2f, 0.2f);
  std::vector<float> basis(4 * dims);
  for (float& b : basis) b = u(rng);
  for (std::size_t d = 0; d < dims; d += h.cols() + 1) basis[d] += 1.0f;  // diagonal-ish
  f.transfer.resize(h.vertices * dims);
  for (std::size_t p = 0; p < h.vertices; ++p) {
    const Eigen::Vector3f& x = f.mesh.positions[p];
    const float phi[4] = {1.0f, x.x(), x.y(), x.z()};
    for (std::size_t d = 0; d < dims; ++d) {
      float v = 0;
      for (int a = 0; a < 4; ++a) v += phi[a] * basis[a * dims + d];
      f.transfer[p * dims + d] = v;
    }
  }
  return f;
}

CpcaFile compress(const BakeFile& bake, std::size_t clusters, int pca) {
  prt::cpca::Options o;
  o.clusters = clusters;
  o.pca = pca;
  o.method = prt::cpca::Method::Static;
  o.threads = 1;
  prt::cpca::Stats stats;
  const prt::cpca::Model model = prt::compress_bake(bake, o, &stats);
  return prt::make_cpca_file(bake, model, stats, o, /*keep_reference=*/true);
}

// Maximum absolute difference of two 8-bit images, per channel.
int max_diff(const render::Rgb8Image& a, const render::Rgb8Image& b) {
  EXPECT_EQ(a.rgb.size(), b.rgb.size());
  int m = 0;
  for (std::size_t i = 0; i < std::min(a.rgb.size(), b.rgb.size()); ++i)
    m = std::max(m, std::abs(int{a.rgb[i]} - int{b.rgb[i]}));
  return m;
}

// RMS difference of two float images over pixels, and the RMS of `ref`.
double rms(const std::vector<float>& a) {
  double s = 0;
  for (float x : a) s += double{x} * x;
  return std::sqrt(s / static_cast<double>(std::max<std::size_t>(1, a.size())));
}
double rms_diff(const std::vector<float>& a, const std::vector<float>& b) {
  EXPECT_EQ(a.size(), b.size());
  double s = 0;
  for (std::size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    const double d = double{a[i]} - double{b[i]};
    s += d * d;
  }
  return std::sqrt(s / static_cast<double>(std::max<std::size_t>(1, a.size())));
}

// Pixels (of 3 floats) that are not all zero.
std::size_t covered(const std::vector<float>& img) {
  std::size_t n = 0;
  for (std::size_t i = 0; i + 2 < img.size(); i += 3)
    n += (img[i] != 0 || img[i + 1] != 0 || img[i + 2] != 0) ? 1 : 0;
  return n;
}

gl::FrameSettings settings(gl::Mode mode, bool background = false) {
  gl::FrameSettings s;
  s.mode = mode;
  s.background = background;
  s.camera.azimuth_deg = 35;
  s.camera.elevation_deg = 25;
  return s;
}

constexpr int kSize = 160;

TEST_F(SceneTest, MultipassEqualsSinglepassWithin1Of255On8BitOutput) {
  // The criterion on the display output: 8-bit sRGB at exposure 0 and +1 EV, exit and
  // diffuse files, several light rotations.
  for (const TransferKind kind : {TransferKind::Exit, TransferKind::Diffuse}) {
    const BakeFile bake = sphere_bake(kind, 4, 4, 3);
    const CpcaFile file = compress(bake, 24, 2);
    gl::Scene scene(file, lighting::builtin_environment(), 'z');
    EXPECT_GT(scene.renderer().overdraw(), 1.05) << "clusters should share triangles";
    for (double yaw : {0.0, 70.0, 200.0})
      for (float ev : {0.0f, 1.0f}) {
        gl::FrameSettings s = settings(gl::Mode::Multipass, true);
        s.light = gl::light_rotation(yaw, 30, 'z');
        s.exposure_ev = ev;
        gl::FrameStats ms, ss;
        const render::Rgb8Image multi = scene.render_image(s, kSize, kSize, &ms);
        s.mode = gl::Mode::Singlepass;
        const render::Rgb8Image single = scene.render_image(s, kSize, kSize, &ss);
        const int diff = max_diff(multi, single);
        EXPECT_LE(diff, 1) << "yaw " << yaw << " ev " << ev;
        std::printf(
            "%s yaw %3.0f ev %.0f: max |multipass - singlepass| = %d / 255, overdraw %.2f\n",
            kind == TransferKind::Exit ? "exit   " : "diffuse", yaw, double{ev}, diff, ms.overdraw);
        EXPECT_EQ(ms.draws, 1 + file.model.clusters);
        EXPECT_EQ(ss.draws, 1u);
        EXPECT_DOUBLE_EQ(ms.overdraw, scene.renderer().overdraw());
        std::size_t lit = 0;
        for (std::uint8_t b : multi.rgb) lit += b > 8 ? 1 : 0;
        EXPECT_GT(lit, multi.rgb.size() / 10) << "the image should not be black";
      }
  }
}

// The supercluster mode equals the single pass within 1/255 on the 8-bit output, with the
// file's own grouping and with one made at load for a file that stores none (which says so).
TEST_F(SceneTest, SuperclusterModeEqualsSinglepassWithin1Of255On8BitOutput) {
  const BakeFile bake = sphere_bake(TransferKind::Exit, 4, 4, 3);
  CpcaFile file = compress(bake, 24, 2);
  const std::uint32_t* triangles = file.mesh.triangle_indices();
  for (const bool stored : {false, true}) {
    if (stored) {
      file.supercluster_of = prt::cpca::group_superclusters(
          file.model.assignment, file.model.clusters, triangles, file.mesh.triangles.size(), 4);
      file.header.max_clusters_per_draw = 4;
      file.header.superclusters =
          1 + *std::max_element(file.supercluster_of.begin(), file.supercluster_of.end());
    }
    gl::Scene scene(file, lighting::builtin_environment(), 'z');
    gl::FrameSettings s = settings(gl::Mode::Supercluster, true);
    s.light = gl::light_rotation(70, 30, 'z');
    gl::FrameStats sc, ss;
    const render::Rgb8Image super = scene.render_image(s, kSize, kSize, &sc);
    s.mode = gl::Mode::Singlepass;
    const render::Rgb8Image single = scene.render_image(s, kSize, kSize, &ss);
    const int diff = max_diff(super, single);
    std::printf("%s grouping: %zu draws, overdraw %.3f (per cluster %.3f), max diff %d / 255\n",
                stored ? "stored" : "load-time", sc.draws, sc.overdraw, scene.renderer().overdraw(),
                diff);
    EXPECT_LE(diff, 1);
    EXPECT_EQ(sc.draws, 1 + scene.renderer().superclusters());
    EXPECT_LT(sc.overdraw, scene.renderer().overdraw());
    if (stored) {
      EXPECT_EQ(scene.supercluster_note(), "");
      EXPECT_EQ(scene.renderer().superclusters(), file.header.superclusters);
    } else {
      EXPECT_NE(scene.supercluster_note().find("stores no superclusters"), std::string::npos)
          << scene.supercluster_note();
      EXPECT_EQ(scene.renderer().superclusters(), 1u) << "24 small clusters fit one block";
    }
  }
}

// A mesh near 1e-30 or 1e30 squares its distances past float's range in the camera matrices
// and the shader's view directions; the renderer draws it rescaled by a power of two
// (CpcaRenderer::frame_exponent), so a file scaled by 2^-100 or 2^100 gives the unscaled file's
// image bit for bit, glossy (view-dependent) and diffuse, single- and multi-pass.
TEST_F(SceneTest, ExtremeScalesRenderTheSameImage) {
  for (const TransferKind kind : {TransferKind::Exit, TransferKind::Diffuse}) {
    const CpcaFile file = compress(sphere_bake(kind, 4, 4, 3), 8, 2);
    gl::Scene scene(file, lighting::builtin_environment(), 'z');
    EXPECT_EQ(scene.renderer().frame_exponent(), 0);
    for (const gl::Mode mode : {gl::Mode::Singlepass, gl::Mode::Multipass}) {
      const std::vector<float> ref = scene.render_linear(settings(mode), kSize, kSize);
      ASSERT_GT(covered(ref), ref.size() / 3 / 10);
      for (int e : {-100, 100}) {
        CpcaFile scaled = file;
        for (auto& p : scaled.mesh.positions) p *= std::ldexp(1.0f, e);
        gl::Scene other(scaled, lighting::builtin_environment(), 'z');
        EXPECT_NE(other.renderer().frame_exponent(), 0);
        EXPECT_EQ(other.render_linear(settings(mode), kSize, kSize), ref)
            << to_string(mode) << ", scale 2^" << e;
      }
    }
  }
}

TEST_F(SceneTest, CpcaImageApproachesUncompressedAsPcaAndClustersGrow) {
  const BakeFile bake = sphere_bake(TransferKind::Exit, 3, 3, 5);
  const gl::FrameSettings s0 = settings(gl::Mode::Uncompressed);
  std::vector<float> truth;
  {
    const CpcaFile f = compress(bake, 1, 0);
    gl::Scene scene(f, lighting::builtin_environment(), 'z');
    truth = scene.render_linear(s0, kSize, kSize);
  }
  ASSERT_GT(covered(truth), std::size_t{kSize * kSize / 8});
  const double scale = rms(truth);
  auto error_of = [&](std::size_t clusters, int pca) {
    const CpcaFile f = compress(bake, clusters, pca);
    gl::Scene scene(f, lighting::builtin_environment(), 'z');
    return rms_diff(scene.render_linear(settings(gl::Mode::Multipass), kSize, kSize), truth) /
           scale;
  };
  // n' grows at m_c = 1 (global PCA): the transfer spans 4 dimensions, so n' = 3 is exact up to
  // float rounding and the rasteriser.
  const double e0 = error_of(1, 0), e1 = error_of(1, 1), e2 = error_of(1, 2), e3 = error_of(1, 3);
  std::printf(
      "relative RMS image error against uncompressed: m_c = 1, n' = 0..3: %.2e %.2e "
      "%.2e %.2e\n",
      e0, e1, e2, e3);
  EXPECT_GT(e0, 1e-2);
  EXPECT_LT(e1, e0);
  EXPECT_LT(e2, e1);
  EXPECT_LT(e3, 1e-4) << "4-dimensional data at n' = 3 should be exact";
  // m_c grows at n' = 0 (VQ): the error falls.
  const double v4 = error_of(4, 0), v32 = error_of(32, 0), v256 = error_of(256, 0);
  std::printf(
      "relative RMS image error against uncompressed: n' = 0, m_c = 4, 32, 256: %.2e "
      "%.2e %.2e\n",
      v4, v32, v256);
  EXPECT_LT(v4, e0);
  EXPECT_LT(v32, v4);
  EXPECT_LT(v256, v32);
}

// An equirect map of f(R^T s) for the analytic sky f: the environment rotated by R, sampled.
lighting::Environment rotated_sky(const Eigen::Matrix3d& r, int width) {
  lighting::Environment env;
  env.name = "rotated sky";
  env.map.width = width;
  env.map.height = width / 2;
  env.map.rgb.resize(3 * static_cast<std::size_t>(width) * (width / 2));
  for (int y = 0; y < env.map.height; ++y)
    for (int x = 0; x < env.map.width; ++x) {
      const double th = std::numbers::pi * (y + 0.5) / env.map.height;
      const double ph = 2 * std::numbers::pi * (x + 0.5) / env.map.width;
      const Eigen::Vector3d s(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph),
                              std::cos(th));
      const Eigen::Vector3d c = lighting::default_environment_radiance(r.transpose() * s);
      for (int k = 0; k < 3; ++k) env.map.pixel(x, y)[k] = static_cast<float>(c[k]);
    }
  return env;
}

TEST_F(SceneTest, RotatingTheLightEqualsRotatingTheEnvironment) {
  // Rendering with light rotation R (the SH vector rotated on the CPU) equals rendering an
  // environment map that was itself rotated by R (resampled pixel by pixel), for a general R.
  // The two differ only by the map's projection error (midpoint rule, O(l^2 / H^2) at H = 256:
  // ~1e-4 relative at band 4), so 2e-3 of the image RMS is a safe bound; a wrong rotation
  // convention (R^T instead of R) gives an error of order 1e-1.
  constexpr double kRotationTolerance = 2e-3;
  const BakeFile bake = sphere_bake(TransferKind::Exit, 5, 4, 9);
  const CpcaFile file = compress(bake, 8, 3);
  const Eigen::Matrix3d r =
      (Eigen::AngleAxisd(0.9, Eigen::Vector3d(1, 2, 0.5).normalized())).toRotationMatrix();
  gl::FrameSettings s = settings(gl::Mode::Singlepass);
  std::vector<float> unrotated_map_rotated_light, rotated_map, wrong;
  {
    gl::Scene scene(file, rotated_sky(Eigen::Matrix3d::Identity(), 512), 'z');
    s.light = r;
    unrotated_map_rotated_light = scene.render_linear(s, kSize, kSize);
    s.light = r.transpose();
    wrong = scene.render_linear(s, kSize, kSize);
  }
  {
    gl::Scene scene(file, rotated_sky(r, 512), 'z');
    s.light = Eigen::Matrix3d::Identity();
    rotated_map = scene.render_linear(s, kSize, kSize);
  }
  const double scale = rms(rotated_map);
  ASSERT_GT(scale, 0);
  const double good = rms_diff(unrotated_map_rotated_light, rotated_map) / scale,
               bad = rms_diff(wrong, rotated_map) / scale;
  std::printf("rotated light vs rotated map: relative RMS %.2e (R^T instead: %.2e)\n", good, bad);
  EXPECT_LT(good, kRotationTolerance);
  EXPECT_GT(bad, 10 * kRotationTolerance);
}

TEST_F(SceneTest, LightRotationEqualsCpuShRotationPerVertex) {
  // The frame's lighting is the environment's SH vector rotated by R * up_rotation on the CPU
  // (host/core/sh_rotation.h): checked coefficient by coefficient against sh::Rotation directly.
  const BakeFile bake = sphere_bake(TransferKind::Diffuse, 5, 0, 11);
  const CpcaFile file = compress(bake, 4, 1);
  gl::Scene scene(file, lighting::builtin_environment(), 'y');
  const Eigen::Matrix3d r = gl::light_rotation(40, -20, 'y');
  const lighting::Lighting got = scene.lighting(r);
  const lighting::Lighting env = scene.environment_lighting();
  const prt::sh::Rotation rot(5, r * lighting::up_rotation('y'));
  for (int c = 0; c < 3; ++c) {
    std::vector<double> in(25), out(25);
    for (int j = 0; j < 25; ++j) in[j] = env.rgb[c * 25 + j];
    rot.apply(in.data(), out.data());
    for (int j = 0; j < 25; ++j) EXPECT_NEAR(got.rgb[c * 25 + j], out[j], 1e-5);
  }
}

TEST_F(SceneTest, BackgroundFillsOnlyUncoveredPixels) {
  const BakeFile bake = sphere_bake(TransferKind::Diffuse, 3, 0, 13);
  const CpcaFile file = compress(bake, 4, 1);
  gl::Scene scene(file, lighting::builtin_environment(), 'z');
  const std::vector<float> bare = scene.render_linear(settings(gl::Mode::Singlepass), kSize, kSize);
  const std::vector<float> with_bg =
      scene.render_linear(settings(gl::Mode::Singlepass, true), kSize, kSize);
  const std::size_t mesh_pixels = covered(bare);
  ASSERT_GT(mesh_pixels, std::size_t{kSize * kSize / 10});
  ASSERT_LT(mesh_pixels, std::size_t{kSize * kSize * 9 / 10});
  EXPECT_EQ(covered(with_bg), std::size_t{kSize * kSize}) << "the sky is positive everywhere";
  for (std::size_t i = 0; i < bare.size(); i += 3) {
    const bool mesh = bare[i] != 0 || bare[i + 1] != 0 || bare[i + 2] != 0;
    if (!mesh) continue;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(with_bg[i + k], bare[i + k]) << "pixel " << i / 3;
    }
  }
}

TEST_F(SceneTest, ClusterModeShowsThePaletteAndErrorModeTheHeatMap) {
  const BakeFile bake = sphere_bake(TransferKind::Exit, 3, 3, 17);
  const CpcaFile file = compress(bake, 6, 1);
  gl::Scene scene(file, lighting::builtin_environment(), 'z');
  // Exposure does not change false colours.
  gl::FrameSettings s = settings(gl::Mode::Clusters);
  const render::Rgb8Image a = scene.render_image(s, kSize, kSize);
  s.exposure_ev = 3;
  const render::Rgb8Image b = scene.render_image(s, kSize, kSize);
  EXPECT_EQ(max_diff(a, b), 0);
  // Distinct colours: at least as many as clusters (interpolation adds mixtures).
  std::set<std::uint32_t> colours;
  for (std::size_t i = 0; i + 2 < a.rgb.size(); i += 3)
    colours.insert(std::uint32_t{a.rgb[i]} << 16 | std::uint32_t{a.rgb[i + 1]} << 8 | a.rgb[i + 2]);
  EXPECT_GE(colours.size(), file.model.clusters);
  s.mode = gl::Mode::Error;
  gl::FrameStats st;
  const render::Rgb8Image e = scene.render_image(s, kSize, kSize, &st);
  EXPECT_GT(max_diff(a, e), 16) << "the heat map is not the cluster view";
  EXPECT_EQ(st.cpu_constants_ms, 0.0);
}

TEST_F(SceneTest, UnshadowedModeRendersAndDiffersFromTheBake) {
  const BakeFile bake = sphere_bake(TransferKind::Exit, 4, 4, 19);
  const CpcaFile file = compress(bake, 4, 2);
  gl::Scene scene(file, lighting::builtin_environment(), 'z');
  gl::FrameStats st;
  const std::vector<float> un =
      scene.render_linear(settings(gl::Mode::Unshadowed), kSize, kSize, &st);
  EXPECT_GT(covered(un), std::size_t{kSize * kSize / 10});
  for (float x : un) ASSERT_TRUE(std::isfinite(x));
  EXPECT_GT(st.cpu_constants_ms, 0.0);
  const std::vector<float> cp = scene.render_linear(settings(gl::Mode::Multipass), kSize, kSize);
  EXPECT_GT(rms_diff(un, cp), 1e-3 * rms(cp));
}

TEST_F(SceneTest, UncompressedNeedsTheReference) {
  const BakeFile bake = sphere_bake(TransferKind::Diffuse, 3, 0, 23);
  prt::cpca::Options o;
  o.clusters = 4;
  o.pca = 1;
  o.threads = 1;
  prt::cpca::Stats stats;
  const CpcaFile file =
      prt::make_cpca_file(bake, prt::compress_bake(bake, o, &stats), stats, o, false);
  gl::Scene scene(file, lighting::builtin_environment(), 'z');
  EXPECT_NE(scene.unavailable(gl::Mode::Uncompressed).find("--keep-uncompressed"),
            std::string::npos);
  EXPECT_TRUE(scene.unavailable(gl::Mode::Multipass).empty());
  try {
    scene.render_image(settings(gl::Mode::Uncompressed), 32, 32);
    FAIL() << "expected InputError";
  } catch (const prt::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("uncompressed"), std::string::npos) << e.what();
  }
}

TEST_F(SceneTest, ModeNamesRoundTripAndUnknownNamesAreRefused) {
  for (gl::Mode m : gl::kAllModes) EXPECT_EQ(gl::parse_mode(gl::to_string(m)), m);
  try {
    gl::parse_mode("wireframe");
    FAIL();
  } catch (const prt::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("mode: "), std::string::npos) << msg;
    EXPECT_NE(msg.find("multipass"), std::string::npos) << msg;
  }
  EXPECT_THROW(gl::Scene(compress(sphere_bake(TransferKind::Diffuse, 2, 0, 1), 2, 0),
                         lighting::builtin_environment(), 'w'),
               prt::InputError);
}

TEST_F(SceneTest, CameraOrbitsTheUpAxis) {
  const BakeFile bake = sphere_bake(TransferKind::Diffuse, 2, 0, 29);
  const CpcaFile file = compress(bake, 2, 0);
  for (char up : {'x', 'y', 'z'}) {
    gl::Scene scene(file, lighting::builtin_environment(), up);
    gl::Camera c;
    c.elevation_deg = 89;
    const Eigen::Vector3d d = (scene.eye(c) - scene.centre()).normalized();
    const Eigen::Vector3d axis = lighting::up_rotation(up) * Eigen::Vector3d::UnitZ();
    EXPECT_GT(d.dot(axis), std::cos(2.0 * std::numbers::pi / 180)) << up;
    EXPECT_NEAR((scene.eye(c) - scene.centre()).norm(), c.distance * scene.radius(), 1e-9);
  }
}

// ---- Light order 10 and transferred-incident files -----------------------------------------

// Relative RMS difference of two images.
double relative_rms(const std::vector<float>& a, const std::vector<float>& ref) {
  return rms_diff(a, ref) / std::max(rms(ref), 1e-30);
}

// Light order 10 (100 lighting coefficients) through the whole frame for diffuse vectors and
// exit matrices: the CPCA passes equal the uncompressed CPU evaluation (n' = 3 spans the
// transfer exactly), so nothing on the way (environment projection, constants, shaders,
// unshadowed operator) caps the order.
TEST_F(SceneTest, LightOrder10RendersDiffuseAndExitFiles) {
  for (const TransferKind kind : {TransferKind::Diffuse, TransferKind::Exit}) {
    const BakeFile bake = sphere_bake(kind, 10, 3, 37);
    const CpcaFile file = compress(bake, 1, 3);
    gl::Scene scene(file, lighting::builtin_environment(), 'z');
    EXPECT_EQ(scene.environment_lighting().order, 10);
    const std::vector<float> truth =
        scene.render_linear(settings(gl::Mode::Uncompressed), kSize, kSize);
    ASSERT_GT(covered(truth), std::size_t{kSize * kSize / 10});
    for (gl::Mode mode : {gl::Mode::Singlepass, gl::Mode::Multipass}) {
      const double e = relative_rms(scene.render_linear(settings(mode), kSize, kSize), truth);
      std::printf("%s light order 10 %s: relative RMS against uncompressed %.2e\n",
                  prt::to_string(kind), gl::to_string(mode), e);
      EXPECT_LT(e, 1e-5);  // float rounding of an exact model
    }
    for (float x : scene.render_linear(settings(gl::Mode::Unshadowed), kSize, kSize))
      ASSERT_TRUE(std::isfinite(x));
  }
}

// A lossless file of `bake`: one cluster per vertex (x~ = x exactly), the reference kept.
CpcaFile lossless(const BakeFile& bake) {
  prt::cpca::Options o;
  o.clusters = bake.header.vertices;
  o.pca = 0;
  o.threads = 1;
  prt::cpca::Stats stats;
  const prt::cpca::Model model = prt::compress_bake(bake, o, &stats);
  return prt::make_cpca_file(bake, model, stats, o, /*keep_reference=*/true);
}

// Relative RMS, over the vertices that face the eye (v_z > 0: what a closed mesh shows), of
// two per-vertex radiance arrays.
double facing_relative_rms(const CpcaFile& file, const Eigen::Vector3d& eye,
                           const std::vector<float>& a, const std::vector<float>& ref) {
  double err = 0, norm = 0;
  for (std::size_t p = 0; p < file.mesh.positions.size(); ++p) {
    const Eigen::Vector3d d = eye - file.mesh.positions[p].cast<double>();
    if (file.mesh.normals[p].cast<double>().dot(d) <= 0) continue;
    for (std::size_t c = 0; c < 3; ++c) {
      const double x = a[3 * p + c], y = ref[3 * p + c];
      err += (x - y) * (x - y);
      norm += y * y;
    }
  }
  return std::sqrt(err / std::max(norm, 1e-300));
}

// The incident bake's exit radiance with the run-time lobe of a material against the exit bake
// of that material: same sphere (162 vertices, convex, so V = 1 above each vertex's tangent
// plane except near grazing), same orders (light 8, exit 8), rays, seed and frames. Both bakes
// share their Monte Carlo estimate b of the hemispherical projection; the exit bake maps it by
// C = P_r B P_l (truncated at the exit order), the renderer by the lobe weights (truncated where
// the lobe's and the horizon-cut light's bands >= 8 overlap, render/cpu/lobe.h; tests/render/cpu/lobe_test.cpp
// prints 4.4e-5 for phong:4 and 7.1e-3 for phong:16 at order 8 under a light with more high
// bands than this one). Measured here (CPU over the vertices facing the eye, GL over the image):
// 4e-4 to 7e-4 for phong:8, 2e-4 for Lambert; kIncidentVsExitTolerance leaves a factor 3. A
// wrong convention fails by far: the same file with phong:32, or Lambert's bake with phong:8,
// 5e-2 and 0.5; the cosine taken at the lobe's centre (no dipole term), 0.1 for phong:8.
constexpr double kIncidentVsExitTolerance = 2e-3;

TEST_F(SceneTest, IncidentBakeRenderedWithItsMaterialMatchesTheExitBake) {
  const prt::Mesh sphere = prt::make_sphere(2);
  for (const char* spec : {"phong:8", "lambert"}) {
    prt::BakeOptions o;
    o.order = 8;
    o.exit_order = 8;
    o.rays = 1024;
    o.seed = 3;
    o.material = prt::parse_material(spec, Eigen::Vector3f(0.9f, 0.7f, 0.5f));
    o.kind = TransferKind::Exit;
    const CpcaFile exit = lossless(prt::bake(sphere, o));
    o.kind = TransferKind::Incident;
    const CpcaFile incident = lossless(prt::bake(sphere, o));
    ASSERT_EQ(exit.header.squared_error, 0.0);
    ASSERT_EQ(incident.header.squared_error, 0.0);
    ASSERT_EQ(incident.header.rows(), 64u);

    // CPU (render/cpu/shading.h): per vertex, the bake's own material (header) and albedo.
    const prt::Material m = render::incident_material(incident, "");
    ASSERT_EQ(prt::to_string(m), spec);
    const render::IncidentLobe lobe = render::incident_lobe(m, 8);
    const lighting::Lighting light =
        lighting::rotate(lighting::default_environment(8), gl::light_rotation(40, 25, 'z'));
    for (const Eigen::Vector3d& eye : {Eigen::Vector3d(0, 0, 4), Eigen::Vector3d(3, -2, 1.5)}) {
      std::vector<float> want, got;
      render::vertex_radiance_uncompressed(exit, light, eye, &want);
      render::vertex_radiance_uncompressed(incident, light, eye, &got, &lobe);
      const double e = facing_relative_rms(incident, eye, got, want);
      render::IncidentLobe centred = lobe;  // the cosine at the lobe's centre only
      centred.dipole = 0;
      render::vertex_radiance_uncompressed(incident, light, eye, &got, &centred);
      const double e0 = facing_relative_rms(incident, eye, got, want);
      std::printf(
          "%s CPU eye (%g %g %g): incident vs exit relative RMS %.2e (%.2e without the "
          "dipole term)\n",
          spec, eye.x(), eye.y(), eye.z(), e, e0);
      EXPECT_LT(e, kIncidentVsExitTolerance) << spec;
      if (m.kind == prt::Material::Kind::Phong) {
        EXPECT_GT(e0, 3 * kIncidentVsExitTolerance);
      }
    }

    // GL (render/gl/scene.h): the single pass and the multi-pass loop against the exit bake's.
    gl::Scene exit_scene(exit, lighting::builtin_environment(), 'z');
    gl::Scene incident_scene(incident, lighting::builtin_environment(), 'z');
    gl::FrameSettings s = settings(gl::Mode::Singlepass);
    s.light = gl::light_rotation(40, 25, 'z');
    const std::vector<float> want = exit_scene.render_linear(s, kSize, kSize);
    ASSERT_GT(covered(want), std::size_t{kSize * kSize / 10});
    for (gl::Mode mode : {gl::Mode::Singlepass, gl::Mode::Multipass}) {
      s.mode = mode;
      const double e = relative_rms(incident_scene.render_linear(s, kSize, kSize), want);
      std::printf("%s GL %s: incident vs exit image relative RMS %.2e\n", spec, gl::to_string(mode),
                  e);
      EXPECT_LT(e, kIncidentVsExitTolerance) << spec << " " << gl::to_string(mode);
    }
    // Another material on the same incident file does not match.
    s.mode = gl::Mode::Singlepass;
    s.material = render::incident_material(incident,
                                           std::string(spec) == "lambert" ? "phong:8" : "phong:32");
    const double other = relative_rms(incident_scene.render_linear(s, kSize, kSize), want);
    std::printf("%s GL with %s instead: relative RMS %.2e\n", spec,
                prt::to_string(*s.material).c_str(), other);
    EXPECT_GT(other, 3 * kIncidentVsExitTolerance);
  }
}

// --material belongs to incident files; the frame refuses it for others, naming the option.
TEST_F(SceneTest, MaterialIsForIncidentFilesOnly) {
  const CpcaFile exit = compress(sphere_bake(TransferKind::Exit, 3, 3, 41), 2, 1);
  gl::Scene scene(exit, lighting::builtin_environment(), 'z');
  gl::FrameSettings s = settings(gl::Mode::Singlepass);
  s.material = prt::parse_material("lambert", Eigen::Vector3f::Ones());
  try {
    scene.render_linear(s, 16, 16);
    FAIL() << "a material for an exit file was accepted";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), "material");
    EXPECT_NE(std::string(e.what()).find("exit"), std::string::npos) << e.what();
  }
}

// Every mode draws an incident file; its material follows the frame settings (the viewer's
// slider), and the default is the bake's.
TEST_F(SceneTest, IncidentFileRendersInEveryModeWithTheFramesMaterial) {
  const CpcaFile file = compress(sphere_bake(TransferKind::Incident, 3, 0, 43), 3, 3);
  gl::Scene scene(file, lighting::builtin_environment(), 'z');
  for (gl::Mode mode : gl::kAllModes) {
    const std::vector<float> img = scene.render_linear(settings(mode), kSize, kSize);
    EXPECT_GT(covered(img), std::size_t{kSize * kSize / 10}) << gl::to_string(mode);
    for (float x : img) ASSERT_TRUE(std::isfinite(x)) << gl::to_string(mode);
  }
  gl::FrameSettings s = settings(gl::Mode::Singlepass);
  const std::vector<float> by_default = scene.render_linear(s, kSize, kSize);
  s.material = render::incident_material(file, "lambert");  // the header's material
  EXPECT_EQ(scene.render_linear(s, kSize, kSize), by_default);
  s.material = render::incident_material(file, "phong:40");
  EXPECT_GT(rms_diff(scene.render_linear(s, kSize, kSize), by_default), 1e-2 * rms(by_default));
}

}  // namespace
