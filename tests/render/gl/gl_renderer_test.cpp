// Tests for render/gl/gl_renderer.h with a real OpenGL 3.3 core context (Mesa under Xvfb in CI;
// no display is a failure, never a skip): the GLSL SH evaluation against sh::evaluate, compile
// and link failures carrying the info log, and the transform-feedback radiance of diffuse and
// exit files (built from hand-filled bakes through cpca::compress and make_cpca_file) against
// an independent CPU evaluation of the formula in render/cpu/shading.h, written here in double.
#include "render/gl/gl_renderer.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <random>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/io/bake_file.h"
#include "host/cpca/cpca.h"
#include "host/cpca/supercluster.h"
#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/core/brdf.h"
#include "render/gl/gl_context.h"
#include "render/cpu/lobe.h"
#include "render/cpu/shading.h"
#include "tests/test_bake.h"

namespace {

using prt::BakeFile;
using prt::CpcaFile;
using prt::TransferKind;

// |GPU radiance - CPU radiance| <= kRadianceRelTolerance x scale, where scale is the sum of the
// magnitudes of every product the formula adds, sum_r |y_r| sum_i |w^i| |E_i[c][r]| (w^0 = 1):
// float accumulation of at most 25 x 17 terms, plus the float SH and the float eye direction.
constexpr double kRadianceRelTolerance = 1e-5;

// |pixel - barycentric mix of the vertex radiance| <= kInterpolationTolerance x the largest
// vertex radiance: the rasteriser's attribute interpolation is float (Mesa llvmpipe; GPUs
// interpolate with fewer bits, hence the margin).
constexpr double kInterpolationTolerance = 1e-3;

// |multi-pass pixel - single-pass pixel| <= kMultipassTolerance x the single-pass image's
// largest magnitude: one 8-bit step after an exposure that maps that maximum to 1. The passes
// rasterise identical depths (invariant gl_Position), so the difference is the float rounding
// of interpolating each cluster's masked radiance separately and adding the results.
constexpr double kMultipassTolerance = 1.0 / 255.0;

struct Spec {
  TransferKind kind = TransferKind::Diffuse;
  std::uint32_t channels = 1, light_order = 3, exit_order = 0, vertices = 48, triangles = 30;
  std::size_t clusters = 4;
  int pca = 3;
  bool vertex_albedo = false;  // a random per-vertex albedo (Mesh::albedo) in [0, 1]
};

// A bake with random positions, orthonormal frames, triangles and transfer
// (tests/test_bake.h).
BakeFile make_bake(const Spec& s, unsigned seed) {
  return prt::test::random_bake({.kind = s.kind,
                                 .channels = s.channels,
                                 .light_order = s.light_order,
                                 .exit_order = s.exit_order,
                                 .vertices = s.vertices,
                                 .triangles = s.triangles,
                                 .rays = 256,
                                 .bounces = 0,
                                 .shadows = true,
                                 .seed = 5},
                                seed);
}

CpcaFile make_file(const Spec& s, unsigned seed) {
  BakeFile bake = make_bake(s, seed);
  if (s.vertex_albedo) {
    std::mt19937 rng(seed + 1000);
    std::uniform_real_distribution<float> u(0.0f, 1.0f);
    for (std::uint32_t v = 0; v < s.vertices; ++v)
      bake.mesh.albedo.emplace_back(u(rng), u(rng), u(rng));
    bake.header.albedo = true;
  }
  prt::cpca::Options o;
  o.clusters = s.clusters;
  o.pca = s.pca;
  o.method = prt::cpca::Method::Iterative;
  o.threads = 1;
  o.seed = seed;
  prt::cpca::Stats stats;
  const std::size_t dims = std::size_t{s.channels} * bake.header.rows() * bake.header.cols();
  const prt::cpca::Model model =
      prt::cpca::compress(bake.transfer.data(), s.vertices, dims, o, &stats);
  return prt::make_cpca_file(bake, model, stats, o, false);
}

prt::lighting::Lighting random_lighting(int order, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  prt::lighting::Lighting l;
  l.order = order;
  l.rgb.resize(3 * static_cast<std::size_t>(order * order));
  for (float& x : l.rgb) x = u(rng);
  return l;
}

// The per-frame constants of render/cpu/shading.h, computed here independently (double
// accumulation, float storage): E[k][i][c][r] = sum_j B^k_i[tc][r][j] l_c[j].
prt::render::ClusterConstants reference_constants(const CpcaFile& file,
                                                  const prt::lighting::Lighting& lighting) {
  const auto rows = static_cast<std::size_t>(file.header.rows());
  const auto cols = static_cast<std::size_t>(file.header.cols());
  const std::size_t channels = file.header.channels;
  const std::size_t dims = file.model.dims;
  const auto max_pca = static_cast<std::size_t>(file.model.max_pca);
  prt::render::ClusterConstants e;
  e.clusters = file.model.clusters;
  e.terms = file.model.max_pca + 1;
  e.rows = static_cast<int>(rows);
  const auto terms = static_cast<std::size_t>(e.terms);
  e.values.assign(e.clusters * terms * 3 * rows, 0.0f);
  for (std::size_t k = 0; k < e.clusters; ++k) {
    const auto n = static_cast<std::size_t>(file.model.pca_count[k]);
    for (std::size_t i = 0; i <= n; ++i) {
      const float* b =
          i == 0 ? &file.model.means[k * dims] : &file.model.basis[(k * max_pca + (i - 1)) * dims];
      for (std::size_t c = 0; c < 3; ++c) {
        const std::size_t tc = channels == 3 ? c : 0;
        for (std::size_t r = 0; r < rows; ++r) {
          double sum = 0;
          for (std::size_t j = 0; j < cols; ++j)
            sum += double(b[(tc * rows + r) * cols + j]) * double(lighting.rgb[c * cols + j]);
          e.values[((k * terms + i) * 3 + c) * rows + r] = static_cast<float>(sum);
        }
      }
    }
  }
  return e;
}

// The per-vertex radiance of render/cpu/shading.h in double, and the scale of the tolerance.
// Incident files weight the rows by the lobe weights of render/cpu/lobe.h (their CPU twin, tested
// against the exact reflection integral in tests/render/cpu/lobe_test.cpp) and scale by the lobe's albedo.
void reference_radiance(const CpcaFile& file, const prt::render::ClusterConstants& e,
                        const Eigen::Vector3d& eye, std::vector<double>* rgb,
                        std::vector<double>* scale,
                        const prt::render::IncidentLobe* lobe = nullptr) {
  const std::size_t vertices = file.mesh.positions.size();
  const auto rows = static_cast<std::size_t>(e.rows);
  const auto terms = static_cast<std::size_t>(e.terms);
  const auto max_pca = static_cast<std::size_t>(file.model.max_pca);
  const bool is_exit = file.header.kind == TransferKind::Exit;
  const bool is_incident = file.header.kind == TransferKind::Incident;
  rgb->assign(vertices * 3, 0.0);
  scale->assign(vertices * 3, 0.0);
  std::vector<double> y(rows, 1.0);
  for (std::size_t p = 0; p < vertices; ++p) {
    if (is_exit || is_incident) {
      const Eigen::Vector3d x = file.mesh.positions[p].cast<double>();
      const Eigen::Vector3d d = (eye - x).normalized();
      // Below the vertex's horizon the horizon direction of the same azimuth (render/cpu/shading.h).
      const Eigen::Vector3d v =
          prt::render::horizon_view(Eigen::Vector3d(file.mesh.tangents[p].cast<double>().dot(d),
                                                    file.mesh.bitangents[p].cast<double>().dot(d),
                                                    file.mesh.normals[p].cast<double>().dot(d))
                                        .normalized());
      if (is_exit)
        prt::sh::evaluate(static_cast<int>(file.header.exit_order), v, y.data());
      else
        prt::render::lobe_weights(*lobe, v, y.data());
    }
    const std::size_t k = file.model.assignment[p];
    for (std::size_t c = 0; c < 3; ++c) {
      double sum = 0, bound = 0;
      for (std::size_t r = 0; r < rows; ++r) {
        double ep = 0, eb = 0;
        for (std::size_t i = 0; i < terms; ++i) {
          const double w = i == 0 ? 1.0 : double(file.model.weights[p * max_pca + i - 1]);
          const double value = e.values[((k * terms + i) * 3 + c) * rows + r];
          ep += w * value;
          eb += std::abs(w * value);
        }
        sum += y[r] * ep;
        bound += std::abs(y[r]) * eb;
      }
      const double albedo =
          (is_incident ? lobe->albedo[c] : 1.0) *
          (file.mesh.has_albedo() ? file.mesh.albedo[p][static_cast<int>(c)] : 1.0);
      (*rgb)[p * 3 + c] = albedo * sum;
      (*scale)[p * 3 + c] = albedo * bound;
    }
  }
}

// Compares the GPU's transform-feedback radiance with the CPU reference for every lighting
// seed and eye.
void expect_gpu_matches_cpu(const CpcaFile& file, const std::vector<Eigen::Vector3d>& eyes,
                            const std::vector<unsigned>& lighting_seeds,
                            const prt::render::IncidentLobe* lobe = nullptr) {
  prt::gl::CpcaRenderer renderer(file);
  if (lobe) renderer.set_lobe(*lobe);
  ASSERT_EQ(renderer.vertices(), file.mesh.positions.size());
  double largest = 0;  // the comparison must not be of all-zero outputs
  for (unsigned seed : lighting_seeds) {
    const auto lighting = random_lighting(static_cast<int>(file.header.light_order), seed);
    const auto constants = reference_constants(file, lighting);
    for (const Eigen::Vector3d& eye : eyes) {
      std::vector<double> cpu, scale;
      reference_radiance(file, constants, eye, &cpu, &scale, lobe);
      const std::vector<float> gpu = renderer.vertex_radiance_gpu(constants, eye);
      ASSERT_EQ(gpu.size(), cpu.size());
      double worst = 0;
      for (std::size_t i = 0; i < gpu.size(); ++i) {
        const double error = std::abs(double(gpu[i]) - cpu[i]);
        largest = std::max(largest, std::abs(cpu[i]));
        worst = std::max(worst, error / std::max(scale[i], 1e-30));
        ASSERT_LE(error, kRadianceRelTolerance * scale[i] + 1e-30)
            << "vertex " << i / 3 << " channel " << i % 3 << " lighting seed " << seed << " eye "
            << eye.transpose() << ": gpu " << gpu[i] << " cpu " << cpu[i];
      }
      std::printf("lighting %u eye (%g %g %g): worst relative error %.3g\n", seed, eye.x(), eye.y(),
                  eye.z(), worst);
    }
  }
  EXPECT_GT(largest, 0.1);
}

const std::vector<Eigen::Vector3d>& test_eyes() {
  static const std::vector<Eigen::Vector3d> eyes = {
      {0.0, 0.0, 10.0}, {7.0, -3.0, 1.0}, {-4.0, 6.0, -5.0}, {0.5, 0.25, 3.0}};
  return eyes;
}

TEST(GlRenderer, DiffuseGreyMatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Diffuse;
  s.channels = 1;
  s.light_order = 4;
  s.clusters = 5;
  s.pca = 3;
  const CpcaFile file = make_file(s, 3);
  ASSERT_EQ(file.model.max_pca, 3);
  expect_gpu_matches_cpu(file, {{0.0, 0.0, 10.0}}, {1, 2, 3});
}

TEST(GlRenderer, DiffuseRgbMatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Diffuse;
  s.channels = 3;
  s.light_order = 3;
  s.clusters = 3;
  s.pca = 8;  // two whole vec4 weight attributes
  const CpcaFile file = make_file(s, 4);
  ASSERT_EQ(file.model.max_pca, 8);
  expect_gpu_matches_cpu(file, {{0.0, 0.0, 10.0}, {1.0, 2.0, 3.0}}, {4, 5});
}

TEST(GlRenderer, ExitOrder2MatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 2;
  s.clusters = 4;
  s.pca = 5;  // a partly filled second vec4
  const CpcaFile file = make_file(s, 6);
  ASSERT_EQ(file.model.max_pca, 5);
  expect_gpu_matches_cpu(file, test_eyes(), {7, 8});
}

TEST(GlRenderer, ExitOrder5MaxPca16MatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 5;  // 25 rows
  s.vertices = 64;
  s.clusters = 2;
  s.pca = 16;  // four vec4 weight attributes
  const CpcaFile file = make_file(s, 9);
  ASSERT_EQ(file.header.rows(), 25u);
  ASSERT_EQ(file.model.max_pca, 16);
  expect_gpu_matches_cpu(file, test_eyes(), {10, 11, 12});
}

// The raised exit orders: 36 and 64 rows, four weight vec4s (the largest uniform block of an exit
// file, 17 x 3 x 16 vec4s = 13,056 bytes).
TEST(GlRenderer, ExitOrder6MaxPca16MatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 6;
  s.vertices = 64;
  s.clusters = 2;
  s.pca = 16;
  const CpcaFile file = make_file(s, 19);
  ASSERT_EQ(file.header.rows(), 36u);
  ASSERT_EQ(file.model.max_pca, 16);
  expect_gpu_matches_cpu(file, test_eyes(), {20, 21});
}

TEST(GlRenderer, ExitOrder8MaxPca16MatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 1;
  s.light_order = 4;
  s.exit_order = 8;
  s.vertices = 64;
  s.clusters = 3;
  s.pca = 16;
  const CpcaFile file = make_file(s, 22);
  ASSERT_EQ(file.header.rows(), 64u);
  ASSERT_EQ(file.model.max_pca, 16);
  expect_gpu_matches_cpu(file, test_eyes(), {23, 24});
  // And the paper's multi-pass loop at this block size.
  prt::gl::CpcaRenderer renderer(file);
  EXPECT_EQ(renderer.multipass_unavailable(), "");
}

// Light order 10 (100 columns) for diffuse vectors and exit matrices: nothing caps the CPU
// constants (M l) or the shaders' light side.
TEST(GlRenderer, LightOrder10MatchesCpu) {
  prt::gl::Context context;
  for (const TransferKind kind : {TransferKind::Diffuse, TransferKind::Exit}) {
    Spec s;
    s.kind = kind;
    s.channels = 3;
    s.light_order = 10;
    s.exit_order = kind == TransferKind::Exit ? 3 : 0;
    s.clusters = 3;
    s.pca = 4;
    const CpcaFile file = make_file(s, 25);
    ASSERT_EQ(file.header.cols(), 100u);
    expect_gpu_matches_cpu(file, test_eyes(), {26});
    // The library's constants equal the reference's at this size too.
    const auto lighting = random_lighting(10, 27);
    const auto lib = prt::render::compute_constants(file, lighting);
    const auto ref = reference_constants(file, lighting);
    ASSERT_EQ(lib.values.size(), ref.values.size());
    for (std::size_t i = 0; i < lib.values.size(); ++i)
      ASSERT_NEAR(lib.values[i], ref.values[i], 1e-5 * (1 + std::abs(ref.values[i]))) << i;
  }
}

// Transferred-incident files: the lobe weights at the light order instead of y(v).
prt::render::IncidentLobe lobe_of(const std::string& spec, int order,
                                  const Eigen::Vector3f& albedo) {
  return prt::render::incident_lobe(prt::parse_material(spec, albedo), order);
}

TEST(GlRenderer, IncidentPhongMatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Incident;
  s.channels = 3;
  s.light_order = 5;  // 25 x 25
  s.vertices = 64;
  s.clusters = 3;
  s.pca = 16;
  const CpcaFile file = make_file(s, 28);
  ASSERT_EQ(file.header.rows(), 25u);
  for (const char* spec : {"phong:1", "phong:16", "phong:300"}) {
    const auto lobe = lobe_of(spec, 5, {0.9f, 0.6f, 0.3f});
    expect_gpu_matches_cpu(file, test_eyes(), {29, 30}, &lobe);
  }
}

TEST(GlRenderer, IncidentLambertGreyMatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Incident;
  s.channels = 1;
  s.light_order = 3;
  s.clusters = 4;
  s.pca = 3;
  const CpcaFile file = make_file(s, 31);
  const auto lobe = lobe_of("lambert", 3, {0.5f, 0.5f, 0.5f});
  expect_gpu_matches_cpu(file, test_eyes(), {32}, &lobe);
}

// Light order 10 with n' = 16: 100 rows, the largest shader (a uniform block of 20,400 bytes,
// which Mesa allows: GL_MAX_UNIFORM_BLOCK_SIZE 65536).
TEST(GlRenderer, IncidentOrder10MaxPca16MatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Incident;
  s.channels = 1;
  s.light_order = 10;
  s.vertices = 40;
  s.clusters = 2;
  s.pca = 16;
  const CpcaFile file = make_file(s, 33);
  ASSERT_EQ(file.header.rows(), 100u);
  ASSERT_EQ(file.model.max_pca, 16);
  const auto lobe = lobe_of("phong:32", 10, {1.0f, 1.0f, 1.0f});
  expect_gpu_matches_cpu(file, {test_eyes()[1], test_eyes()[2]}, {34}, &lobe);
}

// The library's CPU side (render/cpu/shading.h) and the GPU agree: the constants the viewer will
// upload equal this test's independent reference, and the transform-feedback radiance equals
// render::vertex_radiance, under the built-in environment rotated arbitrarily.
// The library's CPU radiance (render/cpu/shading.h) and the GPU's towards `eye`, and the largest
// magnitude of the former (checked > 0: the comparison must not be of zeros).
struct LibraryAndGpu {
  std::vector<float> cpu, gpu;
  double largest = 0;
};
LibraryAndGpu library_and_gpu(const CpcaFile& file, prt::gl::CpcaRenderer& renderer,
                              const prt::render::ClusterConstants& constants,
                              const Eigen::Vector3d& eye) {
  LibraryAndGpu r;
  prt::render::vertex_radiance(file, constants, eye, &r.cpu);
  r.gpu = renderer.vertex_radiance_gpu(constants, eye);
  EXPECT_EQ(r.gpu.size(), r.cpu.size());
  for (float v : r.cpu) r.largest = std::max(r.largest, double(std::abs(v)));
  EXPECT_GT(r.largest, 0.0);
  return r;
}

TEST(GlRenderer, GpuMatchesLibraryShading) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 4;
  s.clusters = 3;
  s.pca = 4;
  const CpcaFile file = make_file(s, 21);
  prt::gl::CpcaRenderer renderer(file);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, -0.5).normalized()).toRotationMatrix();
  for (const prt::lighting::Lighting& lighting :
       {prt::lighting::default_environment(3),
        prt::lighting::rotate(prt::lighting::default_environment(3), R), random_lighting(3, 5)}) {
    const prt::render::ClusterConstants lib = prt::render::compute_constants(file, lighting);
    const prt::render::ClusterConstants ref = reference_constants(file, lighting);
    ASSERT_EQ(lib.values.size(), ref.values.size());
    for (std::size_t i = 0; i < lib.values.size(); ++i)
      ASSERT_NEAR(lib.values[i], ref.values[i], 1e-5 * (1 + std::abs(ref.values[i]))) << i;
    for (const Eigen::Vector3d& eye : test_eyes()) {
      const auto [cpu, gpu, largest] = library_and_gpu(file, renderer, lib, eye);
      for (std::size_t i = 0; i < gpu.size(); ++i)
        ASSERT_NEAR(gpu[i], cpu[i], kRadianceRelTolerance * 10 * largest)
            << "vertex " << i / 3 << " channel " << i % 3;
    }
  }
}

