// SH lighting (an RGB SH vector in the world frame), its rotation, and the built-in analytic
// sky, the default environment when no map is given, as a function and as SH lighting.
// Conventions (host/core/sh.h): 3 x N_l floats, channel-major (red's N_l coefficients, then
// green's, then blue's).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace prt::lighting {

struct Lighting {
  int order = 0;           // N_l = order^2
  std::vector<float> rgb;  // 3 x N_l, channel-major
};

// Lighting rotated by R (3x3 rotation, world frame): the coefficients of L(R^T s), through
// prt::sh::Rotation (host/core/sh_rotation.h).
Lighting rotate(const Lighting& lighting, const Eigen::Matrix3d& rotation);

// The built-in analytic environment (the default when no map is given): a sky brighter towards
// +z with a warm sun lobe, projected to `order` exactly by quadrature (host/core/sh_projection.h).
// Non-negative everywhere; documented in its definition.
Lighting default_environment(int order);

// The analytic function of default_environment, RGB, at unit direction s (env frame, +z up):
// default_environment(order) is its exact SH projection.
Eigen::Vector3d default_environment_radiance(const Eigen::Vector3d& s);

}  // namespace prt::lighting
