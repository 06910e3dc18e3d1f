// Warm-started PCA by one block Krylov step (host/cpca/cpca_refit.h).
#include "host/cpca/cpca_refit.h"

#include <algorithm>

#include <Eigen/Dense>

#include "host/core/error.h"

namespace prt::cpca::detail {

void warm_pca(std::size_t members, std::size_t dims, std::size_t piece, const GatherRows& gather,
              const Eigen::MatrixXd& start, Eigen::VectorXd& values, Eigen::MatrixXd& vectors,
              double& energy) {
  const Index D = static_cast<Index>(dims), n = start.cols();
  PRT_CHECK(n >= 1 && 2 * n <= D && start.rows() == D && piece >= 1);
  energy = 0;
  // C B = sum over pieces Y^T (Y B).
  Eigen::MatrixXd cb = Eigen::MatrixXd::Zero(D, n);
  for (std::size_t r0 = 0; r0 < members; r0 += piece) {
    const RowMatD& y = gather(r0, std::min(piece, members - r0));
    energy += y.squaredNorm();
    const Eigen::MatrixXd yb = y * start;
    cb.noalias() += y.transpose() * yb;
  }
  // Q: orthonormal columns spanning [B, C B] (Householder, so orthonormal even when C B lies in
  // span(B)).
  Eigen::MatrixXd krylov(D, 2 * n);
  krylov << start, cb;
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(krylov);
  const Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(D, 2 * n);
  // Q^T C Q = sum over pieces (Y Q)^T (Y Q).
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(2 * n, 2 * n);
  for (std::size_t r0 = 0; r0 < members; r0 += piece) {
    const Eigen::MatrixXd z = gather(r0, std::min(piece, members - r0)) * q;
    h.noalias() += z.transpose() * z;
  }
  h = 0.5 * (h + h.transpose()).eval();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(h);
  PRT_CHECK(eig.info() == Eigen::Success);
  // Eigen sorts ascending: the n largest are the last n columns, reversed.
  values.resize(n);
  Eigen::MatrixXd w(2 * n, n);
  for (Index i = 0; i < n; ++i) {
    values(i) = std::max(eig.eigenvalues()(2 * n - 1 - i), 0.0);
    w.col(i) = eig.eigenvectors().col(2 * n - 1 - i);
  }
  vectors.noalias() = q * w;
}

}  // namespace prt::cpca::detail