// The vertex's own albedo alpha_p (CpcaHeader::albedo) multiplies the radiance in every kind.
TEST(GlRenderer, VertexAlbedoMatchesCpuInEveryKind) {
  prt::gl::Context context;
  for (const TransferKind kind :
       {TransferKind::Diffuse, TransferKind::Exit, TransferKind::Incident}) {
    Spec s;
    s.kind = kind;
    s.channels = kind == TransferKind::Exit ? 3 : 1;
    s.light_order = 3;
    s.exit_order = kind == TransferKind::Exit ? 3 : 0;
    s.vertex_albedo = true;
    const CpcaFile file = make_file(s, 31);
    ASSERT_TRUE(file.header.albedo);
    SCOPED_TRACE(to_string(kind));
    if (kind == TransferKind::Incident) {
      const prt::render::IncidentLobe lobe =
          prt::render::incident_lobe(prt::parse_material("phong:8", {1, 1, 1}), 3);
      expect_gpu_matches_cpu(file, test_eyes(), {7}, &lobe);
    } else {
      expect_gpu_matches_cpu(file, test_eyes(), {7});
    }
  }
}

// The library's CPU radiance (render/cpu/shading.h) is the file's without the albedo times
// alpha_p, and the GPU's equals it.
TEST(GlRenderer, GpuMatchesLibraryShadingWithVertexAlbedo) {
  prt::gl::Context context;
  Spec s;
  s.channels = 1;
  s.vertex_albedo = true;
  const CpcaFile file = make_file(s, 33);
  CpcaFile plain = file;
  plain.mesh.albedo.clear();
  plain.header.albedo = false;
  prt::gl::CpcaRenderer renderer(file);
  const prt::lighting::Lighting lighting = random_lighting(3, 9);
  const prt::render::ClusterConstants lib = prt::render::compute_constants(file, lighting);
  const Eigen::Vector3d eye(0, 0, 10);
  const auto [with, gpu, largest] = library_and_gpu(file, renderer, lib, eye);
  std::vector<float> without;
  prt::render::vertex_radiance(plain, lib, eye, &without);
  for (std::size_t i = 0; i < with.size(); ++i) {
    EXPECT_FLOAT_EQ(with[i], file.mesh.albedo[i / 3][static_cast<int>(i % 3)] * without[i]) << i;
    ASSERT_NEAR(gpu[i], with[i], kRadianceRelTolerance * 10 * largest) << i;
  }
}

