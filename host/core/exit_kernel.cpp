#include "host/core/exit_kernel.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "host/core/brdf_sampling.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;
// The rule over views u: kLobeNodes nodes in the lobe's CDF (Phong) or in u_z (Lambert) times
// kLobeAzimuths azimuths about the lobe's axis.
constexpr int kLobeNodes = 48, kLobeAzimuths = 96;

}  // namespace

bool ExitKernel::supports(const Material& m) {
  return m.kind == Material::Kind::Lambert || m.kind == Material::Kind::Phong;
}

ExitKernel::ExitKernel(const Material& m, Projection projection, int max_exit_order)
    : max_order_(max_exit_order) {
  if (!supports(m)) throw std::invalid_argument("ExitKernel: only Lambert and Phong are isotropic");
  if (max_exit_order < 1 || max_exit_order > kMaxOperatorOrder)
    throw std::invalid_argument("ExitKernel: exit order " + std::to_string(max_exit_order) +
                                " outside [1, " + std::to_string(kMaxOperatorOrder) + "]");
  const int NE = max_exit_order, C = NE * NE;
  std::vector<Eigen::MatrixXd> proj;
  for (int e = 1; e <= NE; ++e) {
    proj.push_back(projection_operator(projection, e));
    table_.emplace_back(e * e, kExitKernelAngles + 1);
  }
  const Rule1D w = gauss_legendre(kLobeNodes, 0.0, 1.0);
  const bool phong = m.kind == Material::Kind::Phong;
  Eigen::VectorXd c(C);
  std::vector<double> y(static_cast<std::size_t>(C));
  for (int i = 0; i <= kExitKernelAngles; ++i) {
    const double theta = 0.5 * kPi * i / kExitKernelAngles;
    const Eigen::Vector3d s0(std::sin(theta), 0.0, std::cos(theta));
    c.setZero();
    if (s0.z() > 0)
      for (std::size_t a = 0; a < w.nodes.size(); ++a)
        for (int b = 0; b < kLobeAzimuths; ++b) {
          const double phi = 2 * kPi * (b + 0.5) / kLobeAzimuths;
          Eigen::Vector3d u;
          double weight;  // f(u, s_0) du for this node
          if (phong) {
            // Nodes spread by the lobe's CDF: u ~ phong_pdf(., s_0, .) and f / pdf per node.
            u = sample_phong(m.exponent, s0, 1.0 - w.nodes[a], phi / (2 * kPi));
            const double pdf = phong_pdf(m.exponent, s0, u);
            if (!(u.z() > 0) || !(pdf > 0)) continue;
            weight = w.weights[a] / kLobeAzimuths * brdf(m, u, s0) / pdf;
          } else {
            const double z = w.nodes[a], r = std::sqrt(std::max(0.0, 1 - z * z));
            u = Eigen::Vector3d(r * std::cos(phi), r * std::sin(phi), z);
            weight = w.weights[a] * 2 * kPi / kLobeAzimuths * brdf(m, u, s0);
          }
          sh::evaluate(NE, u, y.data());
          for (int j = 0; j < C; ++j) c[j] += weight * y[static_cast<std::size_t>(j)];
        }
    for (int e = 1; e <= NE; ++e)
      table_[static_cast<std::size_t>(e - 1)].col(i) =
          s0.z() * (proj[static_cast<std::size_t>(e - 1)] * c.head(e * e));
  }
}

void ExitKernel::evaluate(const Eigen::Vector3d& v, const Eigen::Vector3d& s, double* out) const {
  std::fill(out, out + max_order_, 0.0);
  if (!(s.z() > 0) || !(v.z() > 0)) return;
  const double theta = std::acos(std::min(1.0, s.z()));
  const double phi = std::atan2(s.y(), s.x()), cp = std::cos(phi), sp = std::sin(phi);
  const Eigen::Vector3d vr(cp * v.x() + sp * v.y(), -sp * v.x() + cp * v.y(), v.z());
  double y[kMaxOperatorOrder * kMaxOperatorOrder];
  sh::evaluate(max_order_, vr.normalized(), y);
  const double x = std::min(theta / (0.5 * kPi) * kExitKernelAngles, double(kExitKernelAngles));
  const int i = std::min(static_cast<int>(x), kExitKernelAngles - 1);
  const double f = x - i;
  for (int e = 1; e <= max_order_; ++e) {
    const Eigen::MatrixXd& T = table_[static_cast<std::size_t>(e - 1)];
    double acc = 0;
    for (int j = 0; j < e * e; ++j) acc += y[j] * ((1 - f) * T(j, i) + f * T(j, i + 1));
    out[e - 1] = acc;
  }
}

}  // namespace prt
