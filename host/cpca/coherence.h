// Cluster coherence (Sloan et al. 2003, section 5; docs/cpca.md, Coherence): after CPCA, move
// vertices to a cluster of their triangle neighbours so that fewer triangles straddle clusters,
// while the model's total squared error rises by at most a relative bound W. Pure math.
//
// Triangles: T x 3 vertex indices (point indices of the model), row-major.
// Overdraw: the mean number of distinct clusters among a triangle's three vertices (1 for a
// mesh without triangles): what the multi-pass loop draws per mesh triangle (docs/render.md).
//
// make_coherent, in rounds (at most kCoherenceRounds):
//  1. For every vertex p in cluster a, and every cluster b != a of a vertex sharing a triangle
//     with p: gain = the drop in the summed distinct-cluster counts of p's triangles if p moved
//     to b, cost = err_b(p) - err_a(p), err_k(p) = |x_p - x0_k - sum_i w^i x_i^k|^2 with p's
//     float weights in k (the reconstruction cpca::reconstruct evaluates). Keep p's best b
//     (largest gain; ties: lowest cost, then lowest id) when the gain is positive.
//  2. Apply those moves in increasing cost per gain (ties: vertex index), each re-checked
//     against the assignment so far (its gain must still be positive), never emptying a
//     cluster, while the error spent stays within W E_0 (E_0 the model's error on entry).
//  3. Refit every touched cluster for its new members (cpca::refit_clusters); a cluster whose
//     refit error is above its error before the refit keeps its previous fit. A round whose
//     exact total error (cpca::evaluate) exceeds (1 + W) E_0 is undone, and the rounds stop.
// So the result's error is at most (1 + W) E_0 (evaluated as cpca::evaluate does), K' and n'_k
// are unchanged, and W = 0 (or no triangles) leaves the model untouched. Deterministic for any
// thread count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "host/cpca/cpca.h"

namespace prt::cpca {

inline constexpr int kCoherenceRounds = 16;

struct CoherenceStats {
  double bound = 0;                          // W
  double error_before = 0, error_after = 0;  // total squared error (cpca::evaluate)
  double relative_rise = 0;                  // error_after / error_before - 1 (0 when E_0 = 0)
  double overdraw_before = 1, overdraw_after = 1;
  std::size_t moved = 0;  // vertices whose cluster changed
  int rounds = 0;         // rounds kept
};

// Mean distinct clusters per triangle (>= 1; 1 without triangles). InternalError for an index
// >= assignment.size().
double overdraw(const std::vector<std::uint32_t>& assignment, const std::uint32_t* triangles,
                std::size_t triangle_count);

// InputError::value("coherence", ...) for W negative or not finite. InternalError for a model
// whose sizes do not match (as cpca::refit_clusters) or a triangle index >= model.points.
CoherenceStats make_coherent(const float* data, Model& model, const std::uint32_t* triangles,
                             std::size_t triangle_count, double bound, unsigned threads = 0);

}  // namespace prt::cpca
