// The dipole gather of the subsurface bake (kernels/dipole.cl) and its CPU twin.
//
// For each vertex p of [first, first + count) and channel c in 0..2:
//   out[p][c] = self[p][c] t_p  +  sum over the tree's cut for p of  R_d,c(d) W_n,
// where t_p is p's irradiance transfer (channel c, or its one channel), self[p][c] the dipole's
// integral over p's own disk of area A_p, and the cut walks the nodes in depth-first order:
//   - a leaf j != p (one point, W = A_j t_j) within `cutoff` of p is added at its distance;
//   - an internal node whose bounding radius rho satisfies rho^2 < theta2 d^2 (d: p to the
//     node's area-weighted centroid) and rho < size_limit is added at d with W = its aggregate,
//     the sum of A_j t_j over its points, and its subtree skipped;
//   - a node farther than cutoff + rho is skipped (all its points lie beyond the cut-off);
//   - otherwise its children are visited.
// theta2 = 0 and cutoff = +inf visit every leaf: the brute-force sum over every point.
// R_d,c is PRT_DIPOLE_PROFILE (kernels/prt_shared.h) with channel c's constants. Sizes are
// checked (InternalError on a mismatch); no node may contain p and pass the test above (a node
// holding p has d <= rho, so rho^2 < theta2 d^2 fails for theta2 < 1: theta2 must be < 1).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "host/cl/cl_runtime.h"
#include "kernels/prt_shared.h"

namespace prt {

struct DipoleScene {
  int coeffs = 0;       // N_l floats per channel
  int in_channels = 1;  // channels of the irradiance transfer: 1 (shared) or 3
  std::vector<float> points;       // V x 4: x, y, z, area A_j
  std::vector<float> irradiance;   // V x in_channels x coeffs: t_j
  std::vector<float> self_weight;  // V x 3
  std::vector<float> node_geom;    // N x 4: centroid x, y, z, bounding radius (leaf: its point, 0)
  // N x 2: index of the node after this one's subtree, and the item: >= 0 a leaf's point,
  // < 0 an internal node's aggregate -1 - item.
  std::vector<std::int32_t> node_link;
  std::vector<float> aggregates;  // internal nodes x in_channels x coeffs
  float channel[PRT_DIPOLE_CHANNEL_FLOATS * 3] = {};  // prt_shared.h layout
  float theta2 = 0, size_limit = 0, cutoff = 0;
  std::size_t vertices() const { return points.size() / 4; }
  std::size_t nodes() const { return node_link.size() / 2; }
};

// InternalError unless the arrays agree with each other and with coeffs and in_channels, every
// link is in range, and theta2 is in [0, 1).
void check_dipole_scene(const DipoleScene& scene);

// count x 3 x coeffs floats, vertex by vertex. Builds dipole.cl on first use (cached by the
// Device); launches of at most `chunk` vertices (0: 16384). Throws ClError on any failing call.
std::vector<float> dipole_gather_device(cl::Device& device, const DipoleScene& scene,
                                        std::size_t first, std::size_t count,
                                        std::size_t chunk = 0);

// The CPU twin: same contract and float operations, single-threaded.
std::vector<float> dipole_gather_twin(const DipoleScene& scene, std::size_t first,
                                      std::size_t count);

// PRT_EXP on the host, for its test against std::exp.
float dipole_exp(float x);

}  // namespace prt
