// The CPU side of rendering a .cpca file: cluster constants, reference per-vertex radiance,
// lighting rotation and the built-in environment. Formulas: render/cpu/shading.h.
#include "render/cpu/shading.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/core/hemisphere_gram.h"
#include "host/core/parallel.h"
#include "host/core/sh.h"
#include "host/core/sh_projection.h"
#include "host/core/sh_rotation.h"
#include "render/cpu/lobe.h"

namespace prt::render {
namespace {

// Sizes of one file's transfer as the renderer sees it.
struct Shape {
  std::size_t channels = 1;  // transfer channels (1 or 3)
  std::size_t rows = 1;      // N_r (1 for diffuse)
  std::size_t cols = 0;      // N_l
  std::size_t dims = 0;      // channels x rows x cols
  bool exit = false;         // rows weighted by y(v_local) at the exit order
  bool incident = false;     // rows weighted by the lobe weights u(v_local) (render/cpu/lobe.h)
};

Shape shape_of(const CpcaFile& file) {
  const CpcaHeader& h = file.header;
  Shape s;
  s.channels = h.channels;
  s.rows = h.rows();
  s.cols = h.cols();
  s.dims = s.channels * s.rows * s.cols;
  s.exit = h.kind == TransferKind::Exit;
  s.incident = h.kind == TransferKind::Incident;
  return s;
}

// The lobe an incident file needs (InternalError when absent or of another order); nullptr for
// the other kinds, which ignore it.
const IncidentLobe* lobe_for(const CpcaFile& file, const Shape& s, const IncidentLobe* lobe) {
  if (!s.incident) return nullptr;
  if (lobe == nullptr)
    throw InternalError("a transferred-incident file is rendered with a lobe (render/cpu/lobe.h)");
  if (lobe->order < 0 || static_cast<std::uint32_t>(lobe->order) != file.header.light_order)
    throw InternalError("a lobe of order " + std::to_string(lobe->order) +
                        " for an incident file of light order " +
                        std::to_string(file.header.light_order));
  return lobe;
}

void check_lighting(const CpcaFile& file, const lighting::Lighting& lighting) {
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

// v_local = horizon_view(F^T normalize(eye - x)) for vertex p, F = (tangent, bitangent, normal). When the eye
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
  return horizon_view(local / ll);
}

// The weights of the rows at vertex p: exit y(v_local) at the exit order, incident the lobe
// weights u(v_local); rows values in y.
void row_weights(const CpcaFile& file, const Shape& s, const IncidentLobe* lobe, std::size_t p,
                 const Eigen::Vector3d& eye, double* y) {
  const Eigen::Vector3d v = local_view(file.mesh, p, eye);
  if (s.incident)
    lobe_weights(*lobe, v, y);
  else
    sh::evaluate(static_cast<int>(file.header.exit_order), v, y);
}

// Vertex p's own albedo alpha_p for light channel c: the file's per-vertex albedo, 1 without.
double vertex_albedo(const CpcaFile& file, std::size_t p, std::size_t c) {
  return file.mesh.has_albedo() ? double{file.mesh.albedo[p][static_cast<Eigen::Index>(c)]} : 1.0;
}

// rgb[p] from e_p[c][r] (3 x rows, double): diffuse takes row 0, exit dots with y(v_local),
// incident with the lobe weights and multiplies by the lobe's albedo; each times alpha_p.
void finish_vertex(const CpcaFile& file, const Shape& s, const IncidentLobe* lobe, std::size_t p,
                   const Eigen::Vector3d& eye, const std::vector<double>& e, std::vector<double>& y,
                   std::vector<float>* rgb) {
  if (!s.exit && !s.incident) {
    for (std::size_t c = 0; c < 3; ++c)
      (*rgb)[3 * p + c] = static_cast<float>(vertex_albedo(file, p, c) * e[c * s.rows]);
    return;
  }
  row_weights(file, s, lobe, p, eye, y.data());
  for (std::size_t c = 0; c < 3; ++c) {
    double sum = 0;
    for (std::size_t r = 0; r < s.rows; ++r) sum += y[r] * e[c * s.rows + r];
    (*rgb)[3 * p + c] = static_cast<float>(vertex_albedo(file, p, c) *
                                           (s.incident ? lobe->albedo[c] * sum : sum));
  }
}

}  // namespace

Eigen::Vector3d horizon_view(const Eigen::Vector3d& v) {
  if (v.z() >= 0.0) return v;
  const double r = std::hypot(v.x(), v.y());
  return r > 0.0 ? Eigen::Vector3d(v.x() / r, v.y() / r, 0.0) : Eigen::Vector3d::UnitX();
}

ClusterConstants compute_constants(const CpcaFile& file, const lighting::Lighting& lighting) {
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

  // The light converted to double once. Per row r of a term, the three dot products (one per
  // light channel, with transfer channel tc(c)) run together, each split into two partial sums
  // over even and odd j: six independent double accumulators hide the add latency that a
  // single running sum per dot product is bound by (the compiler may not reorder a floating-
  // point sum); the timings against the plain loop and Eigen's GEMM are in docs/render.md.
  // Terms past n'_k are skipped and stay zero.
  const std::size_t rows = s.rows, cols = s.cols;
  std::vector<double> light(3 * cols);
  for (std::size_t q = 0; q < 3 * cols; ++q) light[q] = lighting.rgb[q];
  for (std::size_t k = 0; k < k_count; ++k) {
    const std::size_t used = std::min(static_cast<std::size_t>(m.pca_count[k]), stride);
    for (std::size_t i = 0; i <= used; ++i) {
      const float* b = i == 0 ? &m.means[k * s.dims] : &m.basis[(k * stride + i - 1) * s.dims];
      float* e = &out.values[(k * terms + i) * 3 * rows];
      const double *l0 = light.data(), *l1 = l0 + cols, *l2 = l1 + cols;
      for (std::size_t r = 0; r < rows; ++r) {
        const float* b0 = b + (transfer_channel(s, 0) * rows + r) * cols;
        const float* b1 = b + (transfer_channel(s, 1) * rows + r) * cols;
        const float* b2 = b + (transfer_channel(s, 2) * rows + r) * cols;
        double s0 = 0, s0b = 0, s1 = 0, s1b = 0, s2 = 0, s2b = 0;
        std::size_t j = 0;
        if (s.channels == 1) {  // one row for all three: convert each entry once
          for (; j + 1 < cols; j += 2) {
            const double x = b0[j], y = b0[j + 1];
            s0 += x * l0[j];
            s0b += y * l0[j + 1];
            s1 += x * l1[j];
            s1b += y * l1[j + 1];
            s2 += x * l2[j];
            s2b += y * l2[j + 1];
          }
        } else {
          for (; j + 1 < cols; j += 2) {
            s0 += double{b0[j]} * l0[j];
            s0b += double{b0[j + 1]} * l0[j + 1];
            s1 += double{b1[j]} * l1[j];
            s1b += double{b1[j + 1]} * l1[j + 1];
            s2 += double{b2[j]} * l2[j];
            s2b += double{b2[j + 1]} * l2[j + 1];
          }
        }
        if (j < cols) {
          s0 += double{b0[j]} * l0[j];
          s1 += double{b1[j]} * l1[j];
          s2 += double{b2[j]} * l2[j];
        }
        e[r] = static_cast<float>(s0 + s0b);
        e[rows + r] = static_cast<float>(s1 + s1b);
        e[2 * rows + r] = static_cast<float>(s2 + s2b);
      }
    }
  }
  return out;
}

void vertex_radiance(const CpcaFile& file, const ClusterConstants& constants,
                     const Eigen::Vector3d& eye, std::vector<float>* rgb,
                     const IncidentLobe* incident_lobe) {
  PRT_CHECK(rgb != nullptr);
  const Shape s = shape_of(file);
  const IncidentLobe* lobe = lobe_for(file, s, incident_lobe);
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
  PRT_CHECK((!s.exit && !s.incident) || file.mesh.has_frames());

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
    finish_vertex(file, s, lobe, p, eye, e, y, rgb);
  }
}

