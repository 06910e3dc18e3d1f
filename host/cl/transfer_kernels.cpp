#include "host/cl/transfer_kernels.h"

#include <Eigen/Core>
#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/error.h"
#include "host/core/sh.h"
#include "host/core/sh_rotation.h"
#include "kernels/prt_shared.h"

// The twins must round like the kernels, which disable contraction (FP_CONTRACT OFF in
// transfer.cl): no fused multiply-add here either, whatever -march a build uses (see
// host/cl/sh_kernel.cpp).
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

namespace prt {
namespace {

// ---- The device's view of the host structs ----
static_assert(sizeof(PrtRayHit) == sizeof(RayHit), "PrtRayHit must mirror prt::RayHit");
static_assert(offsetof(PrtRayHit, prim) == offsetof(RayHit, prim), "RayHit::prim offset");
static_assert(offsetof(PrtRayHit, u) == offsetof(RayHit, u), "RayHit::u offset");
static_assert(offsetof(PrtRayHit, v) == offsetof(RayHit, v), "RayHit::v offset");
static_assert(sizeof(RayHit::prim) == 4 && sizeof(RayHit::u) == 4 && sizeof(RayHit::v) == 4,
              "RayHit fields must be 32-bit");
static_assert(PRT_NO_HIT == RayHit::kNoHit, "PRT_NO_HIT must be RayHit::kNoHit");
static_assert(PRT_MAX_SH_ORDER <= sh::kMaxOrder, "rotation tables come from prt::sh::Rotation");

// The explicit-vector kernels' tuning: 16 lanes, an accumulator budget of 20 lane vectors per
// work item (10 for doubles), invisible samples skipped for matrices only, gather chunks of 16
// lanes x 4 blocks. Chosen by measurement (docs/bake.md, "Kernel and ray timings"); every
// choice gives the same results.
constexpr int kAccumulatorBudget = 20;
constexpr int kDoubleAccumulatorBudget = kAccumulatorBudget / 2;
constexpr int kGatherLanes = 16;
constexpr int kGatherMaxBlocks = 4;

// Upper bound on one launch's largest buffer: keeps per-launch memory bounded and launches short
// (as host/cl/sh_kernel.cpp).
constexpr std::size_t kMaxLaunchBytes = std::size_t{256} << 20;

std::size_t round_up(std::size_t n, std::size_t m) { return (n + m - 1) / m * m; }
int ceil_div(int a, int b) { return (a + b - 1) / b; }

// The blocked sums' block size and accumulator precision for a kernel build (kernels/transfer.cl,
// "Blocked sums").
std::string sum_options(Accumulation acc) {
  return " -DPRT_TK_SUM_BLOCK=" + std::to_string(kSumBlock) +
         " -DPRT_TK_DOUBLE=" + (acc == Accumulation::Double ? "1" : "0");
}

// How project_visibility splits one vertex's output over work items (kernels/transfer.cl).
struct ProjectLayout {
  Accumulation acc = Accumulation::Float;
  bool has_z = false;
  bool skip = false;  // branch over invisible samples
  int lanes = 16;
  int rows = 1;  // N_r, or 1 for vectors
  int rb = 1;    // rows per work item
  int nrb = 1;   // row blocks
  int cc = 1;    // lane blocks per work item
  int ncc = 1;   // column chunks
  int rows_pad() const { return rb * nrb; }
  int cols_pad() const { return ncc * cc * lanes; }
  int items_per_vertex() const { return nrb * ncc; }
  std::string options() const {
    return "-DPRT_TK_PROJECT -DPRT_TK_LANES=" + std::to_string(lanes) +
           " -DPRT_TK_HAS_Z=" + std::to_string(has_z ? 1 : 0) +
           " -DPRT_TK_SKIP=" + std::to_string(skip ? 1 : 0) + " -DPRT_TK_RB=" + std::to_string(rb) +
           " -DPRT_TK_NRB=" + std::to_string(nrb) + " -DPRT_TK_CC=" + std::to_string(cc) +
           " -DPRT_TK_NCC=" + std::to_string(ncc) + sum_options(acc);
  }
};

ProjectLayout make_layout(int rows, int cols, Accumulation acc) {
  ProjectLayout p;
  p.acc = acc;
  const int budget = acc == Accumulation::Double ? kDoubleAccumulatorBudget : kAccumulatorBudget;
  p.has_z = rows > 0;
  p.skip = p.has_z;
  p.lanes = cols <= 4 ? 4 : cols <= 8 ? 8 : 16;
  p.rows = std::max(rows, 1);
  const int blocks = ceil_div(cols, p.lanes);
  p.ncc = ceil_div(blocks, budget);
  p.cc = ceil_div(blocks, p.ncc);  // balanced chunks
  const int rb_max = std::max(1, budget / p.cc);
  p.nrb = ceil_div(p.rows, std::min(rb_max, p.rows));
  p.rb = ceil_div(p.rows, p.nrb);  // balanced row blocks
  return p;
}

// gather_hits: lane blocks per work item for a row width, and the padded row stride.
int gather_blocks(int width) { return std::min(kGatherMaxBlocks, ceil_div(width, kGatherLanes)); }
int gather_stride(int width) {
  return static_cast<int>(round_up(static_cast<std::size_t>(width),
                                   static_cast<std::size_t>(gather_blocks(width) * kGatherLanes)));
}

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

// Rows of `width` floats copied into rows of `padded_width` (>= width), the rest zero: the device
// tables (y to cols_pad columns, z to rows_pad entries per sample). Zero padding makes the padded
// outputs zero; they are never read back.
std::vector<float> padded(const std::vector<float>& a, int samples, int width, int padded_width) {
  std::vector<float> out(static_cast<std::size_t>(samples) * padded_width, 0.0f);
  for (int k = 0; k < samples; ++k)
    std::copy_n(a.begin() + static_cast<std::ptrdiff_t>(k) * width, width,
                out.begin() + static_cast<std::ptrdiff_t>(k) * padded_width);
  return out;
}

// ---- rotate_sh: the fixed band matrices and the per-vector algorithm ----

// X+ = D(Rx(+90 degrees)) and X- = D(Rx(-90 degrees)) for bands 0..PRT_MAX_SH_ORDER-1,
// row-compressed (kernels/prt_shared.h, PRT_ROT_*), values in double and rounded to float. An
// order n uses the rows below n^2. Built once per process (thread-safe static).
struct XTables {
  std::vector<cl_int> index;
  std::vector<double> value_d;
  std::vector<float> value;
};

// Entries of X+- below this are rounding residue of entries that vanish by symmetry, and are
// dropped: prt::sh::Rotation leaves at most 5.6e-16 there, while the smallest true entry over
// 32 bands is 2^-30 = 9.3e-10 (both measured; the gap is 6 orders wide). Dropping a residue
// changes a result by < 1e-15 |c|, far below float rounding.
constexpr double kZeroResidue = 1e-13;

const XTables& x_tables() {
  static const XTables tables = [] {
    Eigen::Matrix3d rx;  // Rx(+90): y -> z, z -> -y
    rx << 1, 0, 0, 0, 0, -1, 0, 1, 0;
    const sh::Rotation rotations[2] = {sh::Rotation(PRT_MAX_SH_ORDER, rx),
                                       sh::Rotation(PRT_MAX_SH_ORDER, rx.transpose())};
    const int firsts[2] = {PRT_ROT_PLUS_FIRST, PRT_ROT_MINUS_FIRST};
    XTables t;
    t.index.assign(PRT_ROT_COLUMNS, 0);
    std::vector<cl_int> columns;
    for (int x = 0; x < 2; ++x) {
      for (int l = 0; l < PRT_MAX_SH_ORDER; ++l) {
        const Eigen::MatrixXd& band = rotations[x].band(l);
        for (int i = 0; i < 2 * l + 1; ++i) {
          t.index[static_cast<std::size_t>(firsts[x] + l * l + i)] =
              static_cast<cl_int>(columns.size());
          for (int j = 0; j < 2 * l + 1; ++j) {
            if (std::abs(band(i, j)) < kZeroResidue) continue;
            columns.push_back(j);
            t.value_d.push_back(band(i, j));
          }
        }
      }
      t.index[static_cast<std::size_t>(firsts[x] + PRT_ROT_ROWS)] =
          static_cast<cl_int>(columns.size());
    }
    t.index.insert(t.index.end(), columns.begin(), columns.end());
    t.value.assign(t.value_d.begin(), t.value_d.end());
    return t;
  }();
  return tables;
}

// The float algorithm of kernels/transfer.cl rotate_sh, operation for operation, as templates:
// T = float is the twin, T = double the exposed rotate_sh_euler_double (the same steps without
// float rounding, for the tests). See transfer.cl for the method and its references.

// Shepperd's quaternion (w, x, y, z) of a row-major rotation (transfer.cl quaternion_of).
template <class T>
void quaternion_of(const T r[9], T q[4]) {
  const T one = T(1), quarter = T(0.25), two = T(2);
  const T tr = (r[0] + r[4]) + r[8];
  const T d0 = one + tr;
  const T d1 = ((one + r[0]) - r[4]) - r[8];
  const T d2 = ((one + r[4]) - r[0]) - r[8];
  const T d3 = ((one + r[8]) - r[0]) - r[4];
  if (d0 >= d1 && d0 >= d2 && d0 >= d3) {
    const T s = two * std::sqrt(d0);
    q[0] = quarter * s;
    q[1] = (r[7] - r[5]) / s;
    q[2] = (r[2] - r[6]) / s;
    q[3] = (r[3] - r[1]) / s;
  } else if (d1 >= d2 && d1 >= d3) {
    const T s = two * std::sqrt(d1);
    q[0] = (r[7] - r[5]) / s;
    q[1] = quarter * s;
    q[2] = (r[1] + r[3]) / s;
    q[3] = (r[2] + r[6]) / s;
  } else if (d2 >= d3) {
    const T s = two * std::sqrt(d2);
    q[0] = (r[2] - r[6]) / s;
    q[1] = (r[1] + r[3]) / s;
    q[2] = quarter * s;
    q[3] = (r[5] + r[7]) / s;
  } else {
    const T s = two * std::sqrt(d3);
    q[0] = (r[3] - r[1]) / s;
    q[1] = (r[2] + r[6]) / s;
    q[2] = (r[5] + r[7]) / s;
    q[3] = quarter * s;
  }
}

// e^{ia}, e^{ib}, e^{ic} of R = Rz(a) Ry(b) Rz(c) (transfer.cl, rotate_sh's prologue).
template <class T>
struct EulerFactors {
  T a_re, a_im, b_re, b_im, c_re, c_im;
};

template <class T>
EulerFactors<T> euler_factors(const T r[9]) {
  T q[4];
  quaternion_of(r, q);
  const T zero = T(0), one = T(1), two = T(2);
  const T pp = q[0] * q[0] + q[3] * q[3];
  const T qq = q[1] * q[1] + q[2] * q[2];
  const T np = std::sqrt(pp);
  const T nq = std::sqrt(qq);
  const T u_re = np > zero ? q[0] / np : one;
  const T u_im = np > zero ? q[3] / np : zero;
  const T w_re = nq > zero ? q[2] / nq : one;
  const T w_im = nq > zero ? -q[1] / nq : zero;
  EulerFactors<T> e;
  e.a_re = u_re * w_re - u_im * w_im;
  e.a_im = u_re * w_im + u_im * w_re;
  e.c_re = u_re * w_re + u_im * w_im;
  e.c_im = u_im * w_re - u_re * w_im;
  const T norm = pp + qq;
  e.b_re = (pp - qq) / norm;
  e.b_im = (two * (np * nq)) / norm;
  return e;
}

// cos(m t), sin(m t) for m = 0..order-1 and t = a, b, c, as the powers e^{imt} =
// e^{i(m-1)t} e^{it} (transfer.cl multiple_angles).
template <class T>
struct MultipleAngles {
  T cos[3][PRT_MAX_SH_ORDER];  // [0]: a, [1]: b, [2]: c
  T sin[3][PRT_MAX_SH_ORDER];
};

template <class T>
void powers(int order, T e_re, T e_im, T* c, T* s) {
  c[0] = T(1);
  s[0] = T(0);
  for (int m = 1; m < order; ++m) {
    c[m] = c[m - 1] * e_re - s[m - 1] * e_im;
    s[m] = c[m - 1] * e_im + s[m - 1] * e_re;
  }
}

template <class T>
MultipleAngles<T> multiple_angles(int order, const EulerFactors<T>& e) {
  MultipleAngles<T> t;
  powers(order, e.a_re, e.a_im, t.cos[0], t.sin[0]);
  powers(order, e.b_re, e.b_im, t.cos[1], t.sin[1]);
  powers(order, e.c_re, e.c_im, t.cos[2], t.sin[2]);
  return t;
}

// Turns each (m, -m) pair of band l by m t (transfer.cl rotate_z).
template <class T>
void rotate_z(T* b, int l, const T* c, const T* s) {
  for (int m = 1; m <= l; ++m) {
    const T p = b[l + m];
    const T n = b[l - m];
    b[l + m] = p * c[m] - n * s[m];
    b[l - m] = p * s[m] + n * c[m];
  }
}

// out = X in for band l (transfer.cl band_multiply): first = X's row starts, column and value
// its entries.
template <class T>
void band_multiply(const cl_int* first, const cl_int* column, const T* value, int l, const T* in,
                   T* out) {
  for (int i = 0; i < 2 * l + 1; ++i) {
    const int r = l * l + i;
    T sum = T(0);
    for (int t = first[r]; t < first[r + 1]; ++t) sum = sum + value[t] * in[column[t]];
    out[i] = sum;
  }
}

// One vector of order^2 coefficients rotated in place (transfer.cl rotate_sh's band loop).
template <class T>
void rotate_vector(int order, const MultipleAngles<T>& t, const cl_int* x_index, const T* x_value,
                   T* coeffs) {
  const cl_int* plus = x_index + PRT_ROT_PLUS_FIRST;
  const cl_int* minus = x_index + PRT_ROT_MINUS_FIRST;
  const cl_int* column = x_index + PRT_ROT_COLUMNS;
  T band[2 * PRT_MAX_SH_ORDER - 1];
  T tmp[2 * PRT_MAX_SH_ORDER - 1];
  for (int l = 1; l < order; ++l) {
    const int size = 2 * l + 1;
    T* bl = coeffs + l * l;
    std::copy_n(bl, size, band);
    rotate_z(band, l, t.cos[2], t.sin[2]);
    band_multiply(plus, column, x_value, l, band, tmp);
    rotate_z(tmp, l, t.cos[1], t.sin[1]);
    band_multiply(minus, column, x_value, l, tmp, band);
    rotate_z(band, l, t.cos[0], t.sin[0]);
    std::copy_n(band, size, bl);
  }
}

void check_rotate_args(int order, int count) {
  if (order < 1 || order > PRT_MAX_SH_ORDER)
    throw std::invalid_argument("rotate_sh: order " + std::to_string(order) + " outside 1.." +
                                std::to_string(PRT_MAX_SH_ORDER));
  if (count < 0) throw std::invalid_argument("rotate_sh: negative count " + std::to_string(count));
}

// A proper rotation within kRotationInputTolerance, checked in double.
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

// Rows of `row` floats read in place with up to `overrun` floats past a row's end: the first row
// whose reads could pass the end of `count` rows, and the padded copy of the rows from there on
// (the kernels read those from the copy). count = 0 gives an empty copy.
std::size_t tail_first(std::size_t count, std::size_t row, std::size_t overrun) {
  const std::size_t k = 1 + overrun / std::max<std::size_t>(row, 1);
  return count > k ? count - k : 0;
}

std::vector<float> tail_copy(const float* data, std::size_t count, std::size_t row,
                             std::size_t overrun) {
  const std::size_t first = tail_first(count, row, overrun);
  std::vector<float> tail((count - first) * row + overrun, 0.0f);
  if (count > first) std::copy_n(data + first * row, (count - first) * row, tail.begin());
  return tail;
}

// ---- glossy_gather: shape, checks ----

// Output rows per work item of glossy_gather (lane vectors of running sums, one per row, next to
// the gathered row r and the source loads). 25 keeps a whole 25 x 25 matrix's column chunk in
// one work item, so r (3 N_e lane-vector products per hit) is computed once per chunk (the
// timings: docs/bake.md, "Kernel and ray timings").
constexpr int kGlossyRowBudget = 25;

// How glossy_gather splits one vertex's output over work items (kernels/transfer.cl).
struct GlossyLayout {
  Accumulation acc = Accumulation::Float;
  int lanes = 16;
  int rows = 1;  // N_r
  int rb = 1;    // rows per work item
  int nrb = 1;   // row blocks
  int ncc = 1;   // column chunks (one lane block each)
  int cols = 1;  // N_l
  int source_rows = 1;
  int channels = 1;
  int view_order = 1;
  bool view_op = false;
  int rows_pad() const { return rb * nrb; }
  int cols_pad() const { return ncc * lanes; }
  int gp() const { return ceil_div(source_rows, lanes) * lanes; }
  std::size_t vstride() const {
    return static_cast<std::size_t>(channels) * static_cast<std::size_t>(source_rows) *
           static_cast<std::size_t>(cols);
  }
  int items_per_vertex() const { return channels * nrb * ncc; }
  std::string options() const {
    return "-DPRT_TK_GLOSSY -DPRT_TK_LANES=" + std::to_string(lanes) +
           " -DPRT_TK_RB=" + std::to_string(rb) + " -DPRT_TK_NRB=" + std::to_string(nrb) +
           " -DPRT_TK_NCC=" + std::to_string(ncc) + " -DPRT_TK_COLS=" + std::to_string(cols) +
           " -DPRT_TK_SRC_ROWS=" + std::to_string(source_rows) +
           " -DPRT_TK_CHANNELS=" + std::to_string(channels) +
           " -DPRT_TK_VIEW_ORDER=" + std::to_string(view_order) +
           " -DPRT_TK_VIEW_OP=" + std::to_string(view_op ? 1 : 0) + sum_options(acc);
  }
};

GlossyLayout make_glossy_layout(const GlossySource& s, const ProjectionTables& t,
                                Accumulation acc) {
  GlossyLayout g;
  g.acc = acc;
  g.lanes = t.cols <= 4 ? 4 : t.cols <= 8 ? 8 : 16;
  g.rows = t.rows;
  g.ncc = ceil_div(t.cols, g.lanes);
  g.nrb = ceil_div(t.rows, std::min(kGlossyRowBudget, t.rows));
  g.rb = ceil_div(t.rows, g.nrb);
  g.cols = t.cols;
  g.source_rows = s.source_rows;
  g.channels = s.channels;
  g.view_order = s.view_order;
  g.view_op = s.view_operator != nullptr;
  return g;
}

bool all_finite(const float* a, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return false;
  return true;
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

// The scalar image of transfer.cl sh_eval4, one lane: out[a] for a < order^2.
void sh_eval_lane(const float* sh_ab, int order, float x, float y, float z, float* out) {
  const int ny = order * order;
  float re = 1.0f;
  float im = 0.0f;
  for (int m = 0; m < order; ++m) {
    if (m > 0) {
      const float re_next = x * re - y * im;
      im = x * im + y * re;
      re = re_next;
    }
    const float cre = PRT_SQRT2 * re;
    const float cim = PRT_SQRT2 * im;
    const float nmm = sh_ab[PRT_SH_INDEX(m, m)];
    float n_prev2 = 0.0f;
    float n_prev = nmm;
    for (int l = m; l < order; ++l) {
      float n = nmm;
      if (l > m) {
        n = (sh_ab[PRT_SH_INDEX(l, m)] * z) * n_prev - sh_ab[ny + PRT_SH_INDEX(l, m)] * n_prev2;
        n_prev2 = n_prev;
        n_prev = n;
      }
      if (m == 0) {
        out[PRT_SH_INDEX(l, 0)] = n;
      } else {
        out[PRT_SH_INDEX(l, m)] = n * cre;
        out[PRT_SH_INDEX(l, -m)] = n * cim;
      }
    }
  }
}

}  // namespace

// ---- Accumulation ----

const char* to_string(Accumulation a) { return a == Accumulation::Double ? "double" : "float"; }

Accumulation parse_accumulation(const std::string& name) {
  if (name == "float") return Accumulation::Float;
  if (name == "double") return Accumulation::Double;
  throw InputError::value("accumulate",
                          "unknown accumulation '" + name + "' (expected float|double)");
}

bool supports_double(cl::Device& device) {
  if (device.info().fp64) return true;
  const std::string extensions =
      cl::checked("reading CL_DEVICE_EXTENSIONS of '" + device.info().name + "'",
                  [&] { return device.device().getInfo<CL_DEVICE_EXTENSIONS>(); });
  // A space-separated list of names, matched whole.
  std::size_t at = 0;
  while (at < extensions.size()) {
    const std::size_t end = std::min(extensions.find(' ', at), extensions.size());
    if (extensions.compare(at, end - at, "cl_khr_fp64") == 0) return true;
    at = end + 1;
  }
  return false;
}

// ---- CPU twins ----

// Columns the twins process as one block of constant size, so that GCC's default -O2
// vectoriser (cost model "very cheap": no remainder loops) vectorises them: two SSE registers at
// the x86-64 baseline, wider on wider targets.
constexpr int kTwinLanes = 8;

namespace {

// The twins' sums over samples in the accumulator type Acc (float or double; kernels/transfer.cl
// acc_t): each float term converted to Acc (exact) and added; the result rounded to float once.
// With Acc = float every conversion is the identity, the float twin as before.

// gather_hits' final scale: in float, scale * total; in double, the double sum times the scale
// in double, rounded once (as the kernel).
float scaled(float scale, float total) { return scale * total; }
float scaled(float scale, double total) {
  return static_cast<float>(static_cast<double>(scale) * total);
}

template <class Acc>
void project_visibility_impl(const ProjectionTables& tables, const std::uint8_t* visible,
                             std::size_t vertices, float* out) {
  const int samples = tables.samples;
  const int cols = tables.cols;
  const bool has_z = tables.rows > 0;
  const int rows = std::max(tables.rows, 1);
  // y padded to whole blocks of kTwinLanes so the inner loop has a constant trip count (the
  // compiler vectorises it; the sums stay per element, in increasing k, as in the kernel).
  const int cp = static_cast<int>(round_up(static_cast<std::size_t>(cols), kTwinLanes));
  const std::vector<float> y = padded(tables.y, samples, cols, cp);
  const std::size_t per_vertex = static_cast<std::size_t>(rows) * cols;

  std::vector<int> ks;                // visible samples of the vertex, increasing
  std::vector<float> weights;         // their visibility as a float
  std::vector<float> factors;         // (vis * z[k][i]) of row i, per visible sample
  std::vector<std::size_t> segments;  // first visible sample of each block, then n
  ks.reserve(static_cast<std::size_t>(samples));
  for (std::size_t v = 0; v < vertices; ++v) {
    const std::uint8_t* vis = visible + v * static_cast<std::size_t>(samples);
    ks.clear();
    weights.clear();
    // Skipping an invisible sample is bit-identical to the kernel's adding (0 * z) * y: see
    // transfer.cl, project_visibility.
    for (int k = 0; k < samples; ++k) {
      if (vis[k] != 0) {
        ks.push_back(k);
        weights.push_back(static_cast<float>(vis[k]));
      }
    }
    const std::size_t n = ks.size();
    // Blocked sums (kernels/transfer.cl): where each block of kSumBlock samples starts among the
    // visible ones (blocks without a visible sample add +0 in the kernel, which changes nothing).
    segments.clear();
    for (std::size_t t = 0; t < n; ++t)
      if (t == 0 || ks[t] / kSumBlock != ks[t - 1] / kSumBlock) segments.push_back(t);
    segments.push_back(n);
    factors.resize(n);
    float* o = out + v * per_vertex;
    for (int i = 0; i < rows; ++i) {
      for (std::size_t t = 0; t < n; ++t) {
        factors[t] = has_z ? weights[t] * tables.z[static_cast<std::size_t>(ks[t]) * tables.rows +
                                                   static_cast<std::size_t>(i)]
                           : weights[t];
      }
      for (int jb = 0; jb < cp; jb += kTwinLanes) {
        Acc total[kTwinLanes] = {};
        for (std::size_t b = 0; b + 1 < segments.size(); ++b) {
          Acc acc[kTwinLanes] = {};
          for (std::size_t t = segments[b]; t < segments[b + 1]; ++t) {
            const float vz = factors[t];
            const float* __restrict yk = y.data() + static_cast<std::size_t>(ks[t]) * cp + jb;
            for (int q = 0; q < kTwinLanes; ++q) acc[q] = acc[q] + static_cast<Acc>(vz * yk[q]);
          }
          for (int q = 0; q < kTwinLanes; ++q) total[q] = total[q] + acc[q];
        }
        const int width = std::min(kTwinLanes, cols - jb);
        float* dst = o + static_cast<std::size_t>(i) * cols + jb;
        for (int q = 0; q < width; ++q) dst[q] = static_cast<float>(total[q]);
      }
    }
  }
}

}  // namespace

void project_visibility_twin(const ProjectionTables& tables, const std::uint8_t* visible,
                             std::size_t vertices, float* out, Accumulation acc) {
  check_tables(tables);
  if (vertices == 0) return;
  if (acc == Accumulation::Double)
    project_visibility_impl<double>(tables, visible, vertices, out);
  else
    project_visibility_impl<float>(tables, visible, vertices, out);
}

void rotate_sh_twin(int order, const float* rotations, std::size_t vertices, int count,
                    float* data) {
  check_rotate_args(order, count);
  check_rotations(rotations, vertices);
  if (count == 0) return;
  const XTables& x = x_tables();
  const std::size_t n2 = static_cast<std::size_t>(PRT_SH_NUM_COEFFS(order));
  for (std::size_t v = 0; v < vertices; ++v) {
    const MultipleAngles<float> angles = multiple_angles(order, euler_factors(rotations + 9 * v));
    for (int t = 0; t < count; ++t) {
      rotate_vector(
          order, angles, x.index.data(), x.value.data(),
          data + (v * static_cast<std::size_t>(count) + static_cast<std::size_t>(t)) * n2);
    }
  }
}

void rotate_sh_euler_double(int order, const double* rotation, double* data) {
  check_rotate_args(order, 1);
  const XTables& x = x_tables();
  rotate_vector(order, multiple_angles(order, euler_factors(rotation)), x.index.data(),
                x.value_d.data(), data);
}

namespace {

template <class Acc>
void gather_hits_impl(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, const float* prev, int width, float scale,
                      float* out) {
  const std::size_t w = static_cast<std::size_t>(width);
  std::vector<Acc> acc(w), total(w);
  for (std::size_t v = 0; v < vertices; ++v) {
    std::fill(total.begin(), total.end(), Acc(0));
    Acc* __restrict a = acc.data();
    const RayHit* h = hits + v * static_cast<std::size_t>(samples);
    // Blocked sums, as in the kernel (kernels/transfer.cl).
    for (int kb = 0; kb < samples; kb += kSumBlock) {
      const int ke = std::min(samples, kb + kSumBlock);
      std::fill(acc.begin(), acc.end(), Acc(0));
      for (int k = kb; k < ke; ++k) {
        const RayHit hit = h[k];
        if (hit.prim == RayHit::kNoHit) continue;
        const float b0 = (1.0f - hit.u) - hit.v;
        const std::uint32_t* t = triangles + 3 * static_cast<std::size_t>(hit.prim);
        const float* __restrict p0 = prev + t[0] * w;
        const float* __restrict p1 = prev + t[1] * w;
        const float* __restrict p2 = prev + t[2] * w;
        // Blocks of a constant kTwinLanes columns (which the compiler vectorises), then the
        // rest; every column is the same scalar expression.
        std::size_t c = 0;
        for (; c + kTwinLanes <= w; c += kTwinLanes) {
          for (std::size_t q = c; q < c + kTwinLanes; ++q)
            a[q] = a[q] + static_cast<Acc>((b0 * p0[q] + hit.u * p1[q]) + hit.v * p2[q]);
        }
        for (; c < w; ++c)
          a[c] = a[c] + static_cast<Acc>((b0 * p0[c] + hit.u * p1[c]) + hit.v * p2[c]);
      }
      for (std::size_t c = 0; c < w; ++c) total[c] = total[c] + a[c];
    }
    float* o = out + v * w;
    for (std::size_t c = 0; c < w; ++c) o[c] = scaled(scale, total[c]);
  }
}

}  // namespace

void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, const float* prev, int width, float scale,
                      float* out, Accumulation acc) {
  check_gather_args(samples, width);
  if (acc == Accumulation::Double)
    gather_hits_impl<double>(hits, vertices, samples, triangles, prev, width, scale, out);
  else
    gather_hits_impl<float>(hits, vertices, samples, triangles, prev, width, scale, out);
}

void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, std::size_t triangle_count, const float* prev,
                      std::size_t vertex_count, int width, float scale, float* out,
                      Accumulation acc) {
  check_gather_args(samples, width);
  check_triangles(triangles, triangle_count, vertex_count);
  check_hits(hits, vertices, samples, triangle_count);
  gather_hits_twin(hits, vertices, samples, triangles, prev, width, scale, out, acc);
}