TEST(GlRenderer, ExitGreyVqMatchesCpu) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 1;
  s.light_order = 2;
  s.exit_order = 3;
  s.clusters = 6;
  s.pca = 0;  // no weight attributes at all
  const CpcaFile file = make_file(s, 13);
  ASSERT_EQ(file.model.max_pca, 0);
  expect_gpu_matches_cpu(file, test_eyes(), {14});
}

// draw(): one screen-covering triangle, identity view-projection, into a float framebuffer.
// With Gouraud interpolation each pixel is the barycentric mix of the three vertices' radiance
// (from transform feedback); also proves the index buffer and the fragment stage work.
TEST(GlRenderer, DrawInterpolatesVertexRadiance) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Diffuse;
  s.channels = 3;
  s.vertices = 3;
  s.triangles = 1;
  s.clusters = 1;
  s.pca = 1;
  CpcaFile file = make_file(s, 17);
  // Clip-space positions (not written to disk, so the stale mesh checksum does not matter).
  file.mesh.positions = {{-1.0f, -1.0f, 0.0f}, {3.0f, -1.0f, 0.0f}, {-1.0f, 3.0f, 0.0f}};
  file.mesh.triangles = {{0, 1, 2}};
  prt::gl::CpcaRenderer renderer(file);
  const auto constants = reference_constants(file, random_lighting(3, 18));
  const Eigen::Vector3d eye(0, 0, 5);
  const std::vector<float> vertex = renderer.vertex_radiance_gpu(constants, eye);
  ASSERT_EQ(vertex.size(), 9u);

  constexpr int kSize = 16;
  GLuint fbo = 0, colour = 0;
  glGenFramebuffers(1, &fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glGenRenderbuffers(1, &colour);
  glBindRenderbuffer(GL_RENDERBUFFER, colour);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA32F, kSize, kSize);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour);
  ASSERT_EQ(glCheckFramebufferStatus(GL_FRAMEBUFFER), static_cast<GLenum>(GL_FRAMEBUFFER_COMPLETE));
  glViewport(0, 0, kSize, kSize);
  glClearColor(0, 0, 0, 0);
  glClear(GL_COLOR_BUFFER_BIT);
  renderer.draw(eye, Eigen::Matrix4f::Identity());
  std::vector<float> pixels(4 * kSize * kSize, -1.0f);
  glReadPixels(0, 0, kSize, kSize, GL_RGBA, GL_FLOAT, pixels.data());
  ASSERT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
  double scale = 0;
  for (float v : vertex) scale = std::max(scale, double(std::abs(v)));
  for (int j = 0; j < kSize; ++j) {
    for (int i = 0; i < kSize; ++i) {
      const double x = (i + 0.5) / kSize * 2 - 1, y = (j + 0.5) / kSize * 2 - 1;
      const double b = (x + 1) / 4, c = (y + 1) / 4, a = 1 - b - c;
      const std::size_t at = 4 * static_cast<std::size_t>(j * kSize + i);
      for (std::size_t ch = 0; ch < 3; ++ch) {
        const double expected = a * vertex[ch] + b * vertex[3 + ch] + c * vertex[6 + ch];
        ASSERT_NEAR(pixels[at + ch], expected, kInterpolationTolerance * scale)
            << "pixel " << i << "," << j << " channel " << ch;
      }
      ASSERT_EQ(pixels[at + 3], 1.0f);
    }
  }
  glDeleteRenderbuffers(1, &colour);
  glDeleteFramebuffers(1, &fbo);
}

