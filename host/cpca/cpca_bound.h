// The lower bound behind CPCA's candidate search (host/cpca/cpca.cpp, docs/cpca.md), in
// namespace prt::cpca::detail: not an API.
//
// Cluster k has a mean c_k and n rows u_k1..u_kn (orthonormal, or zero beyond the cluster's
// count); its score of a point X is the assignment's reconstruction error
//   s_k(X) = |X - c_k|^2 - sum_j (u_kj . (X - c_k))^2 = dist(X, S_k)^2,
// S_k the affine subspace c_k + span(u_k). For a point X of cluster a with weights
// w_i = u_ai . (X - c_a) its projection Y = c_a + sum_i w_i u_ai lies in S_a, |X - Y|^2 = s_a(X),
// and since dist(., S_k) is 1-Lipschitz,
//   dist(X, S_k) >= dist(Y, S_k) - |X - Y| = sqrt(q_ak(w)) - sqrt(s_a(X)),
// where q_ak(w) = s_k(Y) is a quadratic in w whose coefficients depend only on the pair (a, k):
//   q_ak(w) = theta_ak . phi(w),   phi(w) = (1, w_1..w_n, w_i w_l for i <= l).
// So one pass of small dot products (L = 1 + n + n(n+1)/2 terms per pair, against (n+1) D for
// the score itself) proves, for most clusters, that they cannot reconstruct X better than its
// own cluster does. With n = 0 this is the triangle inequality between centroids.
#pragma once

#include <cstddef>

namespace prt::cpca::detail {

// L: the number of terms of phi(w) and theta_ak for n vectors.
std::size_t bound_terms(int n);

// theta_ak for every k (clusters x L doubles, row k at theta + k L) from the dot products of
// cluster a's n + 1 rows (mean, then vectors) with every cluster's n + 1 rows: h holds n + 1
// rows of clusters (n + 1) floats, row r at h + r ldh, column k (n + 1) + j being row r of a
// dotted with row j of k. cc[k] = |c_k|^2, cb[k n + j] = c_k . u_kj, as the scores use them.
void pair_terms(const float* h, std::size_t ldh, std::size_t clusters, int n, std::size_t a,
                const double* cc, const double* cb, double* theta);

// phi(w) (L doubles) for the weights w (n doubles).
void bound_features(const double* w, int n, double* phi);

// The lower bound on s_k(X) from q = q_ak(w) and s = s_a(X), each known to within tol (their
// computed values' rounding): (max(sqrt(q - tol) - sqrt(s + tol), 0))^2 - tol, with negative
// arguments of the roots taken as 0.
double score_lower_bound(double q, double s, double tol);

}  // namespace prt::cpca::detail