std::vector<float> glossy_sh_factors(int order) {
  if (order < 1 || order > PRT_MAX_SH_ORDER)
    throw std::invalid_argument("glossy_sh_factors: order " + std::to_string(order) +
                                " outside 1.." + std::to_string(PRT_MAX_SH_ORDER));
  // The normalised recurrences of kernels/sh_eval.cl, factor by factor in double:
  //   N_0^0 = 1/sqrt(4 pi), N_m^m = sqrt((2m+1)/(2m)) N_{m-1}^{m-1},
  //   N_{m+1}^m = sqrt(2m+3) z N_m^m, N_l^m = a z N_{l-1}^m - b N_{l-2}^m.
  const int ny = order * order;
  std::vector<float> f(2 * static_cast<std::size_t>(ny), 0.0f);
  double nmm = 0.5 / std::sqrt(std::numbers::pi);
  for (int m = 0; m < order; ++m) {
    if (m > 0) nmm *= std::sqrt((2.0 * m + 1.0) / (2.0 * m));
    f[static_cast<std::size_t>(PRT_SH_INDEX(m, m))] = static_cast<float>(nmm);
    for (int l = m + 1; l < order; ++l) {
      const std::size_t i = static_cast<std::size_t>(PRT_SH_INDEX(l, m));
      if (l == m + 1) {
        f[i] = static_cast<float>(std::sqrt(2.0 * m + 3.0));
        continue;
      }
      const double ll = l, mm = m;
      f[i] = static_cast<float>(std::sqrt((4 * ll * ll - 1) / (ll * ll - mm * mm)));
      f[static_cast<std::size_t>(ny) + i] = static_cast<float>(std::sqrt(
          (2 * ll + 1) * ((ll - 1) * (ll - 1) - mm * mm) / ((2 * ll - 3) * (ll * ll - mm * mm))));
    }
  }
  return f;
}

