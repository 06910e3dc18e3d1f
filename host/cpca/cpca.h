// Clustered principal component analysis (CPCA) of per-vertex transfer (docs/cpca.md;
// Sloan, Hall, Hart, Snyder 2003, section 4). Pure math: Eigen and the standard library only.
//
// Data: P points of D floats each, row-major (point p is x[p*D .. p*D+D-1]). The bake's
// transfer of one vertex (channels x rows x cols floats) is one point; colour channels are
// concatenated into that one point, so they share the cluster and the weights (docs/cpca.md
// gives the measurement behind that choice).
//
// Model: K clusters; cluster k has a mean x_0^k, n'_k <= max_pca orthonormal PCA vectors
// x_1^k .. x_{n'_k}^k; point p has a cluster id c(p) and weights w_p^i = x_i . (x_p - x_0):
//   x_p ~ x~_p = x_0 + sum_{i <= n'} w_p^i x_i          (k = c(p))
// Squared error E = sum_p |x_p - x~_p|^2; relative error E / sum_p |x_p|^2.
//
// Methods:
//  - Vq: LBG clustering (one cluster, split every centroid into two along its principal
//    direction, Lloyd iterations, repeat until K), n' = 0.
//  - Static: Vq, then PCA per cluster: eigenvectors of the D x D scatter matrix of the centred
//    points, or of the m_k x m_k Gram matrix when m_k < D (x_i = Y^T v_i / D_i); in double.
//  - Iterative (default): Static, then repeat { reassign each point to the cluster whose affine
//    subspace reconstructs it best; recompute each cluster's mean and PCA } until the total error
//    stops falling (relative decrease below kIterativeStopDecrease) or max_iterations passes.
//    A pass that would raise the error is undone, so the error never exceeds Static's.
//  - adaptive (Static or Iterative, after the clusters are final): compute pca_max vectors
//    everywhere, then hand out vectors greedily to the clusters where the next vector buys the
//    most error reduction per unit cost (D_i^2 per m_k weights plus D floats of vector), under a
//    budget of average n' (weighted by points) equal to `pca`; if uniform n' = pca would give a
//    lower error than the greedy choice, uniform is kept. With target_error > 0 there is no
//    budget: vectors are added until the relative error is at most target_error (to float
//    rounding) or every cluster has pca_max vectors (or all its variance).
//
// LBG details: a split moves the points on the positive side of the hyperplane through the
// cluster's mean, normal to its principal direction (power iteration from a start drawn from
// `seed`), to the new cluster; when K is not a power of two the last round splits the clusters
// of largest error. Ties everywhere go to the lower cluster id or point index, and the result is
// the same for every thread count. n' is capped at D (at most D orthonormal vectors exist).
// With lbg_sample = s > 0 and P >= 2 K s, LBG runs on the K s points floor(i P / (K s)) and is
// followed by two Lloyd passes over every point (the first assigns each point to its nearest
// mean); the sample depends on P, K and s alone, so thread and process counts still do not
// matter. If the sample has too few distinct points for K clusters, LBG runs on every point.
//
// Corners (each has a named test in tests/cpca/cpca_test.cpp): K larger than P (the model uses
// K' = number of distinct points at most; each gets zero error), duplicate points, zero-variance
// clusters (n'_k vectors are still orthonormal; their weights are 0), clusters that empty during
// Lloyd or reassignment (re-seeded with the point of largest error whose own cluster keeps a
// point; when no point has error left to remove, the empty cluster is dropped), n' larger than
// a cluster can use (vectors beyond rank m_k - 1 carry weight 0 and are still orthonormal),
// P = 1, P = 0. No NaN or infinity in any output for finite input.
//
// Memory: O(P D) for the input view and one working copy at most (x minus the global mean, in
// float, laid out for the assignment's GEMM), plus O(K max_pca D) for the model and
// O(chunk x K (max_pca+1)) scratch for the assignment; nothing of size K x P x D.
// Threads: `threads` workers (0: std::thread::hardware_concurrency()) split points in chunks.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace prt::cpca {

