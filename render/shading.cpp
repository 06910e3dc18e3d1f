// The CPU side of rendering a .cpca file: cluster constants, reference per-vertex radiance,
// lighting rotation and the built-in environment. Formulas: render/shading.h.
#include "render/shading.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "host/error.h"
#include "host/sh.h"
#include "host/sh_projection.h"
#include "host/sh_rotation.h"

namespace prt::render {
namespace {

// Sizes of one file's transfer as the renderer sees it.
struct Shape {
  std::size_t channels = 1;  // transfer channels (1 or 3)
  std::size_t rows = 1;      // N_r (1 for diffuse)
  std::size_t cols = 0;      // N_l
  std::size_t dims = 0;      // channels x rows x cols
  bool exit = false;
};

// InputError("cpca", ...) for a kind the renderer does not draw.
Shape shape_of(const CpcaFile& file) {
  const CpcaHeader& h = file.header;
  if (h.kind == TransferKind::Incident)
    throw InputError("cpca",
                     "transferred-incident files cannot be rendered (compress a diffuse or exit "
                     "bake)");
  Shape s;
  s.channels = h.channels;
  s.rows = h.rows();
  s.cols = h.cols();
  s.dims = s.channels * s.rows * s.cols;
  s.exit = h.kind == TransferKind::Exit;
  return s;
}

void check_lighting(const CpcaFile& file, const Lighting& lighting) {
  const std::uint32_t order = file.header.light_order;
  if (lighting.order < 0 || static_cast<std::uint32_t>(lighting.order) != order)
    throw InputError("lighting", "order " + std::to_string(lighting.order) +
                                     " does not match the file's light order " +
                                     std::to_string(order));
  const std::size_t n = std::size_t{order} * order;
  if (lighting.rgb.size() != 3 * n)
    throw InputError("lighting", "has " + std::to_string(lighting.rgb.size()) +
                                     " coefficients, order " + std::to_string(order) +
                                     " RGB needs " + std::to_string(3 * n));
}

// The transfer channel applied to light channel c.
std::size_t transfer_channel(const Shape& s, std::size_t c) { return s.channels == 3 ? c : 0; }

// v_local = F^T normalize(eye - x) for vertex p, F = (tangent, bitangent, normal). When the eye
// sits on the vertex (no direction), the normal direction (0, 0, 1) is used. Renormalised so
// that float frames still give a unit vector for sh::evaluate.
Eigen::Vector3d local_view(const Mesh& mesh, std::size_t p, const Eigen::Vector3d& eye) {
  const Eigen::Vector3d d = eye - mesh.positions[p].cast<double>();
  const double len = d.norm();
  if (!(len > 0) || !std::isfinite(len)) return Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d v = d / len;
  Eigen::Vector3d local(mesh.tangents[p].cast<double>().dot(v),
                        mesh.bitangents[p].cast<double>().dot(v),
                        mesh.normals[p].cast<double>().dot(v));
  const double ll = local.norm();
  if (!(ll > 0)) return Eigen::Vector3d::UnitZ();
  return local / ll;
}

// rgb[p] from e_p[c][r] (3 x rows, double): diffuse takes row 0, exit dots with y(v_local).
void finish_vertex(const CpcaFile& file, const Shape& s, std::size_t p,
                   const Eigen::Vector3d& eye, const std::vector<double>& e,
                   std::vector<double>& y, std::vector<float>* rgb) {
  if (!s.exit) {
    for (std::size_t c = 0; c < 3; ++c) (*rgb)[3 * p + c] = static_cast<float>(e[c * s.rows]);
    return;
  }
  sh::evaluate(static_cast<int>(file.header.exit_order), local_view(file.mesh, p, eye), y.data());
  for (std::size_t c = 0; c < 3; ++c) {
    double sum = 0;
    for (std::size_t r = 0; r < s.rows; ++r) sum += y[r] * e[c * s.rows + r];
    (*rgb)[3 * p + c] = static_cast<float>(sum);
  }
}

}  // namespace

ClusterConstants compute_constants(const CpcaFile& file, const Lighting& lighting) {
  const Shape s = shape_of(file);
  check_lighting(file, lighting);
  const cpca::Model& m = file.model;
  const std::size_t k_count = m.clusters;
  const std::size_t stride = static_cast<std::size_t>(m.max_pca);
  const std::size_t terms = stride + 1;
  PRT_CHECK(m.dims == s.dims && m.means.size() == k_count * s.dims &&
            m.basis.size() == k_count * stride * s.dims && m.pca_count.size() == k_count);

  ClusterConstants out;
  out.clusters = k_count;
  out.terms = static_cast<int>(terms);
  out.rows = static_cast<int>(s.rows);
  out.values.assign(k_count * terms * 3 * s.rows, 0.0f);
  const float* l = lighting.rgb.data();
  for (std::size_t k = 0; k < k_count; ++k) {
    const std::size_t used = static_cast<std::size_t>(m.pca_count[k]);
    for (std::size_t i = 0; i <= used && i < terms; ++i) {
      const float* b = i == 0 ? &m.means[k * s.dims] : &m.basis[(k * stride + i - 1) * s.dims];
      float* e = &out.values[(k * terms + i) * 3 * s.rows];
      for (std::size_t c = 0; c < 3; ++c) {
        const float* bc = b + transfer_channel(s, c) * s.rows * s.cols;
        const float* lc = l + c * s.cols;
        for (std::size_t r = 0; r < s.rows; ++r) {
          double sum = 0;
          for (std::size_t j = 0; j < s.cols; ++j)
            sum += double{bc[r * s.cols + j]} * double{lc[j]};
          e[c * s.rows + r] = static_cast<float>(sum);
        }
      }
    }
  }
  return out;
}

void vertex_radiance(const CpcaFile& file, const ClusterConstants& constants,
                     const Eigen::Vector3d& eye, std::vector<float>* rgb) {
  PRT_CHECK(rgb != nullptr);
  const Shape s = shape_of(file);
  const cpca::Model& m = file.model;
  const std::size_t stride = static_cast<std::size_t>(m.max_pca);
  const std::size_t terms = stride + 1;
  const std::size_t v_count = file.header.vertices;
  if (constants.clusters != m.clusters || constants.terms < 0 ||
      static_cast<std::size_t>(constants.terms) != terms || constants.rows < 0 ||
      static_cast<std::size_t>(constants.rows) != s.rows ||
      constants.values.size() != m.clusters * terms * 3 * s.rows)
    throw InternalError("vertex_radiance: constants of " + std::to_string(constants.clusters) +
                        " clusters, " + std::to_string(constants.terms) + " terms, " +
                        std::to_string(constants.rows) + " rows (" +
                        std::to_string(constants.values.size()) + " values) for a file of " +
                        std::to_string(m.clusters) + " clusters, " + std::to_string(terms) +
                        " terms, " + std::to_string(s.rows) + " rows");
  PRT_CHECK(m.assignment.size() == v_count && m.weights.size() == v_count * stride &&
            m.pca_count.size() == m.clusters && file.mesh.positions.size() == v_count);
  PRT_CHECK(!s.exit || file.mesh.has_frames());

  rgb->assign(3 * v_count, 0.0f);
  std::vector<double> e(3 * s.rows);
  std::vector<double> y(s.rows);
  const std::size_t block = 3 * s.rows;
  for (std::size_t p = 0; p < v_count; ++p) {
    const std::size_t k = m.assignment[p];
    PRT_CHECK(k < m.clusters);
    const std::size_t used = static_cast<std::size_t>(m.pca_count[k]);
    const float* ek = &constants.values[k * terms * block];
    for (std::size_t q = 0; q < block; ++q) e[q] = ek[q];
    for (std::size_t i = 1; i <= used && i < terms; ++i) {
      const double w = m.weights[p * stride + i - 1];
      const float* ei = ek + i * block;
      for (std::size_t q = 0; q < block; ++q) e[q] += w * double{ei[q]};
    }
    finish_vertex(file, s, p, eye, e, y, rgb);
  }
}

void vertex_radiance_uncompressed(const CpcaFile& file, const Lighting& lighting,
                                  const Eigen::Vector3d& eye, std::vector<float>* rgb) {
  PRT_CHECK(rgb != nullptr);
  const Shape s = shape_of(file);
  if (!file.header.has_reference)
    throw InputError("cpca",
                     "the file holds no uncompressed transfer (compress with "
                     "--keep-uncompressed to view it)");
  check_lighting(file, lighting);
  const std::size_t v_count = file.header.vertices;
  PRT_CHECK(file.reference.size() == v_count * s.dims && file.mesh.positions.size() == v_count);
  PRT_CHECK(!s.exit || file.mesh.has_frames());

  rgb->assign(3 * v_count, 0.0f);
  std::vector<double> e(3 * s.rows);
  std::vector<double> y(s.rows);
  const float* l = lighting.rgb.data();
  for (std::size_t p = 0; p < v_count; ++p) {
    const float* t = &file.reference[p * s.dims];
    for (std::size_t c = 0; c < 3; ++c) {
      const float* tc = t + transfer_channel(s, c) * s.rows * s.cols;
      const float* lc = l + c * s.cols;
      for (std::size_t r = 0; r < s.rows; ++r) {
        double sum = 0;
        for (std::size_t j = 0; j < s.cols; ++j) sum += double{tc[r * s.cols + j]} * double{lc[j]};
        e[c * s.rows + r] = sum;
      }
    }
    finish_vertex(file, s, p, eye, e, y, rgb);
  }
}

Lighting rotate(const Lighting& lighting, const Eigen::Matrix3d& rotation) {
  if (lighting.order < 1 || lighting.order > sh::kMaxOrder)
    throw InputError("lighting", "order " + std::to_string(lighting.order) + " is outside [1, " +
                                     std::to_string(sh::kMaxOrder) + "]");
  const std::size_t n = static_cast<std::size_t>(lighting.order) *
                        static_cast<std::size_t>(lighting.order);
  if (lighting.rgb.size() != 3 * n)
    throw InputError("lighting", "has " + std::to_string(lighting.rgb.size()) +
                                     " coefficients, order " + std::to_string(lighting.order) +
                                     " RGB needs " + std::to_string(3 * n));
  const sh::Rotation rot(lighting.order, rotation);
  Lighting out;
  out.order = lighting.order;
  out.rgb.resize(3 * n);
  std::vector<double> in(n), res(n);
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t j = 0; j < n; ++j) in[j] = lighting.rgb[c * n + j];
    rot.apply(in.data(), res.data());
    for (std::size_t j = 0; j < n; ++j) out.rgb[c * n + j] = static_cast<float>(res[j]);
  }
  return out;
}