namespace {

template <class Acc>
void glossy_gather_impl(const GlossySource& s, const ProjectionTables& t, const RayHit* hits,
                        std::size_t first, std::size_t vertices, float* out) {
  const std::size_t S = static_cast<std::size_t>(t.samples);
  const std::size_t N = static_cast<std::size_t>(t.cols);
  const std::size_t R = static_cast<std::size_t>(t.rows);
  const std::size_t E = static_cast<std::size_t>(s.source_rows);
  const std::size_t C = static_cast<std::size_t>(s.channels);
  const int order = s.view_order;
  const std::size_t Y = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  const std::vector<float> sh_ab = glossy_sh_factors(order);
  const std::size_t vstride = C * E * N;
  std::vector<float> ys(3 * Y), u(3 * E), g(3 * N), r(N);
  std::vector<Acc> acc(C * R * N), total(C * R * N);
  for (std::size_t v = 0; v < vertices; ++v) {
    std::fill(total.begin(), total.end(), Acc(0));
    const float* f = s.frames + 9 * (first + v);
    const RayHit* h = hits + v * S;
    // Blocked sums, as in the kernel (kernels/transfer.cl).
    for (std::size_t kb = 0; kb < S; kb += static_cast<std::size_t>(kSumBlock)) {
      const std::size_t ke = std::min(S, kb + static_cast<std::size_t>(kSumBlock));
      std::fill(acc.begin(), acc.end(), Acc(0));
      for (std::size_t k = kb; k < ke; ++k) {
        const RayHit hit = h[k];
        if (hit.prim == RayHit::kNoHit) continue;
        const float* sk = s.directions + 3 * k;
        const float e0 = -((f[0] * sk[0] + f[1] * sk[1]) + f[2] * sk[2]);
        const float e1 = -((f[3] * sk[0] + f[4] * sk[1]) + f[5] * sk[2]);
        const float e2 = -((f[6] * sk[0] + f[7] * sk[1]) + f[8] * sk[2]);
        const std::uint32_t* tri = s.triangles + 3 * static_cast<std::size_t>(hit.prim);
        bool counts[3];
        for (int i = 0; i < 3; ++i) {
          const float* fq = s.frames + 9 * static_cast<std::size_t>(tri[i]);
          const float vx = (fq[0] * e0 + fq[3] * e1) + fq[6] * e2;
          const float vy = (fq[1] * e0 + fq[4] * e1) + fq[7] * e2;
          const float vz = (fq[2] * e0 + fq[5] * e1) + fq[8] * e2;
          counts[i] = vz > 0.0f;
          if (counts[i]) sh_eval_lane(sh_ab.data(), order, vx, vy, vz, ys.data() + i * Y);
        }
        if (!(counts[0] || counts[1] || counts[2])) continue;
        const float w[3] = {counts[0] ? (1.0f - hit.u) - hit.v : 0.0f, counts[1] ? hit.u : 0.0f,
                            counts[2] ? hit.v : 0.0f};
        // u_i: y_i itself, or G^T y_i.
        const float* weights[3] = {ys.data(), ys.data() + Y, ys.data() + 2 * Y};
        if (s.view_operator) {
          for (int i = 0; i < 3; ++i) {
            if (!counts[i]) continue;
            float* ui = u.data() + static_cast<std::size_t>(i) * E;
            for (std::size_t j = 0; j < E; ++j) {
              float x = 0.0f;
              for (std::size_t a = 0; a < Y; ++a)
                x = x + weights[i][a] * s.view_operator[a * E + j];
              ui[j] = x;
            }
            weights[i] = ui;
          }
        }
        const float* zk = t.z.data() + k * R;
        for (std::size_t c = 0; c < C; ++c) {
          for (int i = 0; i < 3; ++i) {
            float* __restrict gi = g.data() + static_cast<std::size_t>(i) * N;
            std::fill(gi, gi + N, 0.0f);
            if (!counts[i]) continue;
            const float* __restrict src = s.source + tri[i] * vstride + c * E * N;
            for (std::size_t a = 0; a < E; ++a) {
              const float wa = weights[i][a];
              const float* __restrict row = src + a * N;
              for (std::size_t j = 0; j < N; ++j) gi[j] = gi[j] + wa * row[j];
            }
          }
          for (std::size_t j = 0; j < N; ++j)
            r[j] = (w[0] * g[j] + w[1] * g[N + j]) + w[2] * g[2 * N + j];
          Acc* ac = acc.data() + c * R * N;
          for (std::size_t o = 0; o < R; ++o) {
            const float zo = zk[o];
            Acc* __restrict row = ac + o * N;
            for (std::size_t j = 0; j < N; ++j) row[j] = row[j] + static_cast<Acc>(zo * r[j]);
          }
        }
      }
      for (std::size_t i = 0; i < acc.size(); ++i) total[i] = total[i] + acc[i];
    }
    float* o = out + v * C * R * N;
    for (std::size_t i = 0; i < total.size(); ++i) o[i] = static_cast<float>(total[i]);
  }
}

}  // namespace