enum class Method : std::uint32_t { Vq = 0, Static = 1, Iterative = 2 };
const char* to_string(Method method);          // "vq", "static", "iterative"
Method parse_method(const std::string& name);  // InputError::value("method", ...) when unknown

// How Iterative's reassignment finds each point's best cluster and refits the clusters:
//  - Full (the default and the reference) scores every cluster (with the score cache) and
//    refits each changed cluster by a full eigen-decomposition.
//  - ExactBound scores the point's own cluster and only the clusters a lower bound cannot
//    exclude (host/cpca/cpca_bound.h, docs/cpca.md) and makes the same assignment as Full: the
//    same model byte for byte (exact, not an approximation; with Eigen's GEMM, where the CPU has
//    neither AVX-512 nor AVX2, equal up to the rounding of near-ties).
//  - Candidates, an approximation: the points of cluster a are scored only against a's list,
//    a and the clusters of the nearest means, max(32, K/8) in all (host/cpca/cpca_neighbours.h),
//    and a changed cluster whose size and D both exceed 4 n' is refitted by one block Krylov
//    step from its previous vectors (host/cpca/cpca_refit.h) instead of a full
//    eigen-decomposition. No pass raises a point's
//    score or a cluster's error for its members, so the error still falls pass by pass, but the
//    model differs from Full's: tests/cpca/cpca_test.cpp asserts at most 1.01 x Full's relative
//    error on generated data, docs/cpca.md gives the measured factor on real bakes. With at
//    most 32 clusters the lists hold every cluster (the refit is still warm-started).
// Every search gives the same model for every thread count. LBG's Lloyd passes (n' = 0) and
// Static's PCA are the same for all three.
enum class Search : std::uint32_t { Full = 0, ExactBound = 1, Candidates = 2 };
const char* to_string(Search search);  // "full", "exact-bound", "candidates"
Search parse_search(const std::string& name);  // InputError::value("search", ...) when unknown

// The relative error decrease below which Iterative stops: (E_prev - E) / E_prev < 1e-4.
inline constexpr double kIterativeStopDecrease = 1e-4;

struct Options {
  std::size_t clusters = 64;  // K, >= 1
  int pca = 8;                // n' (uniform), or the average budget when adaptive; >= 0
  int pca_max = 0;            // adaptive only: largest n'_k (0: 2 * pca, at least 1)
  Method method = Method::Iterative;
  bool adaptive = false;
  double target_error = 0;   // relative error goal for adaptive n' (0: none); in [0, 1)
  int max_iterations = 20;   // cap on Iterative reassignment passes, >= 0
  int lloyd_iterations = 8;  // Lloyd passes after each LBG split, >= 0
  // LBG on a sample of this many points per cluster, then Lloyd passes over every point
  // (0: LBG on every point, the default). Faster LBG, another start (see LBG details above).
  std::size_t lbg_sample = 0;
  std::uint64_t seed = 1;    // start vectors of the split directions (ties break by index)
  unsigned threads = 0;      // 0: hardware concurrency
  Search search = Search::Full;  // the default; docs/scale.md gives the measurement behind it
};

// Throws InputError::value(field, problem), the field being "clusters", "pca", "pca_max",
// "method", "adaptive", "target_error", "max_iterations", "lloyd_iterations", "lbg_sample" or
// "search", for impossible options: clusters 0 (or above 2^32 - 1), pca < 0 or > kMaxPca,
// pca_max < 0 or > kMaxPca, an unknown method or search, adaptive with Vq, adaptive with
// 0 < pca_max < pca, target_error not in [0, 1) or not finite, target_error > 0 without
// adaptive, negative iteration counts, lbg_sample above kMaxLbgSample. Vq ignores pca.
inline constexpr int kMaxPca = 64;
// Between assignments every point keeps its kScoreListDepth best (score, cluster) pairs, a
// double and a 32-bit id each, and their count: kScoreListBytesPerPoint bytes of working memory.
inline constexpr std::size_t kScoreListDepth = 8;
inline constexpr std::size_t kScoreListBytesPerPoint =
    kScoreListDepth * (sizeof(double) + sizeof(std::uint32_t)) + 1;
