// The exit-projected BRDF of an isotropic material, tabulated: for exit order e (1..max), a
// local direction s (s_z > 0) and a local view v (v_z > 0),
//   h_e(v, s) = y_e(v) . T_e(s),   T_e(s) = s_z P_e integral over H of y_e(u) f(u, s) du,
// the radiance towards v that the exit projection P_e (host/core/brdf.h projection_operator) of
// the radiance leaving the vertex gives for unit light from s: what a transfer matrix of exit
// order e reproduces of f(v, s) s_z. An isotropic BRDF (f unchanged when v and s turn
// together about the normal) and a P_e that commutes with those turns (every projection here:
// each is a function of the z-symmetric hemisphere Gram matrix) give
//   T_e(R_z(phi) s) = D_z(phi) T_e(s)   and so   h_e(v, s) = y_e(R_z(-phi_s) v) . T_e(s_0),
// s_0 = (sin theta_s, 0, cos theta_s): one table over the polar angle, linear in theta on
// kExitKernelAngles intervals. The integral over u is a product Gauss rule centred on the
// lobe: for Phong around the mirror direction with nodes spread by the lobe's own CDF (any
// exponent is resolved), for Lambert uniform in u_z. Ward is not isotropic in general and is
// refused (std::invalid_argument), as are orders outside [1, kMaxOperatorOrder].
#pragma once

#include <Eigen/Core>
#include <vector>

#include "host/core/brdf.h"

namespace prt {

inline constexpr int kExitKernelAngles = 512;  // polar intervals on [0, pi/2]

class ExitKernel {
 public:
  ExitKernel(const Material& material, Projection projection, int max_exit_order);
  static bool supports(const Material& material);  // Lambert and Phong

  int max_exit_order() const { return max_order_; }
  // h_e(v, s) for e = 1..max_exit_order into out[e - 1]; out[] = 0 where s_z <= 0 or v_z <= 0.
  void evaluate(const Eigen::Vector3d& v, const Eigen::Vector3d& s, double* out) const;

 private:
  int max_order_;
  // table_[e - 1] is e^2 x (kExitKernelAngles + 1): column i is T_e(s_0) at theta = i h.
  std::vector<Eigen::MatrixXd> table_;
};

}  // namespace prt