void glossy_gather_twin(const GlossySource& s, const ProjectionTables& t, const RayHit* hits,
                        std::size_t first, std::size_t vertices, float* out, Accumulation acc) {
  check_tables(t);
  check_glossy_source(s, t);
  check_glossy_batch(s, first, vertices);
  check_hits(hits, vertices, t.samples, s.triangle_count);
  if (acc == Accumulation::Double)
    glossy_gather_impl<double>(s, t, hits, first, vertices, out);
  else
    glossy_gather_impl<float>(s, t, hits, first, vertices, out);
}

// ---- The device ----

namespace {

// A device buffer that is replaced by a larger one when a batch needs more bytes.
struct GrowingBuffer {
  ::cl::Buffer buffer;
  std::size_t bytes = 0;
};

// Work-group size of every launch. The kernels do not use local memory or barriers; the size
// only sets how many work items PoCL runs per task (its CPU drivers schedule whole groups on
// worker threads), so it is small enough to balance small batches over the cores.
constexpr std::size_t kWorkGroup = 16;

}  // namespace

struct TransferKernels::Impl {
  cl::Device& device;
  Accumulation acc = Accumulation::Float;
  int samples = 0;
  int cols = 0;
  int rows = 0;
  ProjectLayout layout;
  std::size_t max_bytes = 0;
  std::size_t max_vertices_per_launch = 0;