inline constexpr std::size_t kMaxLbgSample = std::size_t{1} << 20;
void validate_options(const Options& options);

struct Model {
  std::size_t points = 0, dims = 0;
  std::size_t clusters = 0;               // K' actually used (<= options.clusters)
  int max_pca = 0;                        // stride of basis and weights (max over n'_k)
  std::vector<int> pca_count;             // K': n'_k
  std::vector<float> means;               // K' x D
  std::vector<float> basis;               // K' x max_pca x D; rows >= n'_k are zero
  std::vector<std::uint32_t> assignment;  // P: cluster id
  std::vector<float> weights;             // P x max_pca; entries >= n'_{c(p)} are zero
};

struct Stats {
  double squared_error = 0;           // sum_p |x_p - x~_p|^2, in double from the float model
  double data_squared_norm = 0;       // sum_p |x_p|^2
  double relative_error = 0;          // squared_error / data_squared_norm (0 when the norm is 0)
  std::vector<double> cluster_error;  // K'
  std::vector<std::uint32_t> cluster_size;  // K'
  int iterations = 0;                       // Iterative passes kept (0 for Vq and Static)
  int reseeded = 0;                   // empty clusters re-seeded (Lloyd and kept Iterative passes)
  std::vector<double> error_history;  // total squared error after LBG, Static, each pass kept
                                      // and the adaptive allocation (when adaptive)
  double seconds = 0;
  double average_pca = 0;  // sum_p n'_{c(p)} / P
  // (point, cluster) scores the assignment steps computed, over P K' per step (1 for Full).
  double scored_fraction = 0;
  double lbg_seconds = 0;      // LBG (its Lloyd passes included)
  double iterate_seconds = 0;  // the iterative passes (reassignment and refits)
};

// Reports phases to the caller (from the calling thread): a short phase name ("lbg", "pca",
// "iterate", "adapt"), a step and its total (0 when unknown), and the current squared error.
using Progress = std::function<void(const char* phase, int step, int total, double error)>;

class CpcaShare;  // host/cpca/cpca_share.h

// Compresses P x D data. Preconditions (InputError("data", ...)): every value finite, D >= 1
// when P >= 1. Options validated first. P = 0 gives an empty model (K' = 0). With a share,
// every process of it calls compress with the same data and options and gets the same model and
// stats (seconds aside), byte for byte the model compress makes alone (host/cpca/cpca_share.h).
Model compress(const float* data, std::size_t points, std::size_t dims, const Options& options,
               Stats* stats = nullptr, const Progress& progress = {}, CpcaShare* share = nullptr);

// x~_p into out (D floats). Preconditions: p < model.points and array sizes matching the
// model's fields (InternalError otherwise).
void reconstruct(const Model& model, std::size_t p, float* out);

// Recomputes the statistics of a model against data from scratch (reconstruct() per point,
// errors in double). Used by tests and by `prt info` to check a file's stored figures. Fills
// the error, norm, size and average_pca fields; iterations, history and seconds stay 0.
// compress() computes its Stats with this same code, so the two agree exactly.
Stats evaluate(const Model& model, const float* data);

// Refits the listed clusters to `data` (P x D, the data the model was made from) for their
// current members: each gets the mean, n'_k PCA vectors and weights that compress() computes for
// those members (the same per-cluster PCA, in double), keeping n'_k. For fixed members that fit
// is the least-squares optimum among affine n'_k-subspaces, so no listed cluster's error rises
// except by float rounding of the stored model. Used after a pass that moves points between
// clusters (host/cpca/coherence.h). InternalError for a listed id >= K', an empty listed cluster
// or array sizes not matching the model. threads as Options::threads.
void refit_clusters(const float* data, Model& model, const std::vector<std::size_t>& clusters,
                    unsigned threads = 0);

// Storage of the model in floats (ids counted as one float each):
// K' D (means) + sum_k n'_k D (vectors) + P (ids) + sum_p n'_{c(p)} (weights).
double storage_floats(const Model& model);

}  // namespace prt::cpca
