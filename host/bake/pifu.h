// The PIFu / ICON / ECON dataset transfer ("bounce"): order-2 SH visibility transfer per vertex,
// computed as those projects' trimesh-based prt_util.py computes it, so that prt's bounce.npy
// can stand in for theirs. docs/datasets.md states every convention with its formula.
//
// Their estimate, for vertex v with position p, unit normal n (trimesh's vertex_normals) and
// the mesh's smallest bounding-box extent e:
//     bounce[v][k] = 4 pi / N^2 * sum_{i < N^2} V(p + 1e-3 e n, d_i) max(0, n . d_i) Y_k(theta_i, phi_i)
// with x_i, y_i in [0, 1): theta_i = acos(1 - 2 x_i), phi_i = 2 pi y_i,
// d_i = (-sin theta_i cos phi_i, -sin theta_i sin phi_i, cos theta_i) (note the two minus
// signs), Y_k their real SH with the Condon-Shortley phase, k = l(l+1)+m for l = 0..2,
// m = -l..l, and V = 1 when the ray misses the mesh. Their (x_i, y_i) are independent uniform
// samples; prt jitters them over an N x N grid (the same expectation, less noise).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

#include "host/mesh/mesh.h"

namespace prt {

// Their defaults: n = 40 (1600 directions), order 2 (l <= 2: 9 coefficients).
inline constexpr int kPifuDefaultN = 40;
inline constexpr int kPifuCoeffs = 9;
// Their ray offset: 1e-3 times the smallest extent of the referenced vertices' bounding box.
inline constexpr double kPifuOffsetFraction = 1e-3;

// Their SH basis Y_k(theta, phi), k < 9: sqrt(2) K_l^m cos(m phi) P_l^m(cos theta) for m > 0,
// sqrt(2) K_l^|m| sin(|m| phi) P_l^|m|(cos theta) for m < 0, K_l^0 P_l^0 for m = 0, P_l^m WITH
// the Condon-Shortley phase (-1)^m. Written to out[0..8].
void pifu_sh(double theta, double phi, double* out);

// Their direction for the spherical angles: (-sin theta cos phi, -sin theta sin phi, cos theta).
Eigen::Vector3d pifu_direction(double theta, double phi);

// trimesh's vertex_normals: per vertex the sum over its triangles of the unit face normal times
// the triangle's interior angle at the vertex, unitised; zero for a vertex no triangle uses (or
// whose sum vanishes). Precondition: triangle indices < positions.size() (InternalError).
std::vector<Eigen::Vector3d> trimesh_vertex_normals(const Mesh& mesh);

// Their ray offset for `mesh`: kPifuOffsetFraction times the smallest bounding-box extent of
// the vertices its triangles use (trimesh's bounds ignore unreferenced vertices).
double pifu_offset(const Mesh& mesh);

struct PifuOptions {
  int n = kPifuDefaultN;   // N: N^2 directions, shared by every vertex as in their script
  std::uint64_t seed = 0;  // the jitter's seed
  unsigned threads = 0;    // 0: every core (host/core/parallel.h)
};

// The bounce array, V x 9 row-major doubles (V = mesh.positions.size(); rows of vertices no
// triangle uses are zero). Casts only the rays with n . d > 0 (the others contribute nothing).
// Throws InputError("n", ...) for n < 1 or n > 4096; InputError("mesh", ...) from the ray caster
// for a mesh without triangles.
std::vector<double> pifu_bounce(const Mesh& mesh, const PifuOptions& options);

}  // namespace prt