  ::cl::Kernel project;
  ::cl::Kernel rotate;           // built on first use
  ::cl::Kernel gather;           // built by set_gather_source for its width
  int gather_kernel_blocks = 0;  // PRT_TK_GC of `gather`, 0 before the first
  ::cl::Buffer y, z;
  bool x_uploaded = false;
  ::cl::Buffer x_index, x_value;

  GrowingBuffer visible, project_out, rotations, rotate_data, gather_out;
  ::cl::Buffer gather_triangles, gather_prev, gather_prev_tail;
  std::size_t gather_tail_first = 0;
  std::vector<float> staging;  // padded project_visibility output on its way to the caller
  bool gather_source = false;
  std::size_t triangle_count = 0;
  int width = 0;
  int stride = 0;

  // glossy_gather: the z table as given (padded per layout on set_glossy_source), the kernel of
  // the current shape and the per-source buffers.
  std::vector<float> z_host;
  ::cl::Kernel glossy;
  std::string glossy_options;
  GlossyLayout glossy_layout;
  bool glossy_source = false;
  std::size_t glossy_vertex_count = 0;
  std::size_t glossy_triangle_count = 0;
  ::cl::Buffer g_frames, g_triangles, g_dirs, g_sh, g_view, g_z, g_src, g_src_tail;
  std::size_t glossy_tail_first = 0;
  GrowingBuffer g_out;
  std::vector<float> g_staging;

  explicit Impl(cl::Device& d) : device(d) {}

  std::string on_device() const { return " on '" + device.info().name + "'"; }

  // At least 16 bytes: OpenCL has no empty buffers, and the degenerate cases (S = 0, no
  // triangles) still bind an argument.
  ::cl::Buffer make_buffer(cl_mem_flags flags, std::size_t bytes, const std::string& what) {
    return cl::checked(what + " buffer, " + std::to_string(bytes) + " bytes" + on_device(), [&] {
      return ::cl::Buffer(device.context(), flags, std::max<std::size_t>(bytes, 16));
    });
  }

