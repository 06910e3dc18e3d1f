#include "host/pipeline/measure.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "host/core/sh.h"

namespace prt::pipeline {

namespace {

// Spreads the low 16 bits of x to the even bits of the result.
std::uint32_t spread_bits(std::uint32_t x) {
  x &= 0xffffu;
  x = (x | (x << 8)) & 0x00ff00ffu;
  x = (x | (x << 4)) & 0x0f0f0f0fu;
  x = (x | (x << 2)) & 0x33333333u;
  x = (x | (x << 1)) & 0x55555555u;
  return x;
}

// A key that orders directions along a Morton curve over the octahedral map of the sphere:
// directions close in key are close on the sphere.
std::uint32_t normal_key(const Eigen::Vector3f& n) {
  const float l1 = std::abs(n.x()) + std::abs(n.y()) + std::abs(n.z());
  float x = l1 > 0 ? n.x() / l1 : 0.0f, y = l1 > 0 ? n.y() / l1 : 0.0f;
  if (n.z() < 0) {
    const float fx = (1.0f - std::abs(y)) * (x >= 0 ? 1.0f : -1.0f);
    const float fy = (1.0f - std::abs(x)) * (y >= 0 ? 1.0f : -1.0f);
    x = fx;
    y = fy;
  }
  auto q = [](float c) {
    const float u = std::clamp(0.5f * (c + 1.0f), 0.0f, 1.0f);
    return static_cast<std::uint32_t>(u * 65535.0f + 0.5f);
  };
  return spread_bits(q(x)) | (spread_bits(q(y)) << 1);
}

}  // namespace

std::vector<std::uint32_t> normal_order(const Mesh& mesh, char up) {
  const Eigen::Matrix3f to_env = lighting::up_rotation(up).transpose().cast<float>();
  std::vector<std::uint32_t> order(mesh.positions.size());
  std::vector<std::uint32_t> key(order.size());
  for (std::size_t v = 0; v < order.size(); ++v) {
    order[v] = static_cast<std::uint32_t>(v);
    key[v] = normal_key(to_env * mesh.normals[v]);
  }
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return key[a] != key[b] ? key[a] < key[b] : a < b;
  });
  return order;
}

Samples pick_samples(const Mesh& mesh, std::size_t count, bool glossy, std::uint64_t seed,
                     char up) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<std::uint32_t> order = normal_order(mesh, up);
  const double V = static_cast<double>(order.size());
  Samples s;
  for (std::size_t i = 0; i < count; ++i) {
    const double at = (static_cast<double>(i) + u(rng)) * V / static_cast<double>(count);
    const auto p = order[std::min(order.size() - 1, static_cast<std::size_t>(at))];
    const Eigen::Vector3d n = mesh.normals[p].cast<double>();
    const Eigen::Vector3d t = mesh.tangents[p].cast<double>();
    const Eigen::Vector3d b = mesh.bitangents[p].cast<double>();
    Eigen::Vector3d w = n;
    if (glossy) {
      const double theta = (20.0 + 40.0 * u(rng)) * std::numbers::pi / 180.0,
                   phi = 2 * std::numbers::pi * u(rng);
      w = std::sin(theta) * (std::cos(phi) * t + std::sin(phi) * b) + std::cos(theta) * n;
    }
    s.vertices.push_back(p);
    s.views.push_back(w.normalized());
  }
  return s;
}

Eigen::Vector3d prt_radiance(const BakeHeader& h, const Mesh& mesh, std::uint32_t p, const float* x,
                             const Eigen::Vector3d& w, const lighting::Lighting& l) {
  const std::size_t rows = h.rows(), cols = h.cols();
  std::vector<double> y(rows, 1.0);
  if (h.kind == TransferKind::Exit) {
    const Eigen::Vector3d v(mesh.tangents[p].cast<double>().dot(w),
                            mesh.bitangents[p].cast<double>().dot(w),
                            mesh.normals[p].cast<double>().dot(w));
    sh::evaluate(static_cast<int>(h.exit_order), v.normalized(), y.data());
  }
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int c = 0; c < 3; ++c) {
    const float* tc = x + (h.channels == 3 ? static_cast<std::size_t>(c) : 0) * rows * cols;
    const float* lc = l.rgb.data() + static_cast<std::size_t>(c) * cols;
    double sum = 0;
    for (std::size_t r = 0; r < rows; ++r) {
      double e = 0;
      for (std::size_t j = 0; j < cols; ++j) e += double{tc[r * cols + j]} * double{lc[j]};
      sum += y[r] * e;
    }
    out[c] = sum;
  }
  return out;
}

namespace {

// prt_radiance at every pair of s: from the CPCA reconstruction when `model` is given, else from
// the bake's uncompressed transfer.
std::vector<Eigen::Vector3d> sample_radiance(const BakeFile& bake, const cpca::Model* model,
                                             const Samples& s, const lighting::Lighting& l) {
  const std::size_t dims = cpca_point_dims(bake.header);
  std::vector<float> x(dims);
  std::vector<Eigen::Vector3d> out;
  out.reserve(s.vertices.size());
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    const float* t = &bake.transfer[s.vertices[i] * dims];
    if (model) {
      cpca::reconstruct(*model, s.vertices[i], x.data());
      t = x.data();
    }
    out.push_back(prt_radiance(bake.header, bake.mesh, s.vertices[i], t, s.views[i], l));
  }
  return out;
}

}  // namespace