TEST(GlRenderer, MismatchedConstantsThrow) {
  prt::gl::Context context;
  Spec s;
  const CpcaFile file = make_file(s, 15);
  prt::gl::CpcaRenderer renderer(file);
  auto constants = reference_constants(file, random_lighting(3, 1));
  constants.values.pop_back();
  EXPECT_THROW(renderer.vertex_radiance_gpu(constants, Eigen::Vector3d(0, 0, 5)),
               prt::InternalError);
  constants = reference_constants(file, random_lighting(3, 1));
  constants.terms += 1;
  EXPECT_THROW(renderer.upload_constants(constants), prt::InternalError);
}

// An incident file draws only with a lobe of its order; exit and diffuse files take none.
TEST(GlRenderer, IncidentFileNeedsALobeOfItsOrder) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Incident;
  s.light_order = 2;
  const CpcaFile file = make_file(s, 16);
  prt::gl::CpcaRenderer renderer(file);
  const auto constants = reference_constants(file, random_lighting(2, 1));
  EXPECT_THROW(renderer.vertex_radiance_gpu(constants, Eigen::Vector3d(0, 0, 5)),
               prt::InternalError);
  EXPECT_THROW(renderer.set_lobe(lobe_of("lambert", 3, {1, 1, 1})), prt::InternalError);
  renderer.set_lobe(lobe_of("lambert", 2, {1, 1, 1}));
  EXPECT_EQ(renderer.vertex_radiance_gpu(constants, Eigen::Vector3d(0, 0, 5)).size(),
            3 * file.mesh.positions.size());
  Spec e;
  e.kind = TransferKind::Exit;
  e.exit_order = 2;
  const CpcaFile exit = make_file(e, 17);
  prt::gl::CpcaRenderer exit_renderer(exit);
  EXPECT_THROW(exit_renderer.set_lobe(lobe_of("lambert", 3, {1, 1, 1})), prt::InternalError);
}