  // A read-only buffer over the caller's array (CL_MEM_USE_HOST_PTR): devices that share host
  // memory (PoCL's CPU devices) read it in place, others copy it on use. The array must stay
  // unchanged while the buffer is in use. At least 16 bytes, as make_buffer.
  ::cl::Buffer wrap(const void* data, std::size_t bytes, const std::string& what) {
    if (bytes == 0 || data == nullptr) return make_buffer(CL_MEM_READ_ONLY, 16, what);
    return cl::checked(
        what + " buffer over the host array, " + std::to_string(bytes) + " bytes" + on_device(),
        [&] {
          return ::cl::Buffer(device.context(), CL_MEM_READ_ONLY | CL_MEM_USE_HOST_PTR, bytes,
                              const_cast<void*>(data));
        });
  }

  void ensure(GrowingBuffer& b, cl_mem_flags flags, std::size_t bytes, const std::string& what) {
    if (b.bytes >= bytes && b.bytes > 0) return;
    b.buffer = ::cl::Buffer();  // release the old one first: peak memory is the new size
    b.buffer = make_buffer(flags, bytes, what);
    b.bytes = std::max<std::size_t>(bytes, 16);
  }

  // Vertices per launch: every buffer of a launch stays below max_bytes, the global size below
  // 2^31 (kernels index work items with int).
  std::size_t launch_vertices(std::size_t total, std::size_t bytes_per_vertex,
                              std::size_t items_per_vertex) const {
    std::size_t n =
        std::max<std::size_t>(1, max_bytes / std::max<std::size_t>(bytes_per_vertex, 1));
    n = std::min(n, (std::size_t{1} << 30) / items_per_vertex);
    if (max_vertices_per_launch > 0) n = std::min(n, max_vertices_per_launch);
    return std::min(n, total);
  }

  // Builds one kernel of transfer.cl (the program is cached by the Device per options).
  ::cl::Kernel build(const char* name, const std::string& options) {
    // Correctly rounded division and sqrt make rotate_sh round like its twin (the other kernels
    // neither divide nor take roots); devices without them differ by a few ulp there.
    const std::string all = (device.info().fp32_correctly_rounded_divide_sqrt
                                 ? "-cl-fp32-correctly-rounded-divide-sqrt "
                                 : "") +
                            options;
    ::cl::Program program = device.build("transfer.cl", all);
    return cl::checked(std::string("creating kernel ") + name + " (" + all + ")" + on_device(),
                       [&] { return ::cl::Kernel(program, name); });
  }

  void run(::cl::Kernel& kernel, std::size_t items) {
    device.queue().enqueueNDRangeKernel(kernel, ::cl::NullRange,
                                        ::cl::NDRange(round_up(items, kWorkGroup)),
                                        ::cl::NDRange(kWorkGroup));
  }
};

TransferKernels::TransferKernels(cl::Device& device, const ProjectionTables& tables,
                                 Accumulation acc)
    : impl_(std::make_unique<Impl>(device)) {
  check_tables(tables);
  if (acc == Accumulation::Double && !supports_double(device))
    throw InputError::value("accumulate", "device " + device.info().name +
                                              " has no double precision (cl_khr_fp64); use "
                                              "accumulate float");
  Impl& m = *impl_;
  m.acc = acc;
  m.samples = tables.samples;
  m.cols = tables.cols;
  m.rows = tables.rows;
  m.layout = make_layout(tables.rows, tables.cols, acc);
  m.z_host = tables.z;
  m.max_bytes = std::min<std::uint64_t>(device.info().max_alloc, kMaxLaunchBytes);
  const ProjectLayout& p = m.layout;

  m.project = m.build("project_visibility", p.options());

  const std::vector<float> y = padded(tables.y, m.samples, m.cols, p.cols_pad());
  m.y = m.make_buffer(CL_MEM_READ_ONLY, y.size() * sizeof(float), "y table");
  std::vector<float> z;
  if (p.has_z) z = padded(tables.z, m.samples, m.rows, p.rows_pad());
  m.z = m.make_buffer(CL_MEM_READ_ONLY, z.size() * sizeof(float), "z table");
  cl::checked("uploading the projection tables" + m.on_device(), [&] {
    if (!y.empty())
      device.queue().enqueueWriteBuffer(m.y, CL_TRUE, 0, y.size() * sizeof(float), y.data());
    if (!z.empty())
      device.queue().enqueueWriteBuffer(m.z, CL_TRUE, 0, z.size() * sizeof(float), z.data());
  });
}

TransferKernels::~TransferKernels() = default;

void TransferKernels::set_max_vertices_per_launch(std::size_t vertices) {
  impl_->max_vertices_per_launch = vertices;
}

void TransferKernels::project_visibility(const std::uint8_t* visible, std::size_t vertices,
                                         float* out) {
  Impl& m = *impl_;
  if (vertices == 0) return;
  const ProjectLayout& p = m.layout;
  const std::size_t s = static_cast<std::size_t>(m.samples);
  const std::size_t out_row_bytes = static_cast<std::size_t>(p.cols_pad()) * sizeof(float);
  const std::size_t out_vertex_bytes = out_row_bytes * static_cast<std::size_t>(p.rows_pad());
  const std::size_t rows = static_cast<std::size_t>(p.rows);
  const bool padded_out = p.cols_pad() != m.cols || p.rows_pad() != p.rows;
  const std::size_t host_vertex_floats = rows * static_cast<std::size_t>(m.cols);
  const std::size_t chunk = m.launch_vertices(vertices, std::max(s, out_vertex_bytes),
                                              static_cast<std::size_t>(p.items_per_vertex()));
  m.ensure(m.visible, CL_MEM_READ_ONLY, chunk * s, "project_visibility visibility");
  m.ensure(m.project_out, CL_MEM_WRITE_ONLY, chunk * out_vertex_bytes, "project_visibility output");
  ::cl::CommandQueue& queue = m.device.queue();
  for (std::size_t first = 0; first < vertices; first += chunk) {
    const std::size_t n = std::min(chunk, vertices - first);
    cl::checked(
        "project_visibility launch of " + std::to_string(n) + " vertices x " + std::to_string(s) +
            " samples" + m.on_device(),
        [&] {
          if (s > 0)
            queue.enqueueWriteBuffer(m.visible.buffer, CL_FALSE, 0, n * s, visible + first * s);
          m.project.setArg(0, m.visible.buffer);
          m.project.setArg(1, static_cast<cl_int>(n));
          m.project.setArg(2, static_cast<cl_int>(m.samples));
          m.project.setArg(3, m.y);
          m.project.setArg(4, m.z);
          m.project.setArg(5, m.project_out.buffer);
          m.run(m.project, n * static_cast<std::size_t>(p.items_per_vertex()));
          // Blocking: also completes the write and the kernel (in-order queue), so
          // `visible` may be reused by the caller on return.
          float* dst = out + first * host_vertex_floats;
          if (!padded_out) {
            queue.enqueueReadBuffer(m.project_out.buffer, CL_TRUE, 0, n * out_vertex_bytes, dst);
            return;
          }
          // Padding (columns past N_l, rows past N_r) is dropped on the host: one
          // contiguous read and a copy, not a rectangular read (a copy per row; docs/bake.md,
          // "Kernel and ray timings").
          m.staging.resize(n * out_vertex_bytes / sizeof(float));
          queue.enqueueReadBuffer(m.project_out.buffer, CL_TRUE, 0, n * out_vertex_bytes,
                                  m.staging.data());
          const std::size_t cp = static_cast<std::size_t>(p.cols_pad());
          const std::size_t rp = static_cast<std::size_t>(p.rows_pad());
          for (std::size_t v = 0; v < n; ++v)
            for (std::size_t r = 0; r < rows; ++r)
              std::copy_n(m.staging.data() + (v * rp + r) * cp, m.cols,
                          dst + (v * rows + r) * static_cast<std::size_t>(m.cols));
        });
  }
}

