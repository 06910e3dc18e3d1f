// The eigen-solvers of CPCA (host/cpca/cpca_eigen.h).
#include "host/cpca/cpca_eigen.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>

#include "host/core/error.h"
#include "host/core/random.h"

namespace prt::cpca::detail {
namespace {

using Index = Eigen::Index;

// Eigenvectors of the symmetric tridiagonal matrix T (diagonal a, off-diagonal b) for its
// eigenvalues `lambda` (descending), by inverse iteration with LAPACK dstein's scheme (Anderson
// et al., LAPACK Users' Guide, 3rd ed.; constants below are dstein's): shifts of close
// eigenvalues pulled apart by 10 eps |lambda|, Gram-Schmidt against the earlier vectors of a
// group of eigenvalues closer than 1e-3 |T|_1, at most 5 iterations, 2 more once the iterate's
// growth shows convergence. Factorisation: LU with partial pivoting (dgttrf), tiny pivots raised
// to eps * max |U| (dlagts, job -1).
Eigen::MatrixXd tridiagonal_vectors(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                                    const Eigen::VectorXd& lambda) {
  constexpr int kMaxIterations = 5, kExtraIterations = 2;
  constexpr double kOrthogonaliseFraction = 1e-3, kGrowthTolerance = 0.1;
  const double eps = std::numeric_limits<double>::epsilon();
  const std::size_t m = static_cast<std::size_t>(a.size());
  const Index k = lambda.size();
  double onenrm = 0;
  for (std::size_t i = 0; i < m; ++i) {
    double row = std::abs(a(static_cast<Index>(i)));
    if (i > 0) row += std::abs(b(static_cast<Index>(i - 1)));
    if (i + 1 < m) row += std::abs(b(static_cast<Index>(i)));
    onenrm = std::max(onenrm, row);
  }
  const double ortol = kOrthogonaliseFraction * onenrm;
  const double dztol = std::sqrt(kGrowthTolerance / static_cast<double>(m));
  Eigen::MatrixXd z(static_cast<Index>(m), k);
  std::vector<double> dl(m), d(m), du(m), du2(m), v(m);
  std::vector<char> swapped(m);
  double previous = 0;
  Index group = 0;
  for (Index j = 0; j < k; ++j) {
    double x = lambda(j);
    if (j > 0) {
      const double pertol = 10 * std::abs(eps * x);
      if (previous - x < pertol) x = previous - pertol;
      if (std::abs(previous - x) > ortol) group = j;
    }
    previous = x;
    // LU of T - x I with partial pivoting: row i may swap with row i + 1 (dgttrf).
    for (std::size_t i = 0; i < m; ++i) {
      d[i] = a(static_cast<Index>(i)) - x;
      if (i + 1 < m) dl[i] = du[i] = b(static_cast<Index>(i));
      du2[i] = 0;
      swapped[i] = 0;
    }
    for (std::size_t i = 0; i + 1 < m; ++i) {
      if (std::abs(d[i]) >= std::abs(dl[i])) {
        const double fact = d[i] != 0 ? dl[i] / d[i] : 0.0;
        dl[i] = fact;
        d[i + 1] -= fact * du[i];
      } else {
        const double fact = d[i] / dl[i];
        d[i] = dl[i];
        dl[i] = fact;
        const double temp = du[i];
        du[i] = d[i + 1];
        d[i + 1] = temp - fact * d[i + 1];
        if (i + 2 < m) {
          du2[i] = du[i + 1];
          du[i + 1] = -fact * du[i + 1];
        }
        swapped[i] = 1;
      }
    }
    double tol = 0;
    for (std::size_t i = 0; i < m; ++i)
      tol = std::max({tol, std::abs(d[i]), std::abs(du[i]), std::abs(du2[i])});
    tol = tol > 0 ? tol * eps : eps;
    for (std::size_t i = 0; i < m; ++i)
      if (std::abs(d[i]) < tol) d[i] = d[i] < 0 ? -tol : tol;

    // Start: a fixed pseudo-random vector in [-1, 1] (dstein uses a fixed-seed dlarnv).
    std::uint64_t state = splitmix64(static_cast<std::uint64_t>(j));
    for (std::size_t i = 0; i < m; ++i) {
      state = splitmix64(state);
      v[i] = static_cast<double>(state >> 11) * 0x1.0p-53 * 2.0 - 1.0;
    }
    int checks = 0;
    for (int it = 0; it < kMaxIterations; ++it) {
      std::size_t jmax = 0;
      for (std::size_t i = 1; i < m; ++i)
        if (std::abs(v[i]) > std::abs(v[jmax])) jmax = i;
      const double scale = static_cast<double>(m) * onenrm * std::max(eps, std::abs(d[m - 1])) /
                           std::max(std::abs(v[jmax]), std::numeric_limits<double>::min());
      for (double& e : v) e *= scale;
      for (std::size_t i = 0; i + 1 < m; ++i) {  // L
        if (!swapped[i]) {
          v[i + 1] -= dl[i] * v[i];
        } else {
          const double temp = v[i];
          v[i] = v[i + 1];
          v[i + 1] = temp - dl[i] * v[i];
        }
      }
      for (std::size_t i = m; i-- > 0;) {  // U
        double r = v[i];
        if (i + 1 < m) r -= du[i] * v[i + 1];
        if (i + 2 < m) r -= du2[i] * v[i + 2];
        v[i] = r / d[i];
      }
      for (Index g = group; g < j; ++g) {
        double dot = 0;
        for (std::size_t i = 0; i < m; ++i) dot += z(static_cast<Index>(i), g) * v[i];
        for (std::size_t i = 0; i < m; ++i) v[i] -= dot * z(static_cast<Index>(i), g);
      }
      double nrm = 0;
      for (double e : v) nrm = std::max(nrm, std::abs(e));
      if (!std::isfinite(nrm)) break;
      if (nrm < dztol) continue;
      if (++checks >= kExtraIterations + 1) break;
    }
    double norm = 0;
    std::size_t jmax = 0;
    for (std::size_t i = 0; i < m; ++i) {
      norm += v[i] * v[i];
      if (std::abs(v[i]) > std::abs(v[jmax])) jmax = i;
    }
    norm = std::sqrt(norm);
    const bool ok = norm > 0 && std::isfinite(norm);
    const double sign = v[jmax] < 0 ? -1.0 : 1.0;
    for (std::size_t i = 0; i < m; ++i)
      z(static_cast<Index>(i), j) = ok ? sign * v[i] / norm : 0.0;  // 0: dropped later
  }
  return z;
}

}  // namespace

void top_eigen(const Eigen::MatrixXd& s, int n, double floor_fraction, Eigen::VectorXd& values,
               Eigen::MatrixXd& vectors) {
  const Index size = s.rows();
  const Index take = std::min<Index>(n, size);
  if (size == 1 || take == 0) {
    const double v = size == 1 ? s(0, 0) : 0.0;
    const bool keep = take > 0 && v > 0;
    values = Eigen::VectorXd::Constant(keep ? 1 : 0, v);
    vectors = Eigen::MatrixXd::Ones(size, keep ? 1 : 0);
    return;
  }
  // Normalise to a largest entry in [0.5, 1) by a power of two (exact), as Eigen's compute()
  // does internally: computeFromTridiagonal's deflation test, (e / eps)^2 <= |d_i| + |d_i+1|,
  // is not scale invariant and would deflate too early for small matrices.
  const double largest = s.triangularView<Eigen::Lower>().toDenseMatrix().cwiseAbs().maxCoeff();
  int exponent = 0;
  if (largest > 0) std::frexp(largest, &exponent);
  const Eigen::MatrixXd normalised = s * std::ldexp(1.0, -exponent);
  Eigen::Tridiagonalization<Eigen::MatrixXd> tri(normalised);
  const Eigen::VectorXd diag = tri.diagonal();
  const Eigen::VectorXd sub = tri.subDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> solver;
  solver.computeFromTridiagonal(diag, sub, Eigen::EigenvaluesOnly);
  PRT_CHECK(solver.info() == Eigen::Success);
  const Eigen::VectorXd& ascending = solver.eigenvalues();
  const double top = ascending(size - 1);
  Index usable = 0;
  while (usable < take) {
    const double v = ascending(size - 1 - usable);
    if (!(v > 0) || !(v > top * floor_fraction)) break;
    ++usable;
  }
  values.resize(usable);
  for (Index i = 0; i < usable; ++i) values(i) = ascending(size - 1 - i);
  if (usable == 0) {
    vectors.resize(size, 0);
    return;
  }
  const Eigen::MatrixXd z = tridiagonal_vectors(diag, sub, values);
  vectors = tri.matrixQ() * z;
  values *= std::ldexp(1.0, exponent);
}

Eigen::MatrixXd orthonormal_basis(const Eigen::MatrixXd& candidates, const Eigen::VectorXd& lambda,
                                  int n, std::size_t dims, Eigen::VectorXd& lambda_out) {
  const Index D = static_cast<Index>(dims);
  Eigen::MatrixXd q(D, n);
  lambda_out = Eigen::VectorXd::Zero(n);
  Index r = 0;
  auto orthogonalise = [&](Eigen::VectorXd& v) {
    for (int pass = 0; pass < 2; ++pass)
      for (Index i = 0; i < r; ++i) v -= q.col(i).dot(v) * q.col(i);
  };
  for (Index c = 0; c < candidates.cols() && r < n; ++c) {
    Eigen::VectorXd v = candidates.col(c);
    const double before = v.norm();
    if (!(before > 0)) continue;
    orthogonalise(v);
    const double after = v.norm();
    if (!(after > 0.5 * before)) continue;
    q.col(r) = v / after;
    lambda_out(r) = lambda(c);
    ++r;
  }
  while (r < n) {
    const Eigen::VectorXd covered = q.leftCols(r).rowwise().squaredNorm();
    Index j = 0;
    for (Index i = 1; i < D; ++i)
      if (covered(i) < covered(j)) j = i;
    Eigen::VectorXd v = Eigen::VectorXd::Unit(D, j);
    orthogonalise(v);
    q.col(r) = v / v.norm();
    ++r;
  }
  return q;
}

}  // namespace prt::cpca::detail