void vertex_radiance_uncompressed(const CpcaFile& file, const lighting::Lighting& lighting,
                                  const Eigen::Vector3d& eye, std::vector<float>* rgb,
                                  const IncidentLobe* incident_lobe) {
  PRT_CHECK(rgb != nullptr);
  const Shape s = shape_of(file);
  const IncidentLobe* lobe = lobe_for(file, s, incident_lobe);
  if (!file.header.has_reference)
    throw InputError("cpca",
                     "the file holds no uncompressed transfer (compress with "
                     "--keep-uncompressed to view it)");
  check_lighting(file, lighting);
  const std::size_t v_count = file.header.vertices;
  PRT_CHECK(file.reference.size() == v_count * s.dims && file.mesh.positions.size() == v_count);
  PRT_CHECK((!s.exit && !s.incident) || file.mesh.has_frames());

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
    finish_vertex(file, s, lobe, p, eye, e, y, rgb);
  }
}

// ---- Unshadowed transfer -----------------------------------------------------------------------

namespace {

// The albedo of the header's bake_options_json ("albedo": [r, g, b]; absent or an empty field:
// 1, 1, 1). InputError("cpca", ...) naming the field for text that is not a JSON object or an
// albedo that is not three numbers; the range is checked by parse_material.
void header_albedo(const CpcaHeader& h, double albedo[3]) {
  albedo[0] = albedo[1] = albedo[2] = 1.0;
  if (h.bake_options_json.empty()) return;
  const nlohmann::json j = nlohmann::json::parse(h.bake_options_json, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    throw InputError("cpca", "header field bake_options_json is not a JSON object");
  const auto it = j.find("albedo");
  if (it == j.end()) return;
  if (!it->is_array() || it->size() != 3 ||
      !std::all_of(it->begin(), it->end(), [](const nlohmann::json& x) { return x.is_number(); }))
    throw InputError(
        "cpca", "header field bake_options_json: \"albedo\" is " + it->dump() + ", not [r, g, b]");
  for (std::size_t c = 0; c < 3; ++c) albedo[c] = (*it)[c].get<double>();
}

// Sizes shared by unshadowed_transfer and vertex_radiance_unshadowed.
std::size_t coeffs(std::uint32_t order) { return std::size_t{order} * order; }

}  // namespace

UnshadowedTransfer unshadowed_transfer(const CpcaFile& file) {
  const CpcaHeader& h = file.header;
  const Shape s = shape_of(file);
  UnshadowedTransfer t;
  t.kind = h.kind;
  if (s.incident) {
    // b = A l_local, A the plain hemisphere Gram matrix (the bake's direct term with V = 1);
    // the albedo is the lobe's.
    t.light_order = static_cast<int>(h.light_order);
    t.exit_order = 0;
    const Eigen::MatrixXd a = sh::hemisphere_gram(t.light_order);
    t.local.resize(s.rows * s.cols);
    for (std::size_t r = 0; r < s.rows; ++r)
      for (std::size_t j = 0; j < s.cols; ++j)
        t.local[r * s.cols + j] = a(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(j));
    return t;
  }
  header_albedo(h, t.albedo);
  Material material;
  Projection projection = Projection::LeastSquares;
  const Eigen::Vector3f albedo(static_cast<float>(t.albedo[0]), static_cast<float>(t.albedo[1]),
                               static_cast<float>(t.albedo[2]));
  try {
    material = parse_material(h.material, albedo);
  } catch (const InputError& e) {
    const std::string field = e.subject() == "albedo" ? "bake_options_json albedo" : "material";
    throw InputError("cpca", "header field " + field + " ('" + h.material + "'): " + e.problem());
  }
  try {
    projection = parse_projection(h.projection);
  } catch (const InputError& e) {
    throw InputError("cpca", "header field projection: " + e.problem());
  }
  // parse_material checks the range only as floats: a double just above 1 rounds to 1.
  for (const double a : t.albedo)
    if (!(a >= 0.0 && a <= 1.0))
      throw InputError("cpca", "header field bake_options_json albedo: " + std::to_string(a) +
                                   " is outside [0, 1]");
  t.light_order = static_cast<int>(h.light_order);
  const std::size_t n = coeffs(h.light_order);
  if (!s.exit) {
    // t_local,j = (1/pi) int_H y_j(s) s_z ds: the clamped cosine's zonal coefficients on m = 0.
    t.exit_order = 0;
    t.local.assign(n, 0.0);
    const std::vector<double> z = sh::clamped_cosine_zonal(t.light_order);
    for (int l = 0; l < t.light_order; ++l)
      t.local[static_cast<std::size_t>(sh::index(l, 0))] =
          z[static_cast<std::size_t>(l)] / std::numbers::pi;
    return t;
  }
  t.exit_order = static_cast<int>(h.exit_order);
  Eigen::MatrixXd m;
  try {
    m = local_operator(material, t.exit_order, t.light_order, projection) *
        sh::hemisphere_gram(t.light_order);
  } catch (const std::invalid_argument& e) {
    throw InputError("cpca", std::string("no unshadowed transfer for this file: ") + e.what());
  }
  PRT_CHECK(static_cast<std::size_t>(m.rows()) == s.rows &&
            static_cast<std::size_t>(m.cols()) == s.cols);
  t.local.resize(s.rows * s.cols);
  for (std::size_t r = 0; r < s.rows; ++r)
    for (std::size_t j = 0; j < s.cols; ++j)
      t.local[r * s.cols + j] = m(static_cast<Eigen::Index>(r), static_cast<Eigen::Index>(j));
  return t;
}

void vertex_radiance_unshadowed(const CpcaFile& file, const UnshadowedTransfer& transfer,
                                const lighting::Lighting& lighting, const Eigen::Vector3d& eye,
                                std::vector<float>* rgb, const IncidentLobe* incident_lobe) {
  PRT_CHECK(rgb != nullptr);
  const Shape s = shape_of(file);
  const IncidentLobe* lobe = lobe_for(file, s, incident_lobe);
  check_lighting(file, lighting);
  const CpcaHeader& h = file.header;
  const std::size_t v_count = h.vertices, n = s.cols;
  PRT_CHECK(transfer.kind == h.kind && transfer.light_order == static_cast<int>(h.light_order) &&
            transfer.exit_order == (s.exit ? static_cast<int>(h.exit_order) : 0) &&
            transfer.local.size() == s.rows * s.cols);
  PRT_CHECK(file.mesh.positions.size() == v_count && file.mesh.normals.size() == v_count);
  PRT_CHECK((!s.exit && !s.incident) || file.mesh.has_frames());
  const int light_order = transfer.light_order;

  // Diffuse: t_local is zonal (m = 0 only, as unshadowed_transfer builds it), so its rotation
  // into the world frame is closed form (addition theorem): Rot(F) t_local has coefficients
  // sqrt(4 pi / (2l + 1)) t_l0 y_lm(n), and t_local . Rot(F^T) l = (Rot(F) t_local) . l.
  std::vector<double> zonal(n, 0.0);
  const bool rows_weighted = s.exit || s.incident;
  if (!rows_weighted)
    for (std::size_t j = 0; j < n; ++j) {
      const int l = sh::band_of(static_cast<int>(j));
      const double tl0 = transfer.local[static_cast<std::size_t>(sh::index(l, 0))];
      PRT_CHECK(sh::index(l, 0) == static_cast<int>(j) || transfer.local[j] == 0.0);
      zonal[j] = std::sqrt(4.0 * std::numbers::pi / (2.0 * l + 1.0)) * tl0;
    }

  rgb->assign(3 * v_count, 0.0f);
  auto work = [&](std::size_t begin, std::size_t end) {
    std::vector<double> y(s.rows), u(n), w(n);
    for (std::size_t p = begin; p < end; ++p) {
      if (!rows_weighted) {
        const Eigen::Vector3d normal = file.mesh.normals[p].cast<double>().normalized();
        sh::evaluate(light_order, normal, w.data());
        for (std::size_t j = 0; j < n; ++j) w[j] *= zonal[j];
      } else {
        // u = M_local^T y(v_local), then y(v) . (M Rot(F^T) l) = u . Rot(F)^T l = (Rot(F) u) . l
        // (Rot orthogonal, Rot(F^T) = Rot(F)^-1): one rotation per vertex instead of three.
        // Incident files weight the rows by the lobe weights instead of y.
        row_weights(file, s, lobe, p, eye, y.data());
        std::fill(u.begin(), u.end(), 0.0);
        for (std::size_t r = 0; r < s.rows; ++r)
          for (std::size_t j = 0; j < n; ++j) u[j] += y[r] * transfer.local[r * n + j];
        // The float frame made exactly orthonormal (Gram-Schmidt in double; right-handed per
        // host/mesh/mesh.h), so that sh::Rotation's orthonormality precondition holds.
        const Eigen::Vector3d nz = file.mesh.normals[p].cast<double>().normalized();
        Eigen::Vector3d tx = file.mesh.tangents[p].cast<double>();
        tx = (tx - tx.dot(nz) * nz).normalized();
        Eigen::Matrix3d frame;
        frame << tx, nz.cross(tx), nz;
        sh::Rotation(light_order, frame).apply(u.data(), w.data());
      }
      for (std::size_t c = 0; c < 3; ++c) {
        const float* lc = &lighting.rgb[c * n];
        double sum = 0;
        for (std::size_t j = 0; j < n; ++j) sum += w[j] * double{lc[j]};
        const double albedo = s.incident ? lobe->albedo[c] : transfer.albedo[c];
        (*rgb)[3 * p + c] = static_cast<float>(vertex_albedo(file, p, c) * albedo * sum);
      }
    }
  };

  // Parallel over vertices; at least kMinVerticesPerThread each so that small meshes do not pay
  // for thread starts (a few microseconds per vertex for exit files: rotation build and apply).
  constexpr std::size_t kMinVerticesPerThread = 512;
  const std::size_t chunks =
      std::clamp<std::size_t>(v_count / kMinVerticesPerThread, 1, resolve_threads(0));
  parallel_for(chunks, [&](std::size_t c, unsigned) {
    work(v_count * c / chunks, v_count * (c + 1) / chunks);
  });
}

Material incident_material(const CpcaFile& file, const std::string& spec) {
  const CpcaHeader& h = file.header;
  if (h.kind != TransferKind::Incident)
    throw InputError::value(
        "material", std::string("applies only to transferred-incident files: this file holds ") +
                        to_string(h.kind) + " transfer, whose material (" + h.material +
                        ") is baked in");
  double a[3];
  header_albedo(h, a);
  const Eigen::Vector3f albedo(static_cast<float>(a[0]), static_cast<float>(a[1]),
                               static_cast<float>(a[2]));
  Material m;
  if (spec.empty()) {
    try {
      m = parse_material(h.material, albedo);
    } catch (const InputError& e) {
      throw InputError("cpca", "header field material ('" + h.material + "'): " + e.problem() +
                                   " (choose one with --material)");
    }
    if (m.kind == Material::Kind::Ward)
      throw InputError::value("material", "the file's material " + h.material +
                                              " is not a zonal lobe: give material lambert or "
                                              "phong:EXPONENT");
    return m;
  }
  m = parse_material(spec, albedo);
  (void)incident_lobe(m, 1);  // Ward: InputError naming --material
  return m;
}

}  // namespace prt::render