void TransferKernels::rotate_sh(int order, const float* rotations, std::size_t vertices, int count,
                                float* data) {
  Impl& m = *impl_;
  check_rotate_args(order, count);
  check_rotations(rotations, vertices);
  if (vertices == 0 || count == 0) return;
  ::cl::CommandQueue& queue = m.device.queue();
  if (!m.x_uploaded) {
    m.rotate = m.build("rotate_sh", "-DPRT_TK_ROTATE");
    const XTables& x = x_tables();
    const std::size_t index_bytes = x.index.size() * sizeof(cl_int);
    const std::size_t value_bytes = x.value.size() * sizeof(float);
    m.x_index = m.make_buffer(CL_MEM_READ_ONLY, index_bytes, "rotate_sh band matrix indices");
    m.x_value = m.make_buffer(CL_MEM_READ_ONLY, value_bytes, "rotate_sh band matrix values");
    cl::checked("uploading the rotate_sh band matrices" + m.on_device(), [&] {
      queue.enqueueWriteBuffer(m.x_index, CL_TRUE, 0, index_bytes, x.index.data());
      queue.enqueueWriteBuffer(m.x_value, CL_TRUE, 0, value_bytes, x.value.data());
    });
    m.x_uploaded = true;
  }
  const std::size_t vector_bytes =
      static_cast<std::size_t>(PRT_SH_NUM_COEFFS(order)) * sizeof(float);
  const std::size_t vertex_bytes = vector_bytes * static_cast<std::size_t>(count);
  const std::size_t chunk = m.launch_vertices(vertices, vertex_bytes, 1);
  m.ensure(m.rotations, CL_MEM_READ_ONLY, chunk * 9 * sizeof(float), "rotate_sh rotations");
  m.ensure(m.rotate_data, CL_MEM_READ_WRITE, chunk * vertex_bytes, "rotate_sh data");
  for (std::size_t first = 0; first < vertices; first += chunk) {
    const std::size_t n = std::min(chunk, vertices - first);
    cl::checked(
        "rotate_sh launch of " + std::to_string(n) + " vertices x " + std::to_string(count) +
            " vectors at order " + std::to_string(order) + m.on_device(),
        [&] {
          queue.enqueueWriteBuffer(m.rotations.buffer, CL_FALSE, 0, n * 9 * sizeof(float),
                                   rotations + first * 9);
          queue.enqueueWriteBuffer(m.rotate_data.buffer, CL_FALSE, 0, n * vertex_bytes,
                                   reinterpret_cast<const char*>(data) + first * vertex_bytes);
          m.rotate.setArg(0, m.rotations.buffer);
          m.rotate.setArg(1, static_cast<cl_int>(n));
          m.rotate.setArg(2, static_cast<cl_int>(count));
          m.rotate.setArg(3, static_cast<cl_int>(order));
          m.rotate.setArg(4, m.x_index);
          m.rotate.setArg(5, m.x_value);
          m.rotate.setArg(6, m.rotate_data.buffer);
          m.run(m.rotate, n);
          queue.enqueueReadBuffer(m.rotate_data.buffer, CL_TRUE, 0, n * vertex_bytes,
                                  reinterpret_cast<char*>(data) + first * vertex_bytes);
        });
  }
}

void TransferKernels::set_gather_source(const std::uint32_t* triangles, std::size_t triangle_count,
                                        const float* prev, std::size_t vertex_count, int width) {
  Impl& m = *impl_;
  check_gather_args(0, width);
  check_triangles(triangles, triangle_count, vertex_count);
  m.gather_source = false;  // stays unset if an upload fails
  const int blocks = gather_blocks(width);
  if (blocks != m.gather_kernel_blocks) {
    m.gather =
        m.build("gather_hits", "-DPRT_TK_GATHER -DPRT_TK_LANES=" + std::to_string(kGatherLanes) +
                                   " -DPRT_TK_GC=" + std::to_string(blocks) + sum_options(m.acc));
    m.gather_kernel_blocks = blocks;
  }
  const int stride = gather_stride(width);
  const std::size_t w = static_cast<std::size_t>(width);
  const std::size_t overrun = static_cast<std::size_t>(stride - width);
  // Borrowed in place (no copy per worker on CPU devices); the rows whose reads could pass the
  // end of prev are copied, padded (transfer.cl gather_hits).
  m.gather_triangles =
      m.wrap(triangles, 3 * triangle_count * sizeof(std::uint32_t), "gather_hits triangles");
  m.gather_prev = m.wrap(prev, vertex_count * w * sizeof(float), "gather_hits previous bounce");
  const std::vector<float> tail = vertex_count > 0 ? tail_copy(prev, vertex_count, w, overrun)
                                                   : std::vector<float>(overrun, 0.0f);
  m.gather_prev_tail =
      m.make_buffer(CL_MEM_READ_ONLY, tail.size() * sizeof(float), "gather_hits previous tail");
  cl::checked("uploading the gather source's tail (" + std::to_string(vertex_count) + " x " +
                  std::to_string(width) + " floats)" + m.on_device(),
              [&] {
                if (!tail.empty())
                  m.device.queue().enqueueWriteBuffer(m.gather_prev_tail, CL_TRUE, 0,
                                                      tail.size() * sizeof(float), tail.data());
              });
  m.gather_tail_first = tail_first(vertex_count, w, overrun);
  m.triangle_count = triangle_count;
  m.width = width;
  m.stride = stride;
  m.gather_source = true;
}

void TransferKernels::gather_hits(const RayHit* hits, std::size_t vertices, int samples,
                                  float scale, float* out) {
  Impl& m = *impl_;
  if (!m.gather_source)
    throw std::logic_error("TransferKernels::gather_hits: set_gather_source was not called");
  check_gather_args(samples, m.width);
  check_hits(hits, vertices, samples, m.triangle_count);
  if (vertices == 0) return;
  const std::size_t s = static_cast<std::size_t>(samples);
  const std::size_t row_bytes = static_cast<std::size_t>(m.stride) * sizeof(float);
  const std::size_t host_row_bytes = static_cast<std::size_t>(m.width) * sizeof(float);
  const std::size_t chunks =
      static_cast<std::size_t>(m.stride / (m.gather_kernel_blocks * kGatherLanes));
  const std::size_t chunk =
      m.launch_vertices(vertices, std::max(s * sizeof(RayHit), row_bytes), chunks);
  m.ensure(m.gather_out, CL_MEM_WRITE_ONLY, chunk * row_bytes, "gather_hits output");
  ::cl::CommandQueue& queue = m.device.queue();
  for (std::size_t first = 0; first < vertices; first += chunk) {
    const std::size_t n = std::min(chunk, vertices - first);
    cl::checked("gather_hits launch of " + std::to_string(n) + " vertices x " + std::to_string(s) +
                    " samples, width " + std::to_string(m.width) + m.on_device(),
                [&] {
                  // The hits in place (no copy per worker on CPU devices).
                  const ::cl::Buffer hit_buffer =
                      m.wrap(s > 0 ? hits + first * s : nullptr, n * s * sizeof(RayHit),
                             "gather_hits hits");
                  m.gather.setArg(0, hit_buffer);
                  m.gather.setArg(1, static_cast<cl_int>(n));
                  m.gather.setArg(2, static_cast<cl_int>(samples));
                  m.gather.setArg(3, m.gather_triangles);
                  m.gather.setArg(4, m.gather_prev);
                  m.gather.setArg(5, m.gather_prev_tail);
                  m.gather.setArg(6, static_cast<cl_int>(m.gather_tail_first));
                  m.gather.setArg(7, static_cast<cl_int>(m.width));
                  m.gather.setArg(8, static_cast<cl_int>(m.stride));
                  m.gather.setArg(9, scale);
                  m.gather.setArg(10, m.gather_out.buffer);
                  m.run(m.gather, n * chunks);
                  queue.enqueueReadBufferRect(m.gather_out.buffer, CL_TRUE, {0, 0, 0}, {0, 0, 0},
                                              {host_row_bytes, n, 1}, row_bytes, 0, host_row_bytes,
                                              0, out + first * static_cast<std::size_t>(m.width));
                });
  }
}