TEST(GlRenderer, OrdersAboveTheShadersAreRefused) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.light_order = 2;
  s.exit_order = prt::gl::kMaxExitOrder + 1;
  s.vertices = 8;
  s.triangles = 4;
  s.clusters = 1;
  s.pca = 1;
  EXPECT_THROW(prt::gl::CpcaRenderer renderer(make_file(s, 18)), prt::InputError);
  Spec i;
  i.kind = TransferKind::Incident;
  i.light_order = prt::render::kMaxIncidentOrder + 1;
  i.vertices = 4;
  i.triangles = 2;
  i.clusters = 1;
  i.pca = 0;
  EXPECT_THROW(prt::gl::CpcaRenderer renderer(make_file(i, 19)), prt::InputError);
}

// The triangles with at least one vertex in each cluster, counted here independently.
std::vector<std::size_t> independent_cluster_triangles(const CpcaFile& file) {
  std::vector<std::size_t> counts(file.model.clusters, 0);
  for (const auto& t : file.mesh.triangles) {
    std::set<std::uint32_t> ids;
    for (std::uint32_t v : t) ids.insert(file.model.assignment[v]);
    for (std::uint32_t k : ids) ++counts[k];
  }
  return counts;
}

void expect_overdraw(const CpcaFile& file, const prt::gl::CpcaRenderer& renderer) {
  const std::vector<std::size_t> counts = independent_cluster_triangles(file);
  ASSERT_EQ(renderer.clusters(), counts.size());
  std::size_t sum = 0;
  for (std::size_t k = 0; k < counts.size(); ++k) {
    EXPECT_EQ(renderer.cluster_triangles(k), counts[k]) << "cluster " << k;
    sum += counts[k];
  }
  const double expected = double(sum) / double(file.mesh.triangles.size());
  EXPECT_EQ(renderer.overdraw(), expected);
  EXPECT_GE(renderer.overdraw(), 1.0);
}

struct Comparison {
  double max_difference = 0, max_magnitude = 0;
  std::size_t covered = 0;  // pixels with a non-zero single-pass colour
};

