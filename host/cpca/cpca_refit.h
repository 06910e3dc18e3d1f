// The warm-started PCA of CPCA's candidate search (host/cpca/cpca.cpp, Search::Candidates), in
// namespace prt::cpca::detail: not an API.
//
// After a reassignment pass a cluster's members change a little, so its previous n PCA vectors
// B (orthonormal) are close to the new ones. Instead of a full eigen-decomposition (of the
// m x m Gram or D x D scatter matrix, O(m^2 D) or O(m D^2) plus O(min(m, D)^3)), one step of
// block Krylov iteration with Rayleigh-Ritz: Q an orthonormal basis of span[B, C B], C = Y^T Y
// the scatter of the centred members Y (m x D), and the n leading eigenvectors of Q^T C Q
// (2n x 2n) mapped back through Q. Cost 4 m D n multiply-adds. Since span(B) lies inside
// span(Q), the n vectors capture at least the variance B captures (the Ritz values interlace),
// so the cluster's error with the new vectors is at most its error with B: a refit never makes
// a cluster worse, though it is not the exact optimum a full decomposition gives.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <functional>

#include "host/cpca/cpca_gemm.h"

namespace prt::cpca::detail {

// gather(r0, rows): rows r0 .. r0 + rows - 1 of the centred members (rows x D), valid until
// the next call.
using GatherRows = std::function<const RowMatD&(std::size_t r0, std::size_t rows)>;

// The Ritz pairs described above, largest first: vectors (D x n, orthonormal columns) and
// values (n: the variance each captures, >= 0), and the members' energy sum |y|^2. start: D x n
// with orthonormal columns. Members are read in pieces of at most `piece` rows, twice.
// Preconditions: n >= 1, 2n <= D.
void warm_pca(std::size_t members, std::size_t dims, std::size_t piece, const GatherRows& gather,
              const Eigen::MatrixXd& start, Eigen::VectorXd& values, Eigen::MatrixXd& vectors,
              double& energy);

}  // namespace prt::cpca::detail
