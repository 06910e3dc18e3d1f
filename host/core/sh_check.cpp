// SH self-checks. Contracts: host/core/sh_check.h.
#include "host/core/sh_check.h"

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "host/core/hemisphere_gram.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"
#include "host/core/sh_rotation.h"

namespace prt::sh {
namespace {

void check_order(int order, const char* where) {
  if (order < 1 || order > kMaxOrder) {
    throw std::invalid_argument(std::string(where) + ": order " + std::to_string(order) +
                                " is outside [1, " + std::to_string(kMaxOrder) + "]");
  }
}

}  // namespace

OrthonormalityResult orthonormality_error(int order) {
  check_order(order, "sh::orthonormality_error");
  // An even number of rings (one more than needed when order is odd; a larger rule is still
  // exact) pairs every ring z with its mirror -z: host/core/quadrature.h makes those nodes exact
  // negatives with equal weights, and the directions then differ only in the sign of z.
  const int n_theta = order + order % 2;
  const int n_phi = 2 * order - 1;
  const SphereRule rule = sphere_rule(n_theta, n_phi);
  const int n = num_coeffs(order);

  // Parity: y_l^m(x, y, -z) = (-1)^(l+m) y_l^m(x, y, z), and evaluate() reproduces it bit for
  // bit (its recurrence commutes with negating z). So the lower rings' contribution to G equals
  // the upper rings' with entries of mixed parity negated: G = 2 G_up on the even-even and
  // odd-odd blocks and exactly 0 across them. Only those two blocks are computed, a quarter of
  // the work of the full Y^T W Y; the bitwise parity is verified at every node, and if it ever
  // failed the full product over all nodes is used instead.
  std::vector<int> even_cols, odd_cols;
  for (int l = 0; l < order; ++l) {
    for (int m = -l; m <= l; ++m) {
      ((l + m) % 2 == 0 ? even_cols : odd_cols).push_back(index(l, m));
    }
  }
  const auto half_points = static_cast<Eigen::Index>(rule.directions.size() / 2);
  const auto ne = static_cast<Eigen::Index>(even_cols.size());
  const auto no = static_cast<Eigen::Index>(odd_cols.size());
  // Rows scaled by sqrt(2 w_k) (the weights are positive), so each block is one symmetric
  // rank-k update, the fastest dense kernel Eigen has.
  Eigen::MatrixXd Ye(half_points, ne), Yo(half_points, no);
  std::vector<double> up(static_cast<std::size_t>(n)), down(static_cast<std::size_t>(n));
  bool mirrored = true;
  Eigen::Index row = 0;
  for (int ring = n_theta / 2; ring < n_theta; ++ring) {
    const int mirror = n_theta - 1 - ring;
    for (int k = 0; k < n_phi; ++k, ++row) {
      const auto iu = static_cast<std::size_t>(ring * n_phi + k);
      const auto id = static_cast<std::size_t>(mirror * n_phi + k);
      evaluate(order, rule.directions[iu], up.data());
      evaluate(order, rule.directions[id], down.data());
      mirrored = mirrored && rule.weights[iu] == rule.weights[id];
      const double sw = std::sqrt(2.0 * rule.weights[iu]);
      for (Eigen::Index c = 0; c < ne; ++c) {
        const auto i = static_cast<std::size_t>(even_cols[static_cast<std::size_t>(c)]);
        mirrored = mirrored && down[i] == up[i];
        Ye(row, c) = sw * up[i];
      }
      for (Eigen::Index c = 0; c < no; ++c) {
        const auto i = static_cast<std::size_t>(odd_cols[static_cast<std::size_t>(c)]);
        mirrored = mirrored && down[i] == -up[i];
        Yo(row, c) = sw * up[i];
      }
    }
  }
  auto max_dev = [](const Eigen::MatrixXd& Y) {
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(Y.cols(), Y.cols());
    // An empty Y (order 1 has no odd columns) adds nothing; Eigen's product would read null.
    if (Y.size() > 0) G.selfadjointView<Eigen::Lower>().rankUpdate(Y.transpose());
    double err = 0.0;
    for (Eigen::Index j = 0; j < G.cols(); ++j) {
      for (Eigen::Index i = j; i < G.rows(); ++i) {
        err = std::max(err, std::abs(G(i, j) - (i == j ? 1.0 : 0.0)));
      }
    }
    return err;
  };
  if (mirrored) return {order, std::max(max_dev(Ye), max_dev(Yo))};

  // Fallback: the plain Gram over every node.
  const auto points = static_cast<Eigen::Index>(rule.directions.size());
  Eigen::MatrixXd Y(points, n);
  for (Eigen::Index k = 0; k < points; ++k) {
    const auto uk = static_cast<std::size_t>(k);
    evaluate(order, rule.directions[uk], up.data());
    const double sw = std::sqrt(rule.weights[uk]);
    for (int i = 0; i < n; ++i) Y(k, i) = sw * up[static_cast<std::size_t>(i)];
  }
  return {order, max_dev(Y)};
}

double rotation_error(int order, unsigned seed) {
  check_order(order, "sh::rotation_error");
  constexpr int kRotations = 8, kDirections = 64;
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  auto random_unit = [&]() {
    Eigen::Vector3d v;
    do {
      v = {normal(rng), normal(rng), normal(rng)};
    } while (v.norm() < 1e-3);  // a normal triple that short is rare; renormalising it is fine
    return Eigen::Vector3d(v.normalized());
  };
  const int n = num_coeffs(order);
  double err = 0.0;
  for (int r = 0; r < kRotations; ++r) {
    // Normalised 4D Gaussian = uniform unit quaternion = uniform rotation.
    const Eigen::Quaterniond q =
        Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
    const Eigen::Matrix3d R = q.toRotationMatrix();
    std::vector<double> f(static_cast<std::size_t>(n));
    double norm2 = 0.0;
    for (double& c : f) {
      c = normal(rng);
      norm2 += c * c;
    }
    for (double& c : f) c /= std::sqrt(norm2);
    const std::vector<double> g = Rotation(order, R).apply(f);
    for (int d = 0; d < kDirections; ++d) {
      const Eigen::Vector3d s = random_unit();
      const Eigen::Vector3d rs = R * s;
      err = std::max(err,
                     std::abs(reconstruct(order, g.data(), rs) - reconstruct(order, f.data(), s)));
    }
  }
  return err;
}

double rotation_orthogonality_error(int order, unsigned seed) {
  check_order(order, "sh::rotation_orthogonality_error");
  constexpr int kRotations = 8;
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  double err = 0.0;
  for (int r = 0; r < kRotations; ++r) {
    const Eigen::Matrix3d R = Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng))
                                  .normalized()
                                  .toRotationMatrix();
    const Rotation rot(order, R);
    for (int l = 0; l < order; ++l) {
      const Eigen::MatrixXd& D = rot.band(l);
      err = std::max(err, (D * D.transpose() - Eigen::MatrixXd::Identity(D.rows(), D.cols()))
                              .cwiseAbs()
                              .maxCoeff());
    }
  }
  return err;
}