// Renders `file` with renderer.draw (single pass) and with `other` into a size x size float
// target with a camera 8 units from the mesh's centre and compares the images; `exact` (when not
// null) says whether every float is equal.
Comparison compare_with_single_pass(
    const CpcaFile& file, prt::gl::CpcaRenderer& renderer, int size, unsigned lighting_seed,
    const std::function<void(prt::gl::CpcaRenderer&, const Eigen::Vector3d&,
                             const Eigen::Matrix4f&)>& other,
    const char* name, bool* exact = nullptr) {
  const auto lighting = random_lighting(static_cast<int>(file.header.light_order), lighting_seed);
  renderer.upload_constants(prt::render::compute_constants(file, lighting));
  Eigen::Vector3f lo = file.mesh.positions[0], hi = lo;
  for (const auto& p : file.mesh.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3f centre = (lo + hi) / 2;
  const Eigen::Vector3f eye = centre + 8.0f * Eigen::Vector3f(0.3f, 0.4f, 1.0f).normalized();
  const Eigen::Matrix4f view_projection =
      prt::gl::perspective(0.8f, 1.0f, 1.0f, 20.0f) *
      prt::gl::look_at(eye, centre, Eigen::Vector3f(0.0f, 1.0f, 0.0f));
  const Eigen::Vector3d eye_d = eye.cast<double>();

  prt::gl::OffscreenTarget target(size, size);
  target.clear();
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_BLEND);
  renderer.draw(eye_d, view_projection);
  const std::vector<float> single = target.read_rgb();
  target.clear();
  other(renderer, eye_d, view_projection);
  const std::vector<float> multi = target.read_rgb();
  glDisable(GL_DEPTH_TEST);
  EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
  EXPECT_EQ(single.size(), 3 * static_cast<std::size_t>(size * size));
  EXPECT_EQ(multi.size(), single.size());

  Comparison c;
  if (exact) *exact = multi == single;
  for (std::size_t i = 0; i < single.size() && i < multi.size(); ++i) {
    c.max_difference = std::max(c.max_difference, std::abs(double(multi[i]) - double(single[i])));
    c.max_magnitude = std::max(c.max_magnitude, std::abs(double(single[i])));
  }
  for (std::size_t p = 0; p + 2 < single.size(); p += 3)
    if (single[p] != 0 || single[p + 1] != 0 || single[p + 2] != 0) ++c.covered;
  std::printf("%s vs single pass: max |difference| %.3g, max |pixel| %.3g, covered %zu\n", name,
              c.max_difference, c.max_magnitude, c.covered);
  return c;
}

// The multi-pass loop against the single pass.
Comparison render_both_ways(const CpcaFile& file, int size, unsigned lighting_seed,
                            const prt::render::IncidentLobe* lobe = nullptr) {
  prt::gl::CpcaRenderer renderer(file);
  if (lobe) renderer.set_lobe(*lobe);
  std::printf("overdraw %.4f\n", renderer.overdraw());
  return compare_with_single_pass(
      file, renderer, size, lighting_seed,
      [](prt::gl::CpcaRenderer& r, const Eigen::Vector3d& e, const Eigen::Matrix4f& vp) {
        r.draw_multipass(e, vp);
      },
      "multipass");
}

// The superclustered draw (grouping `of_cluster`, constants from `source`) against the single
// pass.
Comparison render_superclustered(const CpcaFile& file, int size, unsigned lighting_seed,
                                 const std::vector<std::uint32_t>& of_cluster, bool* exact,
                                 prt::gl::SuperclusterConstants source) {
  prt::gl::CpcaRenderer renderer(file);
  EXPECT_EQ(renderer.set_superclusters(of_cluster, source), "");
  EXPECT_EQ(renderer.supercluster_constants(), source);
  std::printf("%zu superclusters\n", renderer.superclusters());
  return compare_with_single_pass(
      file, renderer, size, lighting_seed,
      [](prt::gl::CpcaRenderer& r, const Eigen::Vector3d& e, const Eigen::Matrix4f& vp) {
        r.draw_superclusters(e, vp);
      },
      "superclusters", exact);
}

// Superclustered draws equal the single pass: within float rounding of the sum for every
// grouping, and exactly with one supercluster (each triangle drawn once, added to zero).
TEST(GlRenderer, SuperclustersMatchSinglePass) {
  prt::gl::Context context;
  for (const TransferKind kind : {TransferKind::Exit, TransferKind::Diffuse}) {
    Spec s;
    s.kind = kind;
    s.channels = 3;
    s.light_order = 3;
    s.exit_order = kind == TransferKind::Exit ? 3 : 0;
    s.vertices = 200;
    s.triangles = 300;
    s.clusters = 6;
    s.pca = 3;
    const CpcaFile file = make_file(s, 51);
    const std::uint32_t* triangles = file.mesh.triangle_indices();
    for (std::size_t budget : {1u, 2u, 4u, 6u}) {
      const auto of = prt::cpca::group_superclusters(file.model.assignment, file.model.clusters,
                                                     triangles, file.mesh.triangles.size(), budget);
      for (const auto source : {prt::gl::SuperclusterConstants::UniformBlock,
                                prt::gl::SuperclusterConstants::BufferTexture}) {
        bool exact = false;
        const Comparison c = render_superclustered(file, 128, 52, of, &exact, source);
        EXPECT_GT(c.covered, 128u * 128u / 10);
        EXPECT_GT(c.max_magnitude, 0.1);
        EXPECT_LE(c.max_difference, kMultipassTolerance * c.max_magnitude) << budget;
        if (budget >= file.model.clusters) {
          EXPECT_TRUE(exact) << "one supercluster";
        }
      }
    }
  }
}