void TransferKernels::release_buffers() {
  Impl& m = *impl_;
  for (GrowingBuffer* b :
       {&m.visible, &m.project_out, &m.rotations, &m.rotate_data, &m.gather_out, &m.g_out})
    *b = GrowingBuffer();
  std::vector<float>().swap(m.staging);
  std::vector<float>().swap(m.g_staging);
}

void TransferKernels::clear_glossy_source() {
  Impl& m = *impl_;
  m.glossy_source = false;
  m.g_frames = m.g_triangles = m.g_dirs = m.g_sh = m.g_view = m.g_z = m.g_src = m.g_src_tail =
      ::cl::Buffer();
}

void TransferKernels::set_glossy_source(const GlossySource& s) {
  Impl& m = *impl_;
  ProjectionTables shape;  // the constructor's tables, as far as the checks need them
  shape.samples = m.samples;
  shape.cols = m.cols;
  shape.rows = m.rows;
  shape.z = m.z_host;
  clear_glossy_source();  // a failed set leaves none: the previous pointers may be stale
  check_glossy_source(s, shape);
  const GlossyLayout g = make_glossy_layout(s, shape, m.acc);
  if (g.options() != m.glossy_options) {
    m.glossy = m.build("glossy_gather", g.options());
    m.glossy_options = g.options();
  }
  m.glossy_layout = g;
  const std::size_t S = static_cast<std::size_t>(m.samples);
  const std::size_t V = s.vertex_count;
  const std::size_t ny = static_cast<std::size_t>(s.view_order) * s.view_order;
  const std::size_t vstride = g.vstride();
  const std::vector<float> sh_ab = glossy_sh_factors(s.view_order);
  const std::vector<float> z = padded(m.z_host, m.samples, m.rows, g.rows_pad());
  std::vector<float> view;
  if (s.view_operator) {
    view.assign(ny * static_cast<std::size_t>(g.gp()), 0.0f);
    for (std::size_t a = 0; a < ny; ++a)
      std::copy_n(s.view_operator + a * static_cast<std::size_t>(s.source_rows), s.source_rows,
                  view.begin() + static_cast<std::ptrdiff_t>(a * static_cast<std::size_t>(g.gp())));
  }
  // The vertices whose reads could pass the end of the source, padded (transfer.cl).
  const std::size_t overrun = static_cast<std::size_t>(g.cols_pad() - g.cols);
  const std::vector<float> tail = tail_copy(s.source, V, vstride, overrun);
  const std::string what = " (glossy source: " + std::to_string(V) + " vertices, " +
                           std::to_string(s.triangle_count) + " triangles)" + m.on_device();
  auto upload = [&](const void* data, std::size_t bytes, const char* name) {
    ::cl::Buffer b = m.make_buffer(CL_MEM_READ_ONLY, bytes, std::string("glossy_gather ") + name);
    if (bytes > 0)
      cl::checked(std::string("uploading glossy_gather ") + name + what,
                  [&] { m.device.queue().enqueueWriteBuffer(b, CL_FALSE, 0, bytes, data); });
    return b;
  };
  // The borrowed arrays in place (no copy per worker on CPU devices), the tables uploaded.
  m.g_frames = m.wrap(s.frames, 9 * V * sizeof(float), "glossy_gather frames");
  m.g_triangles =
      m.wrap(s.triangles, 3 * s.triangle_count * sizeof(std::uint32_t), "glossy_gather triangles");
  m.g_dirs = m.wrap(s.directions, 3 * S * sizeof(float), "glossy_gather directions");
  m.g_sh = upload(sh_ab.data(), sh_ab.size() * sizeof(float), "SH factors");
  m.g_view = upload(view.data(), view.size() * sizeof(float), "view operator");
  m.g_z = upload(z.data(), z.size() * sizeof(float), "z table");
  m.g_src_tail = upload(tail.data(), tail.size() * sizeof(float), "source tail");
  m.glossy_tail_first = tail_first(V, vstride, overrun);
  // The source in place (see the header): the vertices before tail_first are read from it.
  m.g_src = m.wrap(s.source, V * vstride * sizeof(float), "glossy_gather source");
  cl::checked("finishing the glossy source uploads" + what, [&] { m.device.queue().finish(); });
  m.glossy_vertex_count = V;
  m.glossy_triangle_count = s.triangle_count;
  m.glossy_source = true;
}

void TransferKernels::glossy_gather(const RayHit* hits, std::size_t first, std::size_t vertices,
                                    float* out) {
  Impl& m = *impl_;
  if (!m.glossy_source)
    throw std::logic_error("TransferKernels::glossy_gather: set_glossy_source was not called");
  GlossySource bounds;
  bounds.vertex_count = m.glossy_vertex_count;
  check_glossy_batch(bounds, first, vertices);
  check_hits(hits, vertices, m.samples, m.glossy_triangle_count);
  if (vertices == 0) return;
  const GlossyLayout& g = m.glossy_layout;
  const std::size_t S = static_cast<std::size_t>(m.samples);
  const std::size_t C = static_cast<std::size_t>(g.channels);
  const std::size_t R = static_cast<std::size_t>(g.rows);
  const std::size_t N = static_cast<std::size_t>(g.cols);
  const std::size_t rp = static_cast<std::size_t>(g.rows_pad());
  const std::size_t cp = static_cast<std::size_t>(g.cols_pad());
  const std::size_t out_vertex_bytes = C * rp * cp * sizeof(float);
  const bool padded_out = rp != R || cp != N;
  const std::size_t chunk =
      m.launch_vertices(vertices, std::max(S * sizeof(RayHit), out_vertex_bytes),
                        static_cast<std::size_t>(g.items_per_vertex()));
  m.ensure(m.g_out, CL_MEM_WRITE_ONLY, chunk * out_vertex_bytes, "glossy_gather output");
  ::cl::CommandQueue& queue = m.device.queue();
  for (std::size_t begin = 0; begin < vertices; begin += chunk) {
    const std::size_t n = std::min(chunk, vertices - begin);
    cl::checked("glossy_gather launch of " + std::to_string(n) + " vertices x " +
                    std::to_string(S) + " samples" + m.on_device(),
                [&] {
                  const ::cl::Buffer hit_buffer =
                      m.wrap(S > 0 ? hits + begin * S : nullptr, n * S * sizeof(RayHit),
                             "glossy_gather hits");
                  ::cl::Kernel& k = m.glossy;
                  k.setArg(0, hit_buffer);
                  k.setArg(1, static_cast<cl_int>(n));
                  k.setArg(2, static_cast<cl_int>(S));
                  k.setArg(3, static_cast<cl_int>(first + begin));
                  k.setArg(4, m.g_frames);
                  k.setArg(5, m.g_triangles);
                  k.setArg(6, m.g_dirs);
                  k.setArg(7, m.g_sh);
                  k.setArg(8, m.g_view);
                  k.setArg(9, m.g_z);
                  k.setArg(10, m.g_src);
                  k.setArg(11, m.g_src_tail);
                  k.setArg(12, static_cast<cl_int>(m.glossy_tail_first));
                  k.setArg(13, m.g_out.buffer);
                  m.run(k, n * static_cast<std::size_t>(g.items_per_vertex()));
                  float* dst = out + begin * C * R * N;
                  if (!padded_out) {
                    queue.enqueueReadBuffer(m.g_out.buffer, CL_TRUE, 0, n * out_vertex_bytes, dst);
                    return;
                  }
                  m.g_staging.resize(n * out_vertex_bytes / sizeof(float));
                  queue.enqueueReadBuffer(m.g_out.buffer, CL_TRUE, 0, n * out_vertex_bytes,
                                          m.g_staging.data());
                  for (std::size_t v = 0; v < n * C; ++v)
                    for (std::size_t r = 0; r < R; ++r)
                      std::copy_n(m.g_staging.data() + (v * rp + r) * cp, N, dst + (v * R + r) * N);
                });
  }
}

}  // namespace prt
