#include "host/cl/transfer_detail.h"

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "kernels/prt_shared.h"

namespace prt::transfer_detail {
namespace {

void check_rotation(const float* r, std::size_t vertex) {
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) m(i, j) = r[3 * i + j];
  const std::string where = "rotate_sh: rotation of vertex " + std::to_string(vertex);
  if (!m.allFinite()) throw std::invalid_argument(where + " is not finite");
  const double orth = (m.transpose() * m - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = m.determinant();
  if (!(orth <= kRotationInputTolerance) || !(std::abs(det - 1.0) <= kRotationInputTolerance))
    throw std::invalid_argument(where + " is not a rotation (max |R^T R - I| = " +
                                std::to_string(orth) + ", det = " + std::to_string(det) + ")");
}

bool all_finite(const float* a, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return false;
  return true;
}

}  // namespace

std::size_t round_up(std::size_t n, std::size_t m) { return (n + m - 1) / m * m; }
int ceil_div(int a, int b) { return (a + b - 1) / b; }

void check_tables(const ProjectionTables& t) {
  if (t.samples < 0 || t.cols < 1 || t.rows < 0)
    throw std::invalid_argument("ProjectionTables: need samples >= 0, cols >= 1, rows >= 0 (got " +
                                std::to_string(t.samples) + ", " + std::to_string(t.cols) + ", " +
                                std::to_string(t.rows) + ")");
  const std::size_t s = static_cast<std::size_t>(t.samples);
  if (t.y.size() != s * static_cast<std::size_t>(t.cols))
    throw std::invalid_argument("ProjectionTables: y has " + std::to_string(t.y.size()) +
                                " floats, expected samples x cols = " +
                                std::to_string(s * static_cast<std::size_t>(t.cols)));
  if (t.z.size() != s * static_cast<std::size_t>(t.rows))
    throw std::invalid_argument("ProjectionTables: z has " + std::to_string(t.z.size()) +
                                " floats, expected samples x rows = " +
                                std::to_string(s * static_cast<std::size_t>(t.rows)));
  auto finite = [](const std::vector<float>& a) {
    return std::all_of(a.begin(), a.end(), [](float x) { return std::isfinite(x); });
  };
  if (!finite(t.y) || !finite(t.z))
    throw std::invalid_argument("ProjectionTables: tables must be finite");
}

std::vector<float> padded(const std::vector<float>& a, int samples, int width, int padded_width) {
  std::vector<float> out(static_cast<std::size_t>(samples) * padded_width, 0.0f);
  for (int k = 0; k < samples; ++k)
    std::copy_n(a.begin() + static_cast<std::ptrdiff_t>(k) * width, width,
                out.begin() + static_cast<std::ptrdiff_t>(k) * padded_width);
  return out;
}

void check_rotate_args(int order, int count) {
  if (order < 1 || order > PRT_MAX_SH_ORDER)
    throw std::invalid_argument("rotate_sh: order " + std::to_string(order) + " outside 1.." +
                                std::to_string(PRT_MAX_SH_ORDER));
  if (count < 0) throw std::invalid_argument("rotate_sh: negative count " + std::to_string(count));
}

// A proper rotation within kRotationInputTolerance, checked in double.

void check_rotations(const float* rotations, std::size_t vertices) {
  for (std::size_t v = 0; v < vertices; ++v) check_rotation(rotations + 9 * v, v);
}

// ---- gather_hits checks ----
void check_gather_args(int samples, int width) {
  if (samples < 0)
    throw std::invalid_argument("gather_hits: negative sample count " + std::to_string(samples));
  if (width < 1)
    throw std::invalid_argument("gather_hits: width " + std::to_string(width) + " must be >= 1");
}

void check_hits(const RayHit* hits, std::size_t vertices, int samples, std::size_t triangle_count) {
  const std::size_t s = static_cast<std::size_t>(samples);
  for (std::size_t i = 0; i < vertices * s; ++i) {
    const std::uint32_t p = hits[i].prim;
    if (p != RayHit::kNoHit && p >= triangle_count)
      throw std::invalid_argument("gather_hits: vertex " + std::to_string(i / s) + ", sample " +
                                  std::to_string(i % s) + " hit triangle " + std::to_string(p) +
                                  " of " + std::to_string(triangle_count));
  }
}

void check_triangles(const std::uint32_t* triangles, std::size_t triangle_count,
                     std::size_t vertex_count) {
  for (std::size_t i = 0; i < 3 * triangle_count; ++i) {
    if (triangles[i] >= vertex_count)
      throw std::invalid_argument("gather_hits: triangle " + std::to_string(i / 3) +
                                  " names vertex " + std::to_string(triangles[i]) + " of " +
                                  std::to_string(vertex_count));
  }
}

// Everything about a GlossySource that does not depend on the batch.
void check_glossy_source(const GlossySource& s, const ProjectionTables& t) {
  const std::string where = "glossy_gather: ";
  if (t.rows < 1)
    throw std::invalid_argument(where + "needs a z table (tables.rows >= 1), got rows " +
                                std::to_string(t.rows));
  if (s.channels < 1 || s.source_rows < 1)
    throw std::invalid_argument(where + "channels and source_rows must be >= 1 (got " +
                                std::to_string(s.channels) + ", " + std::to_string(s.source_rows) +
                                ")");
  if (s.view_order < 1 || s.view_order > kMaxGlossyViewOrder)
    throw std::invalid_argument(where + "view order " + std::to_string(s.view_order) +
                                " outside 1.." + std::to_string(kMaxGlossyViewOrder));
  const std::size_t ny = static_cast<std::size_t>(s.view_order) * s.view_order;
  if (!s.view_operator && ny != static_cast<std::size_t>(s.source_rows))
    throw std::invalid_argument(where + "without a view operator the view order's " +
                                std::to_string(ny) + " coefficients must equal source_rows " +
                                std::to_string(s.source_rows));
  if (s.vertex_count > 0 && (!s.frames || !s.source))
    throw std::invalid_argument(where + "frames and source must be set");
  if (t.samples > 0 && !s.directions) throw std::invalid_argument(where + "directions must be set");
  if (s.triangle_count > 0 && !s.triangles)
    throw std::invalid_argument(where + "triangles must be set");
  if (s.vertex_count >= (std::size_t{1} << 31))
    throw std::invalid_argument(where + "at most 2^31 - 1 vertices");
  if (s.vertex_count > 0 && !all_finite(s.frames, 9 * s.vertex_count))
    throw std::invalid_argument(where + "frames must be finite");
  if (t.samples > 0 && !all_finite(s.directions, 3 * static_cast<std::size_t>(t.samples)))
    throw std::invalid_argument(where + "directions must be finite");
  if (s.view_operator && !all_finite(s.view_operator, ny * static_cast<std::size_t>(s.source_rows)))
    throw std::invalid_argument(where + "the view operator must be finite");
  for (std::size_t i = 0; i < 3 * s.triangle_count; ++i) {
    if (s.triangles[i] >= s.vertex_count)
      throw std::invalid_argument(where + "triangle " + std::to_string(i / 3) + " names vertex " +
                                  std::to_string(s.triangles[i]) + " of " +
                                  std::to_string(s.vertex_count));
  }
}

void check_glossy_batch(const GlossySource& s, std::size_t first, std::size_t vertices) {
  if (first > s.vertex_count || vertices > s.vertex_count - first)
    throw std::invalid_argument("glossy_gather: vertices " + std::to_string(first) + " + " +
                                std::to_string(vertices) + " past the source's " +
                                std::to_string(s.vertex_count));
}

}  // namespace prt::transfer_detail