ComposedRotationResult composed_rotations(int order, int count, unsigned seed) {
  check_order(order, "sh::composed_rotations");
  if (count < 1) {
    throw std::invalid_argument("sh::composed_rotations: count " + std::to_string(count) +
                                " must be >= 1");
  }
  using Matrix3ld = Eigen::Matrix<long double, 3, 3>;
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const int n = num_coeffs(order);
  std::vector<double> v0(static_cast<std::size_t>(n));
  for (double& c : v0) c = normal(rng);
  std::vector<double> v = v0;
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  Matrix3ld M_ld = Matrix3ld::Identity();
  for (int k = 0; k < count; ++k) {
    const Eigen::Matrix3d R = Eigen::Quaterniond(normal(rng), normal(rng), normal(rng), normal(rng))
                                  .normalized()
                                  .toRotationMatrix();
    Rotation(order, R).apply(v.data(), v.data());
    M = (R * M).eval();
    M_ld = (R.cast<long double>() * M_ld).eval();
  }
  const std::vector<double> single = Rotation(order, M).apply(v0);
  double norm0 = 0.0, norm = 0.0, diff = 0.0;
  for (std::size_t i = 0; i < v0.size(); ++i) {
    norm0 += v0[i] * v0[i];
    norm += v[i] * v[i];
    diff = std::max(diff, std::abs(v[i] - single[i]));
  }
  norm0 = std::sqrt(norm0);
  ComposedRotationResult r;
  r.order = order;
  r.count = count;
  r.norm_drift = std::abs(std::sqrt(norm) / norm0 - 1.0);
  r.sequence_vs_single = diff / norm0;
  r.product_orthogonality = (M.transpose() * M - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  r.product_rounding = static_cast<double>((M.cast<long double>() - M_ld).cwiseAbs().maxCoeff());
  return r;
}

std::vector<double> gram_condition_numbers(int max_order) {
  check_order(max_order, "sh::gram_condition_numbers");
  std::vector<double> out;
  out.reserve(static_cast<std::size_t>(max_order));
  for (int n = 1; n <= max_order; ++n) out.push_back(condition_number(hemisphere_gram(n)));
  return out;
}

}  // namespace prt::sh
