#include "host/bake/pifu.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <string>

#include "host/core/error.h"
#include "host/core/parallel.h"
#include "host/core/random.h"
#include "host/rays/ray_caster.h"

namespace prt {

namespace {

constexpr double kPi = std::numbers::pi;
// Vertices per parallel task: enough rays (64 x 1600) to amortise the hand-out.
constexpr std::size_t kVerticesPerTask = 64;
constexpr int kMaxN = 4096;

}  // namespace

void pifu_sh(double theta, double phi, double* out) {
  // K_l^m = sqrt((2l+1)/(4 pi) (l-m)!/(l+m)!), P_l^m with the Condon-Shortley phase:
  // P_1^1 = -s, P_2^1 = -3 c s, P_2^2 = 3 s^2 (c = cos theta, s = sin theta >= 0).
  const double c = std::cos(theta), s = std::sqrt((1.0 - c) * (1.0 + c));
  const double k00 = std::sqrt(1 / (4 * kPi));
  const double k10 = std::sqrt(3 / (4 * kPi)), k11 = std::sqrt(3 / (4 * kPi) / 2);
  const double k20 = std::sqrt(5 / (4 * kPi)), k21 = std::sqrt(5 / (4 * kPi) / 6),
               k22 = std::sqrt(5 / (4 * kPi) / 24);
  const double r2 = std::sqrt(2.0);
  const double p11 = -s, p21 = -3 * c * s, p22 = 3 * s * s, p20 = 0.5 * (3 * c * c - 1);
  out[0] = k00;
  out[1] = r2 * k11 * std::sin(phi) * p11;  // m = -1
  out[2] = k10 * c;                         // m = 0
  out[3] = r2 * k11 * std::cos(phi) * p11;  // m = 1
  out[4] = r2 * k22 * std::sin(2 * phi) * p22;
  out[5] = r2 * k21 * std::sin(phi) * p21;
  out[6] = k20 * p20;
  out[7] = r2 * k21 * std::cos(phi) * p21;
  out[8] = r2 * k22 * std::cos(2 * phi) * p22;
}

Eigen::Vector3d pifu_direction(double theta, double phi) {
  return {-std::sin(theta) * std::cos(phi), -std::sin(theta) * std::sin(phi), std::cos(theta)};
}

std::vector<Eigen::Vector3d> trimesh_vertex_normals(const Mesh& mesh) {
  std::vector<Eigen::Vector3d> sum(mesh.positions.size(), Eigen::Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    for (std::uint32_t v : t)
      if (v >= mesh.positions.size()) throw InternalError("trimesh_vertex_normals: bad index");
    Eigen::Vector3d p[3];
    for (int k = 0; k < 3; ++k) p[k] = mesh.positions[t[k]].cast<double>();
    const Eigen::Vector3d cross = (p[1] - p[0]).cross(p[2] - p[0]);
    const double norm = cross.norm();
    if (!(norm > 0)) continue;  // trimesh: a degenerate face's normal is zero
    const Eigen::Vector3d n = cross / norm;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d a = (p[(k + 1) % 3] - p[k]).normalized();
      const Eigen::Vector3d b = (p[(k + 2) % 3] - p[k]).normalized();
      sum[t[k]] += std::acos(std::clamp(a.dot(b), -1.0, 1.0)) * n;
    }
  }
  for (Eigen::Vector3d& n : sum) {
    const double norm = n.norm();
    n = norm > 0 ? Eigen::Vector3d(n / norm) : Eigen::Vector3d::Zero();
  }
  return sum;
}

double pifu_offset(const Mesh& mesh) {
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (const auto& t : mesh.triangles)
    for (std::uint32_t v : t) {
      lo = lo.cwiseMin(mesh.positions[v].cast<double>());
      hi = hi.cwiseMax(mesh.positions[v].cast<double>());
    }
  if (mesh.triangles.empty()) return 0;
  return kPifuOffsetFraction * (hi - lo).minCoeff();
}

std::vector<double> pifu_bounce(const Mesh& mesh, const PifuOptions& options) {
  if (options.n < 1 || options.n > kMaxN)
    throw InputError::value("n", std::to_string(options.n) + " is outside [1, " +
                                     std::to_string(kMaxN) + "]");
  const RayCaster caster(mesh);
  const auto n = static_cast<std::size_t>(options.n);
  const std::size_t count = n * n;
  // The direction set: x, y jittered over an n x n grid; their angles, direction and basis.
  std::vector<Eigen::Vector3d> dirs(count);
  std::vector<double> basis(count * kPifuCoeffs);
  SplitMix64 rng(options.seed);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t k = i * n + j;
      const double x = (static_cast<double>(i) + rng.uniform()) / static_cast<double>(n);
      const double y = (static_cast<double>(j) + rng.uniform()) / static_cast<double>(n);
      const double theta = std::acos(1 - 2 * x), phi = 2 * kPi * y;
      dirs[k] = pifu_direction(theta, phi);
      pifu_sh(theta, phi, &basis[k * kPifuCoeffs]);
    }
  const std::vector<Eigen::Vector3d> normals = trimesh_vertex_normals(mesh);
  const double delta = pifu_offset(mesh);
  const double weight = 4 * kPi / static_cast<double>(count);
  const std::size_t vertices = mesh.positions.size();
  std::vector<double> out(vertices * kPifuCoeffs, 0.0);
  const std::size_t tasks = (vertices + kVerticesPerTask - 1) / kVerticesPerTask;
  parallel_for(
      tasks,
      [&](std::size_t task, unsigned) {
        std::vector<Eigen::Vector3f> origins, ray_dirs;
        std::vector<double> dots;
        std::vector<std::size_t> which;
        std::vector<std::uint8_t> visible;
        const std::size_t end = std::min(vertices, (task + 1) * kVerticesPerTask);
        for (std::size_t v = task * kVerticesPerTask; v < end; ++v) {
          const Eigen::Vector3d& nv = normals[v];
          if (nv.isZero()) continue;  // unreferenced: n . d = 0 for every d
          const Eigen::Vector3f origin =
              (mesh.positions[v].cast<double>() + delta * nv).cast<float>();
          origins.clear();
          ray_dirs.clear();
          dots.clear();
          which.clear();
          for (std::size_t k = 0; k < count; ++k) {
            const double dot = nv.dot(dirs[k]);
            if (!(dot > 0)) continue;  // their `front = dots > 0`
            origins.push_back(origin);
            ray_dirs.push_back(dirs[k].cast<float>());
            dots.push_back(dot);
            which.push_back(k);
          }
          visible.assign(origins.size(), 0);
          caster.occluded(origins.data(), ray_dirs.data(), origins.size(), 0.0f, visible.data());
          double acc[kPifuCoeffs] = {};
          for (std::size_t r = 0; r < origins.size(); ++r) {
            if (!visible[r]) continue;
            const double* y = &basis[which[r] * kPifuCoeffs];
            for (int c = 0; c < kPifuCoeffs; ++c) acc[c] += dots[r] * y[c];
          }
          for (int c = 0; c < kPifuCoeffs; ++c) out[v * kPifuCoeffs + c] = weight * acc[c];
        }
      },
      options.threads);
  return out;
}

}  // namespace prt
