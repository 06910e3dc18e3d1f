#include "host/pipeline/measure.h"

#include <cmath>
#include <numbers>
#include <random>

#include "host/io/cpca_file.h"
#include "host/core/sh.h"

namespace prt::cli {

Samples pick_samples(const Mesh& mesh, std::size_t count, bool glossy, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, mesh.positions.size() - 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Samples s;
  for (std::size_t i = 0; i < count; ++i) {
    const auto p = static_cast<std::uint32_t>(pick(rng));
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
                             const Eigen::Vector3d& w, const render::Lighting& l) {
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

double compression_radiance_error(const BakeFile& bake, const cpca::Model& model,
                                  const render::Lighting& l, std::size_t count,
                                  std::uint64_t seed) {
  const bool glossy = bake.header.kind == TransferKind::Exit;
  const Samples s = pick_samples(bake.mesh, count, glossy, seed);
  const std::size_t dims = cpca_point_dims(bake.header);
  std::vector<float> x(dims);
  std::vector<Eigen::Vector3d> raw, rec;
  for (std::size_t i = 0; i < s.vertices.size(); ++i) {
    cpca::reconstruct(model, s.vertices[i], x.data());
    rec.push_back(prt_radiance(bake.header, bake.mesh, s.vertices[i], x.data(), s.views[i], l));
    raw.push_back(prt_radiance(bake.header, bake.mesh, s.vertices[i],
                               &bake.transfer[s.vertices[i] * dims], s.views[i], l));
  }
  return relative_rms(rec, raw);
}

Eigen::MatrixX3d lighting_coefficients(const render::Lighting& l) {
  const int n = l.order * l.order;
  Eigen::MatrixX3d coeffs(n, 3);
  for (int c = 0; c < 3; ++c)
    for (int j = 0; j < n; ++j) coeffs(j, c) = l.rgb[static_cast<std::size_t>(c * n + j)];
  return coeffs;
}

Environment lighting_environment(const render::Lighting& l) {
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

Environment reference_environment(const render::Environment& env, char up) {
  Environment base = env.builtin
                         ? sampled_environment(render::default_environment_radiance, env.map)
                         : equirect_environment(env.map);
  if (up == 'z') return base;
  // L_world(s) = L_env(Q^T s), Q = up_rotation(up): the renderer's frame (host/lighting/environment.h);
  // the distribution draws in the map's frame, rotated by Q.
  const Eigen::Matrix3d q = render::up_rotation(up);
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

}  // namespace prt::cli