// The superclustered draw's counts: one range per supercluster with exactly the triangles of
// supercluster_triangles; a grouping whose largest supercluster exceeds the uniform-block limit
// is refused with the limit named, and leaves the renderer without superclusters.
TEST(GlRenderer, SuperclusterRangesAndTheBlockLimit) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 8;
  s.exit_order = 8;
  s.vertices = 120;
  s.triangles = 160;
  s.clusters = 8;
  s.pca = 16;
  const CpcaFile file = make_file(s, 53);
  ASSERT_EQ(file.model.clusters, 8u);
  prt::gl::CpcaRenderer renderer(file);
  GLint max_block = 0;
  glGetIntegerv(GL_MAX_UNIFORM_BLOCK_SIZE, &max_block);
  const std::size_t per_cluster = 16 * 17 * 3 * 16;  // 13,056 bytes
  EXPECT_EQ(renderer.max_clusters_per_draw(), static_cast<std::size_t>(max_block) / per_cluster);
  ASSERT_LT(renderer.max_clusters_per_draw(), 8u) << "this GL holds every cluster in one block";
  const std::string why = renderer.set_superclusters(std::vector<std::uint32_t>(8, 0));
  EXPECT_NE(why.find("GL_MAX_UNIFORM_BLOCK_SIZE"), std::string::npos) << why;
  EXPECT_NE(why.find("8 clusters"), std::string::npos) << why;
  EXPECT_FALSE(renderer.has_superclusters());
  // The buffer texture has no per-draw limit.
  EXPECT_EQ(renderer.set_superclusters(std::vector<std::uint32_t>(8, 0),
                                       prt::gl::SuperclusterConstants::BufferTexture),
            "");
  EXPECT_EQ(renderer.superclusters(), 1u);
  const std::uint32_t* triangles = file.mesh.triangle_indices();
  const auto of =
      prt::cpca::group_superclusters(file.model.assignment, 8, triangles,
                                     file.mesh.triangles.size(), renderer.max_clusters_per_draw());
  EXPECT_EQ(renderer.set_superclusters(of), "");
  EXPECT_TRUE(renderer.has_superclusters());
  const auto lists = prt::cpca::supercluster_triangles(file.model.assignment, of, triangles,
                                                       file.mesh.triangles.size());
  ASSERT_EQ(renderer.superclusters(), lists.size());
  std::size_t sum = 0;
  for (std::size_t i = 0; i < lists.size(); ++i) {
    EXPECT_EQ(renderer.supercluster_triangles(i), lists[i].size());
    sum += lists[i].size();
  }
  EXPECT_EQ(renderer.supercluster_triangles_drawn(), sum);
  EXPECT_THROW(renderer.set_superclusters({0, 1}), prt::InternalError);
  EXPECT_THROW(renderer.set_superclusters({0, 2, 2, 2, 2, 2, 2, 2}), prt::InternalError);
}

// The paper's multi-pass draw loop equals the single pass on a random exit mesh whose triangles
// span several clusters.
TEST(GlRenderer, MultipassMatchesSinglePass) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 3;
  s.vertices = 200;
  s.triangles = 300;
  s.clusters = 6;
  s.pca = 3;
  const CpcaFile file = make_file(s, 31);
  ASSERT_EQ(file.model.clusters, 6u);
  {
    prt::gl::CpcaRenderer renderer(file);
    expect_overdraw(file, renderer);
    EXPECT_GT(renderer.overdraw(), 1.5) << "random triangles should span clusters";
  }
  for (unsigned seed : {32u, 33u}) {
    const Comparison c = render_both_ways(file, 128, seed);
    EXPECT_GT(c.covered, 128u * 128u / 10) << "the camera should see the mesh";
    EXPECT_GT(c.max_magnitude, 0.1);
    EXPECT_LE(c.max_difference, kMultipassTolerance * c.max_magnitude);
  }
}

TEST(GlRenderer, IncidentMultipassMatchesSinglePass) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Incident;
  s.channels = 3;
  s.light_order = 4;
  s.vertices = 200;
  s.triangles = 300;
  s.clusters = 6;
  s.pca = 3;
  const CpcaFile file = make_file(s, 35);
  const auto lobe = lobe_of("phong:8", 4, {0.8f, 0.7f, 0.6f});
  const Comparison c = render_both_ways(file, 128, 36, &lobe);
  EXPECT_GT(c.covered, 128u * 128u / 10);
  EXPECT_GT(c.max_magnitude, 0.1);
  EXPECT_LE(c.max_difference, kMultipassTolerance * c.max_magnitude);
}

TEST(GlRenderer, OverdrawCountsTrianglesPerCluster) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Diffuse;
  s.vertices = 60;
  s.triangles = 80;
  s.clusters = 4;
  const CpcaFile file = make_file(s, 41);
  prt::gl::CpcaRenderer renderer(file);
  EXPECT_EQ(renderer.triangles(), 80u);
  expect_overdraw(file, renderer);
  EXPECT_GT(renderer.overdraw(), 1.0);
  EXPECT_LE(renderer.overdraw(), 3.0);
}

TEST(GlRenderer, OneClusterHasOverdrawOne) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.exit_order = 2;
  s.vertices = 40;
  s.triangles = 50;
  s.clusters = 1;
  s.pca = 2;
  const CpcaFile file = make_file(s, 43);
  ASSERT_EQ(file.model.clusters, 1u);
  prt::gl::CpcaRenderer renderer(file);
  EXPECT_EQ(renderer.overdraw(), 1.0);
  EXPECT_EQ(renderer.cluster_triangles(0), 50u);
  const Comparison c = render_both_ways(file, 64, 44);
  EXPECT_GT(c.max_magnitude, 0.0);
  EXPECT_LE(c.max_difference, kMultipassTolerance * c.max_magnitude);
}

TEST(GlRenderer, OffscreenTargetClearsToZero) {
  prt::gl::Context context;
  prt::gl::OffscreenTarget target(7, 5);
  target.clear();
  const std::vector<float> rgb = target.read_rgb();
  ASSERT_EQ(rgb.size(), 7u * 5u * 3u);
  for (float v : rgb) ASSERT_EQ(v, 0.0f);
  EXPECT_THROW(prt::gl::OffscreenTarget(0, 4), std::runtime_error);
}

}  // namespace

