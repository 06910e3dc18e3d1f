// The GEMMs of CPCA's assignment step and per-cluster Gram matrices (host/cpca/cpca.cpp), in
// namespace prt::cpca::detail: not an API.
//
// B (the cluster rows) is fixed for a whole pass and packed once; A (a chunk of points) is packed
// per task, with the global centre subtracted on the way. Packed layout: panels of r rows (r = mr
// for A, nr for B), each stored as d groups of r floats, zero padded. The micro-kernel computes
// an mr x nr block of C over the whole depth d with broadcast FMAs; every element of C is one
// dot product summed in t order, so a row's result does not depend on the chunk it is in.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

namespace prt::cpca::detail {

using Index = Eigen::Index;
using RowMatF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// A micro-kernel: an mr x nr block of C over the whole depth d, from packed panels.
struct SimdKernel {
  const char* name;
  std::size_t mr, nr;
  void (*micro)(const float* a, const float* b, std::size_t d, float* c, std::size_t ldc);
};

// Rows laid out for the GEMM: for a SIMD kernel, panels of r rows (r = mr for the points, nr
// for the cluster rows), each stored as d groups of r floats, zero padded; for Eigen, plain
// row-major (r = 1). Row i is stored as (row_i - subtract) * scale, formed in double;
// norms[i] = its squared length, from the stored floats.
struct GemmRows {
  std::size_t rows = 0, d = 0, r = 1;
  std::vector<float> data;
};

// The kernel this CPU runs (AVX-512, else AVX2 with FMA), or null for Eigen's GEMM.
const SimdKernel* simd_kernel();

// g = y y^T (m x m, double) for the row-major m x d matrix y. With a SIMD kernel the whole
// square is formed (twice the products of a rank update, at the kernel's throughput; figures in
// docs/cpca.md); every element is one dot product in t order, so g is exactly symmetric.
void gram(const RowMatD& y, Eigen::MatrixXd& g);

// Rows src[0, rows) of d floats each laid out for `kernel` as the left operand (points, panels
// of mr) or the right one (cluster rows, panels of nr), as GemmRows says; norms gets rows values.
GemmRows make_rows(const SimdKernel* kernel, bool left, const float* src, std::size_t rows,
                   std::size_t d, const float* subtract, double* norms, double scale = 1.0);

// Row i of packed rows, back in plain order.
void unpack_row(const GemmRows& g, std::size_t i, float* out);

// c = A[a0, a0 + n) B[b0, b0 + m)^T: multiply() against the rows b0 .. b0 + m of B, a
// multiple of b.r (whole panels), m <= b.rows - b0; c is (n rounded up to a.r) x ldc with
// ldc >= m rounded up to b.r. Every element is the same as multiply() gives it.
void multiply_rows(const SimdKernel* kernel, const GemmRows& a, std::size_t a0, std::size_t n,
                   const GemmRows& b, std::size_t b0, std::size_t m, float* c, std::size_t ldc);

// Columns of C for B: whole panels for a kernel.
std::size_t padded_cols(const GemmRows& b);

// c = A[a0, a0 + n) B^T, c being (n rounded up to a multiple of a.r) x ldc with
// ldc >= padded_cols(b); a0 is a multiple of a.r. Both operands made for the same kernel.
void multiply(const SimdKernel* kernel, const GemmRows& a, std::size_t a0, std::size_t n,
              const GemmRows& b, float* c, std::size_t ldc);

// C = A B^T in float (A n x d, B k x d, C n x k; all row-major, dense) with the kernel of
// compress()'s assignment step: AVX-512 or AVX2+FMA when the CPU has them (chosen at run time),
// else Eigen's GEMM; portable = true forces Eigen's.
void gemm_abt(const float* a, std::size_t n, const float* b, std::size_t k, std::size_t d, float* c,
              bool portable = false);
const char* gemm_kernel();  // "avx512", "avx2" or "eigen"

}  // namespace prt::cpca::detail