double compression_radiance_error(const BakeFile& bake, const cpca::Model& model,
                                  const lighting::Lighting& l, std::size_t count,
                                  std::uint64_t seed) {
  const bool glossy = bake.header.kind == TransferKind::Exit;
  const Samples s = pick_samples(bake.mesh, count, glossy, seed, bake.header.up);
  return relative_rms(sample_radiance(bake, &model, s, l), sample_radiance(bake, nullptr, s, l));
}

ReferenceOptions scene_reference_options(const Material& material, int bounces, bool shadows,
                                         std::size_t samples, std::uint64_t path_seed) {
  ReferenceOptions ro;
  ro.material = material;
  ro.bounces = bounces;
  ro.shadows = shadows;
  ro.samples = samples;
  ro.seed = path_seed;
  return ro;
}

BakeCheck check_bake(const BakeFile& bake, const cpca::Model* model, const Material& material,
                     const lighting::Environment& env, sh::Window window, std::size_t count,
                     std::size_t samples, std::uint64_t seed) {
  const BakeHeader& h = bake.header;
  if (h.kind == TransferKind::Incident)
    throw InternalError("check_bake: transferred-incident bakes have no exit radiance");
  const bool glossy = h.kind == TransferKind::Exit;
  const Samples s = pick_samples(bake.mesh, count, glossy, seed, h.up);
  const lighting::Lighting l =
      lighting::scene_lighting(env, static_cast<int>(h.light_order), h.up, window);
  const ReferenceOptions ro = scene_reference_options(
      material, static_cast<int>(h.bounces), h.shadows, samples, seed + kReferencePathSeedOffset);
  const ReferenceResult ref =
      reference_radiance(bake.mesh, s.vertices, s.views, reference_environment(env, h.up), ro);
  BakeCheck c;
  const std::vector<Eigen::Vector3d> prt = sample_radiance(bake, model, s, l);
  c.total = relative_rms(prt, ref.radiance);
  c.noise = relative_noise(ref);
  c.corrected = std::sqrt(std::max(0.0, c.total * c.total - c.noise * c.noise));
  double den = 0;
  for (const Eigen::Vector3d& r : ref.radiance) den += r.squaredNorm();
  const std::size_t n = prt.size();
  if (den > 0 && n > 1) {
    const double c2 = c.corrected * c.corrected;
    double spread = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double a = (prt[i] - ref.radiance[i]).squaredNorm() - ref.std_error[i].squaredNorm();
      const double d = a - c2 * ref.radiance[i].squaredNorm();
      spread += d * d;
    }
    c.corrected_sq_std_error =
        std::sqrt(spread * static_cast<double>(n) / static_cast<double>(n - 1)) / den;
  }
  c.seconds = ref.seconds;
  c.vertices = s.vertices.size();
  c.samples = samples;
  return c;
}

Eigen::MatrixX3d lighting_coefficients(const lighting::Lighting& l) {
  const int n = l.order * l.order;
  Eigen::MatrixX3d coeffs(n, 3);
  for (int c = 0; c < 3; ++c)
    for (int j = 0; j < n; ++j) coeffs(j, c) = l.rgb[static_cast<std::size_t>(c * n + j)];
  return coeffs;
}

Environment lighting_environment(const lighting::Lighting& l) {
  return sh_environment(l.order, lighting_coefficients(l));
}

double relative_rms(const std::vector<Eigen::Vector3d>& prt,
                    const std::vector<Eigen::Vector3d>& ref) {
  double num = 0, den = 0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    num += (prt[i] - ref[i]).squaredNorm();
    den += ref[i].squaredNorm();
  }
  return den > 0 ? std::sqrt(num / den) : 0.0;
}

Environment reference_environment(const lighting::Environment& env, char up) {
  Environment base = env.builtin
                         ? sampled_environment(lighting::default_environment_radiance, env.map)
                         : equirect_environment(env.map);
  if (up == 'z') return base;
  // L_world(s) = L_env(Q^T s), Q = up_rotation(up): the renderer's frame (host/lighting/environment.h);
  // the distribution draws in the map's frame, rotated by Q.
  const Eigen::Matrix3d q = lighting::up_rotation(up);
  Environment out([f = base.radiance, qt = Eigen::Matrix3d(q.transpose())](
                      const Eigen::Vector3d& s) { return f(qt * s); },
                  base.distribution);
  out.distribution_to_world = q;
  return out;
}

double relative_noise(const ReferenceResult& r) {
  double noise = 0, norm = 0;
  for (std::size_t i = 0; i < r.radiance.size(); ++i) {
    noise += r.std_error[i].squaredNorm();
    norm += r.radiance[i].squaredNorm();
  }
  return norm > 0 ? std::sqrt(noise / norm) : 0.0;
}

}  // namespace prt::pipeline
