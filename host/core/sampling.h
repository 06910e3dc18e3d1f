// Sample directions for the bake. Pure math: no I/O, no ray tracer.
//
// Every vertex uses the same set of S local directions (the frame's +z is the normal), so the
// SH values of the samples are tabulated once per bake and the per-vertex integration is a
// product of a visibility vector with that table (kernels/transfer.cl). Each vertex's frame is
// turned about its normal by its own pseudo-random azimuth (vertex_azimuth), so neighbouring
// vertices do not share one sampling pattern's aliasing.
//
// POINT SET: the first `count` points of the 2D Sobol sequence (dimension 0: the van der
// Corput sequence in base 2; dimension 1: Sobol's second dimension, primitive polynomial x + 1,
// direction numbers m = 1, 3, 5, 15, ...) with an Owen nested uniform scramble (Owen 1995,
// "Randomly permuted (t,m,s)-nets and (t,s)-sequences") driven by `seed`: at every node of the
// binary digit tree of each coordinate, a hash of (seed, dimension, node) decides whether the
// digits below swap halves. Mapped to the hemisphere by Shirley and Chiu's concentric square-to-
// disk map (1997), which keeps strata compact (less distortion than the polar map), then lifted
// to the cosine-weighted (Malley's method) or the uniform (equal-area) hemisphere.
//
// WHY THIS SET:
//  - Error: each scrambled point is uniformly distributed, so every estimator below is unbiased
//    whatever the seed, and its spread over seeds is an honest error bar. For count = 2^m the
//    points form a (0,m,2)-net in base 2 (one point in every dyadic box of area 1/count) and
//    Owen (1997, "Scrambled net variance for integrals of smooth functions") shows RMS error
//    O(count^-1.5 log count) for smooth integrands, against count^-0.5 for plain random
//    sampling; discontinuous integrands (visibility) still get about count^-0.75, and no
//    square-integrable integrand does worse than a constant times plain Monte Carlo (Owen 1997,
//    "Monte Carlo variance of scrambled net quadrature"). tests/core/sampling_test.cpp measures the
//    gain against an independent random baseline. Counts that are powers of two are best; any
//    count >= 1 works.
//  - Prefix property: the sets for (count, seed) are the first `count` points of one infinite
//    sequence per seed, so (n, seed) is a prefix of (2n, seed) and a bake can refine
//    progressively.
//  - Determinism: integer hashing and Sobol digits only (no random engine state), so the same
//    (count, seed) gives bit-identical directions on the same build, independent of threads.
//    (The final mapping uses std::sqrt, std::cos and std::sin in double, so other C libraries
//    may differ in the last float bit.)
//  - Versus Hammersley: the same error at count = 2^m, but the prefix property and
//    independence from the final count come free with Sobol.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace prt {

// `count` directions on the upper unit hemisphere (z >= 0), distributed with density
// z / pi (cosine-weighted), deterministic in (count, seed). Estimator:
//   integral over H of g(s) z ds  ~=  (pi / count) * sum_k g(s_k).
// Every direction has | |s| - 1 | < 1e-6 (float rounding of a unit double vector) and z >= 0
// exactly. The result for (n, seed) is a prefix of the result for (m, seed), m > n.
// Preconditions: count >= 1 (std::invalid_argument otherwise).
std::vector<Eigen::Vector3f> cosine_hemisphere_samples(int count, std::uint64_t seed);

// `count` directions on the upper unit hemisphere with uniform density 1 / (2 pi):
//   integral over H of g(s) ds  ~=  (2 pi / count) * sum_k g(s_k).
// Same point set, guarantees and preconditions as cosine_hemisphere_samples.
std::vector<Eigen::Vector3f> uniform_hemisphere_samples(int count, std::uint64_t seed);

// Azimuth in [0, 2 pi) (strictly below the float 2 pi) for vertex `vertex` under `seed`: a hash,
// so the same vertex gets the same angle whatever the order or split in which vertices are
// processed. Uniform to 2^-24 of a turn; consecutive vertices are uncorrelated.
float vertex_azimuth(std::uint64_t seed, std::uint32_t vertex);

}  // namespace prt