// The default environment, per channel c (s a unit direction, z up):
//   L_c(s) = sky_c (0.7 + 0.3 z) + sun_c ((1 + s . d) / 2)^4,
//   sky = (0.55, 0.65, 0.85) (bluish, brighter towards +z, dimmer but lit below the horizon),
//   sun = (0.8, 0.65, 0.45) (warm), d = normalize(0.4, 0.3, 0.85).
// Both terms are polynomials of degree <= 4 in s, so L has band <= 4: sh::project's default
// rule projects it exactly at any order (bands >= 5 are zero to rounding) and for order >= 5 the
// SH sum is L itself, which is non-negative (each term is). For orders 1..4 the truncation
// keeps the sum non-negative too: the sky term outweighs the sun lobe's ringing (checked at
// every order in tests/shading_test.cpp).
Lighting default_environment(int order) {
  if (order < 1 || order > sh::kMaxOrder)
    throw InputError("lighting", "order " + std::to_string(order) + " is outside [1, " +
                                     std::to_string(sh::kMaxOrder) + "]");
  const Eigen::Vector3d sun_dir = Eigen::Vector3d(0.4, 0.3, 0.85).normalized();
  const double sky_rgb[3] = {0.55, 0.65, 0.85};
  const double sun_rgb[3] = {0.8, 0.65, 0.45};
  const std::vector<double> sky =
      sh::project(order, [](const Eigen::Vector3d& s) { return 0.7 + 0.3 * s.z(); });
  const std::vector<double> sun = sh::project(order, [&](const Eigen::Vector3d& s) {
    const double h = 0.5 * (1.0 + s.dot(sun_dir));
    return (h * h) * (h * h);
  });
  const std::size_t n = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  Lighting out;
  out.order = order;
  out.rgb.resize(3 * n);
  for (std::size_t c = 0; c < 3; ++c)
    for (std::size_t j = 0; j < n; ++j)
      out.rgb[c * n + j] = static_cast<float>(sky_rgb[c] * sky[j] + sun_rgb[c] * sun[j]);
  return out;
}

}  // namespace prt::render