namespace {

// ---- draw_colours ----------------------------------------------------------------------------

// The depth buffer of `target` (bound), width x height floats, rows bottom to top.
std::vector<float> read_depth(const prt::gl::OffscreenTarget& target) {
  glBindFramebuffer(GL_FRAMEBUFFER, target.framebuffer());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> depth(static_cast<std::size_t>(target.width() * target.height()), -1.0f);
  glReadPixels(0, 0, target.width(), target.height(), GL_DEPTH_COMPONENT, GL_FLOAT, depth.data());
  return depth;
}

// One screen-covering triangle, identity view-projection: each pixel is the barycentric mix of
// the three vertex colours (values outside [0, 1] too: the target is float).
TEST(GlRenderer, DrawColoursInterpolatesVertexColours) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Diffuse;
  s.channels = 3;
  s.vertices = 3;
  s.triangles = 1;
  s.clusters = 1;
  s.pca = 1;
  CpcaFile file = make_file(s, 51);
  file.mesh.positions = {{-1.0f, -1.0f, 0.0f}, {3.0f, -1.0f, 0.0f}, {-1.0f, 3.0f, 0.0f}};
  file.mesh.triangles = {{0, 1, 2}};
  prt::gl::CpcaRenderer renderer(file);
  const std::vector<float> colours = {1.0f, 0.0f, 0.25f, 0.0f, 2.0f, -0.5f, 0.5f, 0.125f, 3.0f};
  constexpr int kSize = 16;
  prt::gl::OffscreenTarget target(kSize, kSize);
  target.clear();
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  renderer.draw_colours(colours, Eigen::Matrix4f::Identity());
  const std::vector<float> pixels = target.read_rgb();
  ASSERT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
  constexpr double kScale = 3.0;  // the largest |colour|
  for (int j = 0; j < kSize; ++j) {
    for (int i = 0; i < kSize; ++i) {
      const double x = (i + 0.5) / kSize * 2 - 1, y = (j + 0.5) / kSize * 2 - 1;
      const double b = (x + 1) / 4, c = (y + 1) / 4, a = 1 - b - c;
      const std::size_t at = 3 * static_cast<std::size_t>(j * kSize + i);
      for (std::size_t ch = 0; ch < 3; ++ch) {
        const double expected = a * colours[ch] + b * colours[3 + ch] + c * colours[6 + ch];
        ASSERT_NEAR(pixels[at + ch], expected, kInterpolationTolerance * kScale)
            << "pixel " << i << "," << j << " channel " << ch;
      }
    }
  }
}

// On a random mesh seen through a perspective camera: draw_colours() with the vertex radiance
// as colours reproduces draw(), and its depths are bit-identical to draw()'s (a GL_EQUAL pass
// after draw() reaches exactly the pixels draw() covered). draw() is unchanged afterwards.
TEST(GlRenderer, DrawColoursMatchesDrawAndItsDepth) {
  prt::gl::Context context;
  Spec s;
  s.kind = TransferKind::Exit;
  s.channels = 3;
  s.light_order = 3;
  s.exit_order = 3;
  s.vertices = 200;
  s.triangles = 300;
  s.clusters = 6;
  s.pca = 3;
  const CpcaFile file = make_file(s, 53);
  prt::gl::CpcaRenderer renderer(file);
  const auto constants = prt::render::compute_constants(file, random_lighting(3, 54));
  Eigen::Vector3f lo = file.mesh.positions[0], hi = lo;
  for (const auto& p : file.mesh.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Eigen::Vector3f centre = (lo + hi) / 2;
  const Eigen::Vector3f eye = centre + 8.0f * Eigen::Vector3f(-0.2f, 0.5f, 1.0f).normalized();
  const Eigen::Matrix4f view_projection =
      prt::gl::perspective(0.8f, 1.0f, 1.0f, 20.0f) *
      prt::gl::look_at(eye, centre, Eigen::Vector3f(0.0f, 1.0f, 0.0f));
  const Eigen::Vector3d eye_d = eye.cast<double>();
  const std::vector<float> radiance = renderer.vertex_radiance_gpu(constants, eye_d);

  constexpr int kSize = 96;
  prt::gl::OffscreenTarget target(kSize, kSize);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_BLEND);
  target.clear();
  renderer.draw(eye_d, view_projection);
  const std::vector<float> drawn = target.read_rgb();
  const std::vector<float> drawn_depth = read_depth(target);

  target.clear();
  renderer.draw_colours(radiance, view_projection);
  const std::vector<float> coloured = target.read_rgb();
  const std::vector<float> coloured_depth = read_depth(target);
  EXPECT_EQ(coloured_depth, drawn_depth);
  double largest = 0, difference = 0;
  for (std::size_t i = 0; i < drawn.size(); ++i) {
    largest = std::max(largest, std::abs(double(drawn[i])));
    difference = std::max(difference, std::abs(double(coloured[i]) - double(drawn[i])));
  }
  EXPECT_GT(largest, 0.1);
  EXPECT_LE(difference, kInterpolationTolerance * largest);

  // GL_EQUAL after draw(): a constant colour reaches exactly the covered pixels.
  target.clear();
  renderer.draw(eye_d, view_projection);
  glDepthFunc(GL_EQUAL);
  glDepthMask(GL_FALSE);
  renderer.draw_colours(std::vector<float>(3 * renderer.vertices(), 7.0f), view_projection);
  glDepthMask(GL_TRUE);
  glDepthFunc(GL_LESS);
  const std::vector<float> equal = target.read_rgb();
  std::size_t covered = 0;
  for (std::size_t p = 0; p < drawn_depth.size(); ++p) {
    const bool is_covered = drawn_depth[p] < 1.0f;
    covered += is_covered;
    // Perspective-correct interpolation of a constant is exact only to float rounding.
    for (std::size_t c = 0; c < 3; ++c)
      ASSERT_NEAR(equal[3 * p + c], is_covered ? 7.0f : 0.0f, kInterpolationTolerance * 7.0)
          << "pixel " << p % kSize << "," << p / kSize << " depth " << drawn_depth[p];
  }
  EXPECT_GT(covered, drawn_depth.size() / 10);

  // draw() after draw_colours(): the same image as before.
  target.clear();
  renderer.draw(eye_d, view_projection);
  EXPECT_EQ(target.read_rgb(), drawn);
  glDisable(GL_DEPTH_TEST);
  EXPECT_EQ(glGetError(), static_cast<GLenum>(GL_NO_ERROR));
}

TEST(GlRenderer, DrawColoursRejectsWrongSize) {
  prt::gl::Context context;
  Spec s;
  const CpcaFile file = make_file(s, 55);
  prt::gl::CpcaRenderer renderer(file);
  EXPECT_THROW(renderer.draw_colours(std::vector<float>(3 * renderer.vertices() - 1, 0.0f),
                                     Eigen::Matrix4f::Identity()),
               prt::InternalError);
  EXPECT_THROW(renderer.draw_colours({}, Eigen::Matrix4f::Identity()), prt::InternalError);
}

}  // namespace
