// Clustered PCA (host/cpca/cpca.h; Sloan, Hall, Hart, Snyder 2003, section 4).
//
// The file in order: the scorer that assigns points to clusters (its GEMM in cpca_gemm.h);
// per-cluster mean, PCA and projection; LBG; the iterative passes; adaptive n'; the public
// functions.
//
// Determinism: every parallel loop splits its work into tasks fixed by the data (point chunks,
// clusters), each task writes only its own outputs, and sums over tasks are taken in task order
// afterwards. Nothing depends on the number of threads or on which thread runs a task.
//
// Shared between processes (host/cpca/cpca_share.h): the assignment steps (assign_points), the
// splits (lbg) and the per-cluster fits (fit_clusters, adapt) compute only this process's part,
// then take the others' results (share_points, share_members, share_clusters). Every result is
// computed by exactly the code and in exactly the order that computes it alone, and nothing is
// summed across processes, so the model does not depend on the process count either.
#include "host/cpca/cpca.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <queue>
#include <utility>

#include <Eigen/Dense>

#include "host/core/error.h"
#include "host/core/parallel.h"
#include "host/core/random.h"
#include "host/cpca/cpca_bound.h"
#include "host/cpca/cpca_eigen.h"
#include "host/cpca/cpca_gemm.h"
#include "host/cpca/cpca_neighbours.h"
#include "host/cpca/cpca_refit.h"
#include "host/cpca/cpca_share.h"

namespace prt::cpca {
namespace {

using detail::bound_features;
using detail::bound_terms;
using detail::GatherRows;
using detail::GemmRows;
using detail::gram;
using detail::Index;
using detail::make_rows;
using detail::multiply;
using detail::multiply_rows;
using detail::nearest_clusters;
using detail::orthonormal_basis;
using detail::padded_cols;
using detail::pair_terms;
using detail::RowMatD;
using detail::RowMatF;
using detail::score_lower_bound;
using detail::simd_kernel;
using detail::SimdKernel;
using detail::top_eigen;
using detail::unpack_row;
using detail::warm_pca;

// Points per task of the assignment step: a whole number of panels of both kernels (12 and 6
// rows). The scratch of one task is kAssignChunk x K (n'+1) floats of scores (2.5 MB at K = 256,
// n' = 8); its packed points (kAssignChunk x D floats, 660 KB at D = 625) stay in a 1 MB L2
// while the cluster rows stream past in 80 KB panels.
constexpr std::size_t kAssignChunk = 264;

// An assignment reuses cached scores (ScoreCache) when that leaves less than this fraction of
// a full pass's GEMM work: gathering and packing the points scored in full, and the second
// GEMM, cost a little beyond their share of the products.
constexpr double kIncrementalWork = 0.85;

// Members of one cluster scored together in the candidate search, against every group of
// clusters that holds a candidate of one of them: a whole number of panels of both kernels
// (12 and 6 points). Larger blocks touch more groups per point.
constexpr std::size_t kCandidateBlock = 12;

// Clusters on each cluster's list in the candidate search (Search::Candidates): itself and the
// clusters of the nearest means (host/cpca/cpca_neighbours.h), at least kCandidateClusters and
// at least one in kCandidateShare of the clusters; docs/cpca.md gives the measurements behind
// both.
constexpr std::size_t kCandidateClusters = 32;
constexpr std::size_t kCandidateShare = 8;
std::size_t candidate_list_length(std::size_t clusters) {
  return std::max(kCandidateClusters, (clusters + kCandidateShare - 1) / kCandidateShare);
}

// The rounding allowance of the candidate search's bound, relative to (|X| + |c_a| + |c_k|)^2:
// a float dot product of length D is within D 2^-24 |x||y| of its value; each score combines
// 2 + 2 sqrt(n) of them and each pair term up to (n + 2)^2, and q_ak is a float dot product of
// depth L = bound_terms(n) over terms of that size; doubled for safety. (The own cluster's
// score is estimated in double from f's float weights, well inside this.)
double candidate_tolerance(int n, std::size_t dims) {
  const double u = std::ldexp(1.0, -24);
  const double terms = 2.0 + 2.0 * std::sqrt(static_cast<double>(n)) + (n + 2.0) * (n + 2.0);
  return 2.0 * u * (static_cast<double>(dims) * terms + static_cast<double>(bound_terms(n)));
}

// Rows gathered at once when a cluster is processed in pieces (projection, covariance, split):
// 512 x D doubles is 2.5 MB at D = 625; large enough for Eigen's GEMM to run at full speed.
constexpr std::size_t kGatherRows = 512;

// Eigenvalues below this fraction of the largest give no PCA vector. In the m x m Gram matrix
// (formed in double, so lambda_i is known to ~1e-16 lambda_max) x_i = Y^T v_i / sqrt(lambda_i)
// would be mostly rounding for such a vector; either way it captures at most 1e-10 of the
// cluster's variance. The basis is completed with orthonormal directions instead (weight ~0),
// as the header promises.
constexpr double kRankTolerance = 1e-10;

// The candidate search refits a cluster from its previous vectors (warm_fit_cluster) only when
// both its member count m and the dimension D exceed this many per vector: otherwise the exact
// PCA, of the m x m Gram matrix (m^2 D) or the D x D scatter (m D^2), costs no more than the
// warm step (4 m D n), and it is exact.
constexpr std::size_t kWarmMembersPerVector = 4;

// Power iterations for the principal direction of a cluster being split. The split needs a
// direction of large spread, not an exact eigenvector: 8 steps from a random start leave a
// component of (lambda_2 / lambda_1)^8 along the second direction.
constexpr int kSplitPowerIterations = 8;
// Clusters up to this many floats (16 MB) are gathered once for the split's power iteration.
constexpr std::size_t kSplitGatherFloats = std::size_t{1} << 22;

// Lloyd passes over every point after LBG on a sample (Options::lbg_sample, sampled_lbg);
// docs/scale.md gives the measurements behind it.
constexpr int kSampledLbgFullPasses = 2;

// Upper bound on LBG rounds: each round at least doubles K' until the last one, so 64 rounds
// cover any size_t K; the bound only matters when clusters are dropped (duplicate points).
constexpr int kMaxLbgRounds = 128;

// Salt of the split directions' random starts (digits of pi), so that seed s here and seed s in
// another module give unrelated streams.
constexpr std::uint64_t kSplitSalt = 0x243f6a8885a308d3ULL;

// ---------------------------------------------------------------------------------------------
// Shared state of one compression

struct Data {
  const float* x = nullptr;
  std::size_t points = 0, dims = 0;
  unsigned threads = 1;
  const SimdKernel* kernel = nullptr;
  CpcaShare* share = nullptr;  // null: this process alone
  // The assignment's rows are (x - centre) * scale, centre the global mean, packed for the GEMM
  // a chunk at a time (make_rows), so that its float dot products see small norms (less
  // cancellation in |x|^2 - 2 x.c + |c|^2) and no second copy of the data is held. scale is
  // the power of two that brings the largest |x_j - centre_j| into [1, 2): exact, and it keeps
  // the float products clear of overflow and underflow for any finite data. Every score is
  // homogeneous of degree 2 in (x - centre, x0 - centre), so the argmin is the same. norms: those
  // rows' squared lengths (fill_norms).
  std::vector<float> centre;
  double scale = 1.0;
  std::vector<double> norms;
  // Per-worker buffers of the assignment, kept across passes (fresh multi-megabyte buffers
  // cost a page fault per 4 KB on every pass).
  struct Scratch {
    std::vector<float> scores, rows, h, own, sub, points;
    std::vector<double> theta, estimate, best_score;
    std::vector<std::uint32_t> list, key, sorted, best_id;
    std::vector<std::size_t> start;
    GemmRows packed, chunk;
  };
  mutable std::vector<Scratch> scratch;
  // Scores the assignment steps computed, and those a full search would have (Stats).
  mutable double scored = 0, full_scores = 0;
  const float* row(std::size_t p) const { return x + p * dims; }
};

// d.norms[p] = |(x_p - centre) * scale|^2 of the float rows the assignment packs, as make_rows
// computes it, a block of rows at a time (the packed rows themselves are not kept).
void fill_norms(Data& d) {
  constexpr std::size_t kBlock = 4096;
  d.norms.resize(d.points);
  for (std::size_t p0 = 0; p0 < d.points; p0 += kBlock)
    make_rows(d.kernel, true, d.row(p0), std::min(kBlock, d.points - p0), d.dims, d.centre.data(),
              d.norms.data() + p0, d.scale);
}

int rank_of(const Data& d) { return d.share ? d.share->rank() : 0; }
int ranks_of(const Data& d) { return d.share ? d.share->processes() : 1; }

// The points [first, last) whose chunks (kAssignChunk points each) process `rank` scores in a
// full assignment.
std::pair<std::size_t, std::size_t> point_block(const Data& d, int rank) {
  const std::size_t chunks = (d.points + kAssignChunk - 1) / kAssignChunk;
  const auto [c0, c1] = chunk_block(chunks, rank, ranks_of(d));
  return {std::min(d.points, c0 * kAssignChunk), std::min(d.points, c1 * kAssignChunk)};
}

// A model under construction. Cluster k has count[k] <= stride vectors; basis rows >= count[k]
// and weights >= count[c(p)] are zero.
struct Fit {
  std::size_t clusters = 0;
  int stride = 0;
  std::vector<std::uint32_t> assign;  // P
  std::vector<float> means;           // K x D
  std::vector<float> basis;           // K x stride x D
  std::vector<int> count;             // K
  std::vector<double> lambda;         // K x stride: D_i^2, the variance each vector captures
  std::vector<double> energy;         // K: sum_p |x_p - x_0|^2 (the error with no vectors)
  std::vector<float> weights;         // P x stride
  std::vector<double> error;          // K: squared error with count[k] vectors
  // The clusters in LBG's split-tree order (a child after its parent), which the candidate
  // search groups by; any permutation is correct, and a wrong-sized one counts as the identity.
  std::vector<std::uint32_t> layout;

  void resize_clusters(std::size_t k, std::size_t dims) {
    clusters = k;
    means.resize(k * dims);
    basis.resize(k * static_cast<std::size_t>(stride) * dims);
    count.resize(k);
    lambda.resize(k * static_cast<std::size_t>(stride));
    energy.resize(k);
    error.resize(k);
  }
  double total_error() const {
    double e = 0;
    for (double v : error) e += v;
    return e;
  }
};

// Points grouped by cluster, ascending within each (a stable counting sort).
struct Members {
  std::vector<std::size_t> start;  // K + 1
  std::vector<std::uint32_t> point;
  std::size_t size(std::size_t k) const { return start[k + 1] - start[k]; }
  const std::uint32_t* begin(std::size_t k) const { return point.data() + start[k]; }
};

Members group(const std::vector<std::uint32_t>& assign, std::size_t clusters) {
  Members m;
  m.start.assign(clusters + 1, 0);
  for (std::uint32_t k : assign) {
    PRT_CHECK(k < clusters);
    ++m.start[k + 1];
  }
  for (std::size_t k = 0; k < clusters; ++k) m.start[k + 1] += m.start[k];
  m.point.resize(assign.size());
  std::vector<std::size_t> fill(m.start.begin(), m.start.end() - 1);
  for (std::size_t p = 0; p < assign.size(); ++p)
    m.point[fill[assign[p]]++] = static_cast<std::uint32_t>(p);
  return m;
}

bool same_members(const Members& a, std::size_t ka, const Members& b, std::size_t kb) {
  return a.size(ka) == b.size(kb) && std::equal(a.begin(ka), a.begin(ka) + a.size(ka), b.begin(kb));
}

// Clusters in decreasing size (ties: lower id), so the largest tasks start first.
std::vector<std::size_t> by_size(const Members& m, std::vector<std::size_t> clusters) {
  std::stable_sort(clusters.begin(), clusters.end(),
                   [&](std::size_t a, std::size_t b) { return m.size(a) > m.size(b); });
  return clusters;
}

std::vector<std::size_t> all_clusters(std::size_t k) {
  std::vector<std::size_t> v(k);
  std::iota(v.begin(), v.end(), std::size_t{0});
  return v;
}

// Rows idx[0..m) of the data minus `mean`, in double (exact: the difference of two floats).
void gather_centred(const Data& d, const std::uint32_t* idx, std::size_t m, const float* mean,
                    RowMatD& y) {
  y.resize(static_cast<Index>(m), static_cast<Index>(d.dims));
  for (std::size_t r = 0; r < m; ++r) {
    const float* x = d.row(idx[r]);
    double* dst = y.data() + r * d.dims;
    for (std::size_t j = 0; j < d.dims; ++j)
      dst[j] = static_cast<double>(x[j]) - static_cast<double>(mean[j]);
  }
}

// Cluster mean in double, stored as float.
void cluster_mean(const Data& d, const std::uint32_t* idx, std::size_t m, float* out) {
  PRT_CHECK(m > 0);
  std::vector<double> acc(d.dims, 0.0);
  for (std::size_t r = 0; r < m; ++r) {
    const float* x = d.row(idx[r]);
    for (std::size_t j = 0; j < d.dims; ++j) acc[j] += x[j];
  }
  for (std::size_t j = 0; j < d.dims; ++j)
    out[j] = static_cast<float>(acc[j] / static_cast<double>(m));
}

// ---------------------------------------------------------------------------------------------
// Assignment: for every point the cluster whose affine subspace reconstructs it best,
//   |x - x0|^2 - sum_i ((x - x0).x_i)^2 = |x|^2 - 2 x.x0 + |x0|^2 - sum_i (x.x_i - x0.x_i)^2,
// with x, x0 taken relative to the global centre. The dot products come from one float GEMM
// per chunk against the stacked cluster rows; the combination is in double. Ties go to the
// lower cluster id. With n = 0 this is Lloyd's nearest-centroid step.

// Scores kept between assignments. For every point, the kDepth smallest (score, cluster) pairs
// under the model of the last assignment, in lexicographic order (ties: lower id), as an exact
// prefix: every cluster not listed has a larger pair. Rows of clusters flagged in `changed` have
// been replaced since. For an unchanged cluster the next assignment would compute bit for bit
// the same score (each GEMM element is one dot product in fixed order; the combination uses
// the same per-cluster constants), so only the changed clusters are scored again: the listed
// unchanged pairs stay the exact prefix among unchanged clusters up to the last of them, beta,
// and a changed cluster's pair joins the list if it is below beta. A point whose listed clusters
// all changed is scored against every cluster. The assignment is the one a full pass makes.
struct ScoreCache {
  static constexpr std::size_t kDepth = kScoreListDepth;
  std::size_t clusters = 0;          // K of the model the lists describe; 0: no lists
  std::vector<double> score;         // P x kDepth
  std::vector<std::uint32_t> id;     // P x kDepth
  std::vector<std::uint8_t> length;  // P
  std::vector<char> changed;         // K
};

// A sorted list of at most kDepth (score, cluster) pairs.
struct Top {
  double score[ScoreCache::kDepth];
  std::uint32_t id[ScoreCache::kDepth];
  std::size_t n = 0;
  static bool less(double s, std::uint32_t k, double t, std::uint32_t l) {
    return s < t || (s == t && k < l);
  }
  // Inserts (s, k) if it belongs among the kDepth smallest; the largest falls off when full.
  void offer(double s, std::uint32_t k) {
    if (n == ScoreCache::kDepth && !less(s, k, score[n - 1], id[n - 1])) return;
    std::size_t i = n == ScoreCache::kDepth ? n - 1 : n++;
    for (; i > 0 && less(s, k, score[i - 1], id[i - 1]); --i) {
      score[i] = score[i - 1];
      id[i] = id[i - 1];
    }
    score[i] = s;
    id[i] = k;
  }
};

class Scorer {
 public:
  // Scores against the clusters of f with n vectors each. With a cache that describes f's
  // cluster ids, only the clusters flagged changed are scored for most points.
  Scorer(const Data& d, const Fit& f, int n, const ScoreCache* cache = nullptr)
      : d_(d), f_(f), clusters_(f.clusters), n_(n), per_(static_cast<std::size_t>(n) + 1) {
    const std::size_t D = d.dims;
    std::vector<float>& rows = plain_;
    rows.assign(clusters_ * per_ * D, 0.0f);
    cc_.assign(clusters_, 0.0);
    cb_.assign(clusters_ * static_cast<std::size_t>(n), 0.0);
    for (std::size_t k = 0; k < clusters_; ++k) {
      float* c = rows.data() + k * per_ * D;
      for (std::size_t j = 0; j < D; ++j)
        c[j] = static_cast<float>(
            (static_cast<double>(f.means[k * D + j]) - static_cast<double>(d.centre[j])) * d.scale);
      double cc = 0;
      for (std::size_t j = 0; j < D; ++j) cc += static_cast<double>(c[j]) * c[j];
      cc_[k] = cc;
      const int vectors = std::min(f.count[k], n);
      for (int i = 0; i < vectors; ++i) {
        const float* b = f.basis.data() + (k * static_cast<std::size_t>(f.stride) + i) * D;
        float* dst = c + (static_cast<std::size_t>(i) + 1) * D;
        double cb = 0;
        for (std::size_t j = 0; j < D; ++j) {
          dst[j] = b[j];
          cb += static_cast<double>(c[j]) * b[j];
        }
        cb_[k * static_cast<std::size_t>(n) + i] = cb;
      }
    }
    all_ = make_rows(d.kernel, false, rows.data(), clusters_ * per_, D, nullptr, nullptr);
    if (cache && cache->clusters == clusters_ && cache->changed.size() == clusters_) {
      for (std::size_t k = 0; k < clusters_; ++k)
        if (cache->changed[k]) changed_.push_back(static_cast<std::uint32_t>(k));
      // GEMM work relative to a full pass: the changed clusters for every point, plus every
      // cluster for the points none of whose listed clusters survived (this process's points).
      std::size_t exhausted = 0;
      const std::size_t T = ScoreCache::kDepth;
      const auto [first, last] = point_block(d, rank_of(d));
      for (std::size_t p = first; p < last; ++p) {
        bool any = false;
        for (std::size_t i = 0; i < cache->length[p] && !any; ++i)
          any = !cache->changed[cache->id[p * T + i]];
        exhausted += any ? 0 : 1;
      }
      const double work = static_cast<double>(changed_.size()) / static_cast<double>(clusters_) +
                          static_cast<double>(exhausted) /
                              static_cast<double>(std::max<std::size_t>(1, last - first));
      incremental_ = work < kIncrementalWork;
      if (incremental_) {
        std::vector<float> sub(changed_.size() * per_ * D);
        for (std::size_t j = 0; j < changed_.size(); ++j)
          std::copy_n(rows.data() + changed_[j] * per_ * D, per_ * D, sub.data() + j * per_ * D);
        changed_rows_ =
            make_rows(d.kernel, false, sub.data(), changed_.size() * per_, D, nullptr, nullptr);
      }
    }
  }

  // best[p] and error[p] (the estimate of |x_p - x~_p|^2, clamped at 0) for every point of this
  // process's block (point_block; every point alone), 0 elsewhere. With a cache, its lists are
  // read (when the constructor accepted them) and rewritten for f, for the same points.
  void assign(std::vector<std::uint32_t>& best, std::vector<double>& error,
              ScoreCache* cache = nullptr) const {
    const std::size_t P = d_.points, T = ScoreCache::kDepth;
    best.assign(P, 0);
    error.assign(P, 0.0);
    if (cache && !incremental_) {
      cache->score.resize(P * T);
      cache->id.resize(P * T);
      cache->length.assign(P, 0);
    }
    const std::size_t chunks = (P + kAssignChunk - 1) / kAssignChunk;
    const std::pair<std::size_t, std::size_t> block =
        chunk_block(chunks, rank_of(d_), ranks_of(d_));
    if (d_.scratch.size() < d_.threads) d_.scratch.resize(d_.threads);
    parallel_for(
        block.second - block.first,
        [&](std::size_t task, unsigned worker) {
          const std::size_t chunk = block.first + task;
          Data::Scratch& s = d_.scratch[worker];
          const std::size_t p0 = chunk * kAssignChunk, n = std::min(kAssignChunk, P - p0);
          s.chunk = make_rows(d_.kernel, true, d_.row(p0), n, d_.dims, d_.centre.data(), nullptr,
                              d_.scale);
          const std::size_t rows = (n + s.chunk.r - 1) / s.chunk.r * s.chunk.r;
          std::vector<std::size_t> full;  // chunk rows scored against every cluster
          if (incremental_) {
            const std::size_t ldc = padded_cols(changed_rows_);
            s.scores.resize(rows * ldc);
            multiply(d_.kernel, s.chunk, 0, n, changed_rows_, s.scores.data(), ldc);
            for (std::size_t r = 0; r < n; ++r) {
              const std::size_t p = p0 + r;
              Top top;
              for (std::size_t i = 0; i < cache->length[p]; ++i) {
                const std::uint32_t k = cache->id[p * T + i];
                if (!cache->changed[k]) top.offer(cache->score[p * T + i], k);
              }
              if (top.n == 0) {
                full.push_back(r);
                continue;
              }
              const double beta = top.score[top.n - 1];
              const std::uint32_t beta_id = top.id[top.n - 1];
              for (std::size_t j = 0; j < changed_.size(); ++j) {
                const std::uint32_t k = changed_[j];
                const double e = score(s.scores.data() + r * ldc + j * per_, k, d_.norms[p]);
                if (Top::less(e, k, beta, beta_id)) top.offer(e, k);
              }
              finish(top, p, best, error, cache);
            }
          } else {
            for (std::size_t r = 0; r < n; ++r) full.push_back(r);
          }
          if (full.empty()) return;
          // Score the rows in `full` against every cluster: in place for a whole chunk, else from
          // a packed copy of just those rows.
          const std::size_t ldc = padded_cols(all_);
          const GemmRows* a = &s.chunk;
          std::size_t a0 = 0, count = n;
          if (incremental_) {
            s.rows.resize(full.size() * d_.dims);
            for (std::size_t i = 0; i < full.size(); ++i)
              unpack_row(s.chunk, full[i], s.rows.data() + i * d_.dims);
            s.packed =
                make_rows(d_.kernel, true, s.rows.data(), full.size(), d_.dims, nullptr, nullptr);
            a = &s.packed;
            a0 = 0;
            count = full.size();
          }
          s.scores.resize((count + a->r - 1) / a->r * a->r * ldc);
          multiply(d_.kernel, *a, a0, count, all_, s.scores.data(), ldc);
          for (std::size_t i = 0; i < full.size(); ++i) {
            const std::size_t p = p0 + full[i];
            const float* row = s.scores.data() + (incremental_ ? i : full[i]) * ldc;
            Top top;
            // Ids rise through the scan, so a pair ties the list's last one only with a larger id:
            // below the last score is the whole test.
            double worst = std::numeric_limits<double>::infinity();
            for (std::size_t k = 0; k < clusters_; ++k) {
              const double e = score(row + k * per_, static_cast<std::uint32_t>(k), d_.norms[p]);
              if (!(e < worst)) continue;
              top.offer(e, static_cast<std::uint32_t>(k));
              if (top.n == T) worst = top.score[T - 1];
            }
            finish(top, p, best, error, cache);
          }
        },
        d_.threads);
    if (cache) {
      cache->clusters = clusters_;
      cache->changed.assign(clusters_, 0);
    }
  }

  // The assignment assign() makes, scoring each point only against its own cluster (its
  // current one, c(p) in f) and the clusters the bound of cpca_bound.h cannot exclude. A
  // cluster k is skipped only when its lower bound exceeds the point's score in its own
  // cluster by more than the rounding allowance, so k can neither beat nor tie the best. Each
  // score computed is the same GEMM element and combination as in assign(), so best and error
  // are the same bit for bit (with the SIMD kernels; Eigen's GEMM may block sums differently).
  // mem: f's members. Only the clusters a with owner[a] == this process's rank are searched
  // (their members' best and error set, the others' 0); an empty owner searches all. Adds to
  // *scored the (point, cluster) scores computed.
  //
  // Per cluster a (one task): the pair terms theta_ak from a's rows against every cluster's;
  // each member's weights and residual in a, from f (in double, so only an estimate of the
  // score the GEMM gives, within the allowance); the quadratics q_ak for every member and k
  // as one small float GEMM of the members' phi(w) against theta; the candidates; then the
  // members, ordered by their nearest other cluster so that neighbours in the order share most
  // candidates, in blocks scored against the union of the block's candidates and a.
  void assign_candidates(const Members& mem, const std::vector<int>& owner,
                         std::vector<std::uint32_t>& best, std::vector<double>& error,
                         std::uint64_t* scored) const {
    const std::size_t P = d_.points, D = d_.dims, K = clusters_, L = bound_terms(n_);
    const std::size_t m = static_cast<std::size_t>(n_), stride = static_cast<std::size_t>(f_.stride);
    best.assign(P, 0);
    error.assign(P, 0.0);
    std::vector<double> radius(K);
    for (std::size_t k = 0; k < K; ++k) radius[k] = std::sqrt(cc_[k]);
    const double kappa = candidate_tolerance(n_, D), scale2 = d_.scale * d_.scale;
    std::vector<std::uint64_t> task_scored(K, 0);
    // The clusters in groups of whole panels: `per_group` consecutive clusters of the layout
    // order (f.layout: LBG's split tree, so that a group holds related clusters) per group,
    // each group zero padded to a multiple of the panel height.
    const std::size_t panel = all_.r, per_group = std::max<std::size_t>(1, panel / per_);
    const std::size_t groups = (K + per_group - 1) / per_group;
    const std::size_t group_rows = (per_group * per_ + panel - 1) / panel * panel;
    std::vector<std::uint32_t> layout = f_.layout;
    if (layout.size() != K) {
      layout.resize(K);
      std::iota(layout.begin(), layout.end(), 0u);
    }
    std::vector<std::uint32_t> group_of(K), slot_of(K);
    std::vector<float> grouped_plain(groups * group_rows * D, 0.0f);
    for (std::size_t i = 0; i < K; ++i) {
      const std::uint32_t k = layout[i];
      group_of[k] = static_cast<std::uint32_t>(i / per_group);
      slot_of[k] = static_cast<std::uint32_t>(i % per_group);
      std::copy_n(plain_.data() + k * per_ * D, per_ * D,
                  grouped_plain.data() + ((i / per_group) * group_rows + slot_of[k] * per_) * D);
    }
    const GemmRows grouped = make_rows(d_.kernel, false, grouped_plain.data(), groups * group_rows,
                                       D, nullptr, nullptr);
    for_clusters(mem, owner, [&](std::size_t a, Data::Scratch& s) {
      const std::size_t size = mem.size(a);
      const std::uint32_t* idx = mem.begin(a);
      const float* own_rows = plain_.data() + a * per_ * D;
      const float* mean = f_.means.data() + a * D;
      const int vectors = std::min(f_.count[a], n_);
      // theta_ak for every k, from a's rows against every cluster's.
      const GemmRows own_left = make_rows(d_.kernel, true, own_rows, per_, D, nullptr, nullptr);
      const std::size_t ldh = padded_cols(all_);
      s.h.resize((per_ + own_left.r - 1) / own_left.r * own_left.r * ldh);
      multiply(d_.kernel, own_left, 0, per_, all_, s.h.data(), ldh);
      s.theta.resize(K * L);
      pair_terms(s.h.data(), ldh, K, n_, a, cc_.data(), cb_.data(), s.theta.data());
      s.sub.resize(K * L);
      std::copy(s.theta.begin(), s.theta.end(), s.sub.begin());  // as float
      const GemmRows theta = make_rows(d_.kernel, false, s.sub.data(), K, L, nullptr, nullptr);
      // Each member's estimated score in a and phi(w), in the GEMM's coordinates.
      s.estimate.resize(size);
      s.rows.resize(size * L);
      std::vector<double> w(m), phi(L);
      for (std::size_t i = 0; i < size; ++i) {
        const std::size_t p = idx[i];
        const float* x = d_.row(p);
        double yy = 0;
        for (std::size_t j = 0; j < D; ++j) {
          const double y = static_cast<double>(x[j]) - static_cast<double>(mean[j]);
          yy += y * y;
        }
        std::fill(w.begin(), w.end(), 0.0);
        for (int j = 0; j < vectors; ++j) {
          w[static_cast<std::size_t>(j)] =
              static_cast<double>(f_.weights[p * stride + static_cast<std::size_t>(j)]);
          yy -= w[static_cast<std::size_t>(j)] * w[static_cast<std::size_t>(j)];
          w[static_cast<std::size_t>(j)] *= d_.scale;
        }
        s.estimate[i] = std::max(yy, 0.0) * scale2;
        bound_features(w.data(), n_, phi.data());
        for (std::size_t l = 0; l < L; ++l) s.rows[i * L + l] = static_cast<float>(phi[l]);
      }
      const GemmRows features =
          make_rows(d_.kernel, true, s.rows.data(), size, L, nullptr, nullptr);
      const std::size_t ldq = padded_cols(theta);
      s.own.resize((size + features.r - 1) / features.r * features.r * ldq);
      multiply(d_.kernel, features, 0, size, theta, s.own.data(), ldq);
      // Candidates of each member (CSR), and its nearest other cluster by q.
      s.start.assign(size + 1, 0);
      s.list.clear();
      s.key.resize(size);
      for (std::size_t i = 0; i < size; ++i) {
        const std::size_t p = idx[i];
        const double sa = s.estimate[i], nx = std::sqrt(d_.norms[p]) + radius[a];
        const float* q = s.own.data() + i * ldq;
        const double allowance = kappa * nx * nx;
        const double limit = sa + allowance;
        std::uint32_t nearest = static_cast<std::uint32_t>(a);
        float nearest_q = std::numeric_limits<float>::infinity();
        for (std::size_t k = 0; k < K; ++k) {
          if (k == a) continue;
          const double r = nx + radius[k];
          if (score_lower_bound(q[k], sa, kappa * r * r) <= limit) {
            s.list.push_back(static_cast<std::uint32_t>(k));
            if (q[k] < nearest_q) {
              nearest_q = q[k];
              nearest = static_cast<std::uint32_t>(k);
            }
          }
        }
        s.start[i + 1] = s.list.size();
        s.key[i] = nearest;
      }
      // Members in the layout order of their nearest other cluster, then by index.
      s.sorted.resize(size);
      std::iota(s.sorted.begin(), s.sorted.end(), 0u);
      std::stable_sort(s.sorted.begin(), s.sorted.end(), [&](std::uint32_t x, std::uint32_t y) {
        return group_of[s.key[x]] < group_of[s.key[y]];
      });
      std::vector<char> flag(groups);
      std::uint64_t count = 0;
      const std::size_t block = kCandidateBlock;
      for (std::size_t b0 = 0; b0 < size; b0 += block) {
        const std::size_t rows = std::min(block, size - b0);
        std::fill(flag.begin(), flag.end(), 0);
        flag[group_of[a]] = 1;
        for (std::size_t i = b0; i < b0 + rows; ++i) {
          const std::uint32_t r = s.sorted[i];
          for (std::size_t j = s.start[r]; j < s.start[r + 1]; ++j) flag[group_of[s.list[j]]] = 1;
        }
        s.points.resize(rows * D);
        for (std::size_t i = 0; i < rows; ++i)
          std::copy_n(d_.row(idx[s.sorted[b0 + i]]), D, s.points.data() + i * D);
        s.packed = make_rows(d_.kernel, true, s.points.data(), rows, D, d_.centre.data(), nullptr,
                             d_.scale);
        s.scores.resize((rows + s.packed.r - 1) / s.packed.r * s.packed.r * group_rows);
        s.best_score.assign(rows, std::numeric_limits<double>::infinity());
        s.best_id.assign(rows, 0);
        for (std::size_t g = 0; g < groups; ++g) {
          if (!flag[g]) continue;
          multiply_rows(d_.kernel, s.packed, 0, rows, grouped, g * group_rows, group_rows,
                        s.scores.data(), group_rows);
          const std::size_t live = std::min(per_group, K - g * per_group);
          count += rows * live;
          for (std::size_t i = 0; i < rows; ++i) {
            const std::size_t p = idx[s.sorted[b0 + i]];
            for (std::size_t slot = 0; slot < live; ++slot) {
              const std::uint32_t k = layout[g * per_group + slot];
              const double sk =
                  score(s.scores.data() + i * group_rows + slot * per_, k, d_.norms[p]);
              if (Top::less(sk, k, s.best_score[i], s.best_id[i])) {
                s.best_score[i] = sk;
                s.best_id[i] = k;
              }
            }
          }
        }
        for (std::size_t i = 0; i < rows; ++i) {
          const std::size_t p = idx[s.sorted[b0 + i]];
          best[p] = s.best_id[i];
          error[p] = std::max(s.best_score[i], 0.0);
        }
      }
      task_scored[a] = count;
    });
    if (scored)
      for (std::uint64_t c : task_scored) *scored += c;
  }

  // The candidate search's assignment: each point of cluster a (a's members in mem) scored
  // only against a's list, lists[a * per_list ..] (a itself first, host/cpca/cpca_neighbours.h),
  // with the same GEMM elements and combination as assign(); the best of the list, ties to the
  // lower id. The own cluster is listed, so no point's score rises. Adds to *scored the
  // (point, cluster) scores computed.
  void assign_listed(const Members& mem, const std::vector<int>& owner,
                     const std::vector<std::uint32_t>& lists, std::size_t per_list,
                     std::vector<std::uint32_t>& best, std::vector<double>& error,
                     std::uint64_t* scored) const {
    const std::size_t P = d_.points, D = d_.dims, K = clusters_;
    PRT_CHECK(lists.size() == K * per_list);
    best.assign(P, 0);
    error.assign(P, 0.0);
    std::vector<std::uint64_t> task_scored(K, 0);
    for_clusters(mem, owner, [&](std::size_t a, Data::Scratch& s) {
      const std::size_t size = mem.size(a);
      const std::uint32_t* list = lists.data() + a * per_list;
      PRT_CHECK(list[0] == a);
      s.sub.resize(per_list * per_ * D);
      for (std::size_t j = 0; j < per_list; ++j)
        std::copy_n(plain_.data() + list[j] * per_ * D, per_ * D, s.sub.data() + j * per_ * D);
      const GemmRows rows_b =
          make_rows(d_.kernel, false, s.sub.data(), per_list * per_, D, nullptr, nullptr);
      const std::size_t ldc = padded_cols(rows_b);
      const std::uint32_t* idx = mem.begin(a);
      for (std::size_t b0 = 0; b0 < size; b0 += kAssignChunk) {
        const std::size_t rows = std::min(kAssignChunk, size - b0);
        s.points.resize(rows * D);
        for (std::size_t i = 0; i < rows; ++i)
          std::copy_n(d_.row(idx[b0 + i]), D, s.points.data() + i * D);
        s.packed = make_rows(d_.kernel, true, s.points.data(), rows, D, d_.centre.data(), nullptr,
                             d_.scale);
        s.scores.resize((rows + s.packed.r - 1) / s.packed.r * s.packed.r * ldc);
        multiply(d_.kernel, s.packed, 0, rows, rows_b, s.scores.data(), ldc);
        for (std::size_t i = 0; i < rows; ++i) {
          const std::size_t p = idx[b0 + i];
          double best_score = std::numeric_limits<double>::infinity();
          std::uint32_t best_id = 0;
          for (std::size_t j = 0; j < per_list; ++j) {
            const double e = score(s.scores.data() + i * ldc + j * per_, list[j], d_.norms[p]);
            if (Top::less(e, list[j], best_score, best_id)) {
              best_score = e;
              best_id = list[j];
            }
          }
          best[p] = best_id;
          error[p] = std::max(best_score, 0.0);
        }
      }
      task_scored[a] = size * per_list;
    });
    if (scored)
      for (std::uint64_t c : task_scored) *scored += c;
  }

 private:
  // fn(a, scratch) for every non-empty cluster a of mem that this process owns (owner[a] is its
  // rank; every cluster when owner is empty), in parallel, largest first; scratch is the running
  // worker's.
  template <class Fn>
  void for_clusters(const Members& mem, const std::vector<int>& owner, Fn&& fn) const {
    std::vector<std::size_t> order = by_size(mem, all_clusters(clusters_));
    if (!owner.empty())
      std::erase_if(order, [&](std::size_t a) { return owner[a] != rank_of(d_); });
    if (d_.scratch.size() < d_.threads) d_.scratch.resize(d_.threads);
    parallel_for(
        order.size(),
        [&](std::size_t t, unsigned worker) {
          if (mem.size(order[t]) > 0) fn(order[t], d_.scratch[worker]);
        },
        d_.threads);
  }

  // |x - x0|^2 - sum_i ((x - x0).x_i)^2 from the dot products v of one cluster's rows.
  double score(const float* v, std::uint32_t k, double norm) const {
    double e = norm + cc_[k] - 2.0 * static_cast<double>(v[0]);
    const double* cb = cb_.data() + static_cast<std::size_t>(k) * static_cast<std::size_t>(n_);
    for (int i = 0; i < n_; ++i) {
      const double w = static_cast<double>(v[i + 1]) - cb[i];
      e -= w * w;
    }
    return e;
  }
  void finish(const Top& top, std::size_t p, std::vector<std::uint32_t>& best,
              std::vector<double>& error, ScoreCache* cache) const {
    best[p] = top.id[0];
    error[p] = std::max(top.score[0], 0.0);
    if (!cache) return;
    const std::size_t T = ScoreCache::kDepth;
    std::copy_n(top.score, top.n, cache->score.data() + p * T);
    std::copy_n(top.id, top.n, cache->id.data() + p * T);
    cache->length[p] = static_cast<std::uint8_t>(top.n);
  }

  const Data& d_;
  const Fit& f_;
  std::size_t clusters_;
  int n_;
  std::size_t per_;              // rows per cluster: mean, then n vectors
  std::vector<float> plain_;     // every cluster's rows, row-major (clusters_ x per_ x D)
  std::vector<double> cc_, cb_;  // |x0 - centre|^2 and (x0 - centre).x_i per cluster
  GemmRows all_;                 // every cluster's rows
  bool incremental_ = false;
  std::vector<std::uint32_t> changed_;  // incremental: the clusters to score again
  GemmRows changed_rows_;               // and their rows
};

// Shared: each cluster's owner process for one step whose tasks are clusters (cluster_owners
// of cost(k) over the listed clusters, indexed by cluster id; -1 for clusters not listed).
// Empty alone.
template <class Cost>
std::vector<int> owners_of(const Data& d, std::size_t clusters,
                           const std::vector<std::size_t>& list, Cost&& cost) {
  if (!d.share) return {};
  std::vector<double> c(list.size());
  for (std::size_t i = 0; i < list.size(); ++i) c[i] = cost(list[i]);
  const std::vector<int> by_task = cluster_owners(c, ranks_of(d));
  std::vector<int> owner(clusters, -1);
  for (std::size_t i = 0; i < list.size(); ++i) owner[list[i]] = by_task[i];
  return owner;
}

bool mine(const Data& d, const std::vector<int>& owner, std::size_t k) {
  return owner.empty() || owner[k] == rank_of(d);
}

// Shared: every process's block of a full assignment (point_block) into best and error.
void share_points(const Data& d, std::vector<std::uint32_t>& best, std::vector<double>& error) {
  if (!d.share) return;
  const int me = rank_of(d);
  const auto [first, last] = point_block(d, me);
  Packer out;
  out.put(best.data() + first, last - first);
  out.put(error.data() + first, last - first);
  const std::vector<Bytes> all = d.share->all_gather(out.bytes());
  for (int r = 0; r < ranks_of(d); ++r) {
    if (r == me) continue;
    const auto [b, e] = point_block(d, r);
    Unpacker in(all[static_cast<std::size_t>(r)]);
    in.get(best.data() + b, e - b);
    in.get(error.data() + b, e - b);
    PRT_CHECK(in.done());
  }
}

// Shared: the entries of every cluster's members (mem) in each of `arrays` (indexed by vertex)
// from the cluster's owner, and the sum of every process's `scored`.
template <class... Arrays>
void share_members(const Data& d, const Members& mem, const std::vector<int>& owner,
                   std::uint64_t& scored, Arrays&... arrays) {
  if (!d.share) return;
  const int me = rank_of(d);
  Packer out;
  out.put(scored);
  for (std::size_t k = 0; k < owner.size(); ++k) {
    if (owner[k] != me) continue;
    for (const std::uint32_t* p = mem.begin(k); p != mem.begin(k) + mem.size(k); ++p)
      (out.put(arrays[*p]), ...);
  }
  const std::vector<Bytes> all = d.share->all_gather(out.bytes());
  for (int r = 0; r < ranks_of(d); ++r) {
    if (r == me) continue;
    Unpacker in(all[static_cast<std::size_t>(r)]);
    scored += in.get<std::uint64_t>();
    for (std::size_t k = 0; k < owner.size(); ++k) {
      if (owner[k] != r) continue;
      for (const std::uint32_t* p = mem.begin(k); p != mem.begin(k) + mem.size(k); ++p)
        (in.get(&arrays[*p], 1), ...);
    }
    PRT_CHECK(in.done());
  }
}

// One assignment step against f with n vectors per cluster (mem: f's members), by `search`.
// The full search reads and rewrites the score cache; the others leave it unused. With n = 0
// (LBG's Lloyd passes) every search is the full one, and so is the candidate search when its
// lists would hold every cluster.
// Counts the scores computed in d.scored and those of a full search in d.full_scores. Shared:
// each process computes its part, then every process holds every point's best and error.
void assign_points(const Data& d, const Fit& f, const Members& mem, int n, Search search,
                   ScoreCache& cache, std::vector<std::uint32_t>& best,
                   std::vector<double>& error) {
  const double full = static_cast<double>(d.points) * static_cast<double>(f.clusters);
  d.full_scores += full;
  const std::size_t listed = candidate_list_length(f.clusters);
  if (search == Search::Candidates && n > 0 && f.clusters > listed) {
    std::uint64_t scored = 0;
    const std::vector<std::uint32_t> lists =
        nearest_clusters(f.means.data(), f.clusters, d.dims, listed, d.threads);
    const std::vector<int> owner =
        owners_of(d, f.clusters, all_clusters(f.clusters),
                  [&](std::size_t k) { return static_cast<double>(mem.size(k)); });
    Scorer(d, f, n).assign_listed(mem, owner, lists, listed, best, error, &scored);
    share_members(d, mem, owner, scored, best, error);
    d.scored += static_cast<double>(scored);
    cache.clusters = 0;
    cache.changed.assign(f.clusters, 0);
  } else if (search == Search::ExactBound && n > 0) {
    std::uint64_t scored = 0;
    const std::vector<int> owner =
        owners_of(d, f.clusters, all_clusters(f.clusters),
                  [&](std::size_t k) { return static_cast<double>(mem.size(k)); });
    Scorer(d, f, n).assign_candidates(mem, owner, best, error, &scored);
    share_members(d, mem, owner, scored, best, error);
    d.scored += static_cast<double>(scored);
    cache.clusters = 0;  // describes nothing; the caller's flags land in an unused list
    cache.changed.assign(f.clusters, 0);
  } else {
    Scorer(d, f, n, &cache).assign(best, error, &cache);
    share_points(d, best, error);
    d.scored += full;
  }
}

// Re-seeds empty clusters: each takes the point of largest error (ties: lowest index) whose own
// cluster keeps at least one point; that point's error becomes 0. An empty cluster that no point
// can improve (every point exact, or alone in its cluster) is removed and the ids above it move
// down. Returns the number re-seeded; kept[new id] = old id.
int reseed_empty(std::vector<std::uint32_t>& assign, std::vector<double>& error,
                 std::size_t clusters, std::vector<std::uint32_t>& kept) {
  std::vector<std::size_t> counts(clusters, 0);
  for (std::uint32_t k : assign) ++counts[k];
  std::vector<std::size_t> empty;
  for (std::size_t k = 0; k < clusters; ++k)
    if (counts[k] == 0) empty.push_back(k);
  kept.resize(clusters);
  std::iota(kept.begin(), kept.end(), 0u);
  if (empty.empty()) return 0;

  std::vector<std::uint32_t> order;
  for (std::size_t p = 0; p < assign.size(); ++p)
    if (error[p] > 0) order.push_back(static_cast<std::uint32_t>(p));
  std::sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) {
    return error[a] != error[b] ? error[a] > error[b] : a < b;
  });
  int reseeded = 0;
  std::size_t next = 0;
  std::vector<bool> dropped(clusters, false);
  bool any_dropped = false;
  for (std::size_t e : empty) {
    // Counts only fall, so a candidate skipped once stays unusable.
    while (next < order.size() && counts[assign[order[next]]] <= 1) ++next;
    if (next == order.size()) {
      dropped[e] = any_dropped = true;
      continue;
    }
    const std::uint32_t p = order[next++];
    --counts[assign[p]];
    assign[p] = static_cast<std::uint32_t>(e);
    counts[e] = 1;
    error[p] = 0;
    ++reseeded;
  }
  if (any_dropped) {
    std::vector<std::uint32_t> renumber(clusters, 0);
    kept.clear();
    for (std::size_t k = 0; k < clusters; ++k) {
      if (dropped[k]) continue;
      renumber[k] = static_cast<std::uint32_t>(kept.size());
      kept.push_back(static_cast<std::uint32_t>(k));
    }
    for (std::uint32_t& k : assign) k = renumber[k];
  }
  return reseeded;
}

// ---------------------------------------------------------------------------------------------
// Per-cluster PCA

// Mean, energy and n PCA vectors (with their lambda) of cluster k; sets count[k] = n.
// m < D: eigenvectors v_i of the m x m Gram matrix G = Y Y^T give x_i = Y^T v_i / sqrt(lambda_i)
// (cost m^2 D + O(m^3)). m >= D: eigenvectors of the D x D scatter matrix Y^T Y (m D^2 + O(D^3)).
// Both in double: the Gram matrix squares the condition number, and double keeps lambda to
// ~1e-16 of the largest, so the vectors that matter are exact to float precision.
//
// In the Gram case the cluster's centred points are left in *y (one gather serves mean, Gram
// matrix and projection); otherwise *y is emptied.
void pca_cluster(const Data& d, Fit& f, const Members& mem, std::size_t k, int n, RowMatD& y) {
  const std::size_t D = d.dims, m = mem.size(k);
  float* mean = f.means.data() + k * D;
  y.resize(0, 0);
  if (m < D) {
    // Gather raw, take the mean (summed in member order, as cluster_mean does), centre.
    PRT_CHECK(m > 0);
    y.resize(static_cast<Index>(m), static_cast<Index>(D));
    std::vector<double> acc(D, 0.0);
    for (std::size_t r = 0; r < m; ++r) {
      const float* x = d.row(mem.begin(k)[r]);
      double* dst = y.data() + r * D;
      for (std::size_t j = 0; j < D; ++j) {
        dst[j] = x[j];
        acc[j] += x[j];
      }
    }
    for (std::size_t j = 0; j < D; ++j)
      mean[j] = static_cast<float>(acc[j] / static_cast<double>(m));
    for (std::size_t r = 0; r < m; ++r) {
      double* dst = y.data() + r * D;
      for (std::size_t j = 0; j < D; ++j) dst[j] -= static_cast<double>(mean[j]);
    }
  } else {
    cluster_mean(d, mem.begin(k), m, mean);
  }
  const std::size_t stride = static_cast<std::size_t>(f.stride);
  float* basis = f.basis.data() + k * stride * D;
  double* lambda = f.lambda.data() + k * stride;
  std::fill(basis, basis + stride * D, 0.0f);
  std::fill(lambda, lambda + stride, 0.0);
  f.count[k] = n;

  Eigen::MatrixXd q;
  Eigen::VectorXd lam;
  double energy = 0;
  if (m < D) {
    Eigen::MatrixXd g;
    gram(y, g);
    energy = g.diagonal().sum();
    if (n == 0) {
      f.energy[k] = energy;
      return;
    }
    Eigen::VectorXd values;
    Eigen::MatrixXd v;
    top_eigen(g, n, kRankTolerance, values, v);
    Eigen::MatrixXd candidates = y.transpose() * v;
    for (Index i = 0; i < values.size(); ++i) candidates.col(i) /= std::sqrt(values(i));
    q = orthonormal_basis(candidates, values, n, D, lam);
  } else {
    Eigen::MatrixXd scatter = Eigen::MatrixXd::Zero(static_cast<Index>(D), static_cast<Index>(D));
    RowMatD piece;
    for (std::size_t r0 = 0; r0 < m; r0 += kGatherRows) {
      gather_centred(d, mem.begin(k) + r0, std::min(kGatherRows, m - r0), mean, piece);
      scatter.selfadjointView<Eigen::Lower>().rankUpdate(piece.transpose());
    }
    energy = scatter.diagonal().sum();
    if (n == 0) {
      f.energy[k] = energy;
      return;
    }
    Eigen::VectorXd values;
    Eigen::MatrixXd v;
    top_eigen(scatter, n, kRankTolerance, values, v);
    q = orthonormal_basis(v, values, n, D, lam);
  }
  f.energy[k] = energy;
  for (int i = 0; i < n; ++i) {
    lambda[i] = lam(i);
    for (std::size_t j = 0; j < D; ++j)
      basis[static_cast<std::size_t>(i) * D + j] = static_cast<float>(q(static_cast<Index>(j), i));
  }
}

// Weights w_p^i = x_i . (x_p - x_0) (in double, stored as float) of cluster k's points for its
// count[k] vectors, and the cluster's squared error |x_p - x_0 - sum_i w_p^i x_i|^2 from those
// float weights and the float model. `all` (when not empty) holds the cluster's points centred
// on its mean, as pca_cluster leaves them; otherwise they are gathered in pieces.
void project_cluster(const Data& d, Fit& f, const Members& mem, std::size_t k,
                     const RowMatD& all = RowMatD()) {
  const std::size_t D = d.dims, m = mem.size(k), stride = static_cast<std::size_t>(f.stride);
  const int n = f.count[k];
  const float* mean = f.means.data() + k * D;
  const std::uint32_t* idx = mem.begin(k);
  RowMatD b(n, static_cast<Index>(D));
  for (int i = 0; i < n; ++i)
    for (std::size_t j = 0; j < D; ++j)
      b(i, static_cast<Index>(j)) = f.basis[(k * stride + static_cast<std::size_t>(i)) * D + j];
  double error = 0;
  RowMatD piece, w, residual;
  const bool gathered = all.rows() == static_cast<Index>(m) && m > 0;
  const std::size_t step = gathered ? m : kGatherRows;
  for (std::size_t r0 = 0; r0 < m; r0 += step) {
    const std::size_t rows = std::min(step, m - r0);
    if (!gathered) gather_centred(d, idx + r0, rows, mean, piece);
    const RowMatD& y = gathered ? all : piece;
    if (n == 0) {
      error += y.squaredNorm();
      for (std::size_t r = 0; r < rows; ++r)
        std::fill_n(f.weights.data() + idx[r0 + r] * stride, stride, 0.0f);
      continue;
    }
    w.noalias() = y * b.transpose();
    for (std::size_t r = 0; r < rows; ++r) {
      float* dst = f.weights.data() + idx[r0 + r] * stride;
      for (std::size_t i = 0; i < stride; ++i) {
        const bool used = i < static_cast<std::size_t>(n);
        dst[i] = used ? static_cast<float>(w(static_cast<Index>(r), static_cast<Index>(i))) : 0.0f;
        if (used) w(static_cast<Index>(r), static_cast<Index>(i)) = dst[i];
      }
    }
    residual.noalias() = y - w * b;
    error += residual.squaredNorm();
  }
  f.error[k] = error;
}

// Shared: the owner of each listed cluster for a fit, by its cost (the Gram or scatter
// matrix: m min(m, D) D).
std::vector<int> fit_owners(const Data& d, const Fit& f, const Members& mem,
                            const std::vector<std::size_t>& list) {
  return owners_of(d, f.clusters, list, [&](std::size_t k) {
    const double m = static_cast<double>(mem.size(k)), D = static_cast<double>(d.dims);
    return m * std::min(m, D) * D;
  });
}

// The listed clusters this process fits, in decreasing size (ties: lower id).
std::vector<std::size_t> owned_by_size(const Data& d, const Members& mem,
                                       const std::vector<int>& owner,
                                       const std::vector<std::size_t>& list) {
  std::vector<std::size_t> order = by_size(mem, list);
  std::erase_if(order, [&](std::size_t k) { return !mine(d, owner, k); });
  return order;
}

// Shared: every listed cluster's fit from its owner: its count, energy and error, its mean,
// vectors and lambdas (with `model`), its members' weights (with `weights`).
void share_clusters(const Data& d, Fit& f, const Members& mem, const std::vector<int>& owner,
                    bool model, bool weights) {
  if (!d.share) return;
  const int me = rank_of(d);
  const std::size_t D = d.dims, s = static_cast<std::size_t>(f.stride);
  auto each = [&](int r, auto&& io) {
    for (std::size_t k = 0; k < owner.size(); ++k) {
      if (owner[k] != r) continue;
      io(&f.count[k], 1);
      io(&f.energy[k], 1);
      io(&f.error[k], 1);
      if (model) {
        io(f.means.data() + k * D, D);
        io(f.basis.data() + k * s * D, s * D);
        io(f.lambda.data() + k * s, s);
      }
      if (weights)
        for (const std::uint32_t* p = mem.begin(k); p != mem.begin(k) + mem.size(k); ++p)
          io(f.weights.data() + *p * s, s);
    }
  };
  Packer out;
  each(me, [&](const auto* data, std::size_t n) { out.put(data, n); });
  const std::vector<Bytes> all = d.share->all_gather(out.bytes());
  for (int r = 0; r < ranks_of(d); ++r) {
    if (r == me) continue;
    Unpacker in(all[static_cast<std::size_t>(r)]);
    each(r, [&](auto* data, std::size_t n) { in.get(data, n); });
    PRT_CHECK(in.done());
  }
}

// PCA with n vectors, then projection, for the listed clusters (in parallel over clusters;
// shared: each by its owner, then every process holds them all).
void fit_clusters(const Data& d, Fit& f, const Members& mem, const std::vector<std::size_t>& list,
                  int n) {
  const std::vector<int> owner = fit_owners(d, f, mem, list);
  const std::vector<std::size_t> order = owned_by_size(d, mem, owner, list);
  parallel_for(
      order.size(),
      [&](std::size_t t, unsigned) {
        RowMatD y;
        pca_cluster(d, f, mem, order[t], n, y);
        project_cluster(d, f, mem, order[t], y);
      },
      d.threads);
  share_clusters(d, f, mem, owner, true, true);
}

// The candidate search's refit of cluster k: its mean, then n vectors by one block Krylov step
// from `start` (n x D floats, orthonormal: the cluster's vectors before the pass;
// host/cpca/cpca_refit.h), then the projection. When m or D is at most kWarmMembersPerVector n
// (the exact PCA as cheap as the step), or n = 0, pca_cluster's exact PCA is taken instead.
void warm_fit_cluster(const Data& d, Fit& f, const Members& mem, std::size_t k, int n,
                      const float* start) {
  const std::size_t D = d.dims, m = mem.size(k), stride = static_cast<std::size_t>(f.stride);
  const std::size_t vectors = static_cast<std::size_t>(n);
  if (n == 0 || std::min(m, D) <= kWarmMembersPerVector * vectors) {
    RowMatD y;
    pca_cluster(d, f, mem, k, n, y);
    project_cluster(d, f, mem, k, y);
    return;
  }
  float* mean = f.means.data() + k * D;
  cluster_mean(d, mem.begin(k), m, mean);
  const bool once = m <= kGatherRows;
  RowMatD all, piece;
  if (once) gather_centred(d, mem.begin(k), m, mean, all);
  const GatherRows gather = [&](std::size_t r0, std::size_t rows) -> const RowMatD& {
    if (once) return all;
    gather_centred(d, mem.begin(k) + r0, rows, mean, piece);
    return piece;
  };
  Eigen::MatrixXd b(static_cast<Index>(D), n);
  for (int i = 0; i < n; ++i)
    for (std::size_t j = 0; j < D; ++j)
      b(static_cast<Index>(j), i) = start[static_cast<std::size_t>(i) * D + j];
  Eigen::VectorXd values, lam;
  Eigen::MatrixXd ritz;
  warm_pca(m, D, once ? m : kGatherRows, gather, b, values, ritz, f.energy[k]);
  const Eigen::MatrixXd q = orthonormal_basis(ritz, values, n, D, lam);
  float* basis = f.basis.data() + k * stride * D;
  double* lambda = f.lambda.data() + k * stride;
  std::fill(basis, basis + stride * D, 0.0f);
  std::fill(lambda, lambda + stride, 0.0);
  f.count[k] = n;
  for (int i = 0; i < n; ++i) {
    lambda[i] = lam(i);
    for (std::size_t j = 0; j < D; ++j)
      basis[static_cast<std::size_t>(i) * D + j] = static_cast<float>(q(static_cast<Index>(j), i));
  }
  project_cluster(d, f, mem, k, once ? all : RowMatD());
}

// warm_fit_cluster for the listed clusters of `next` (in parallel over clusters), each started
// from its previous cluster's vectors in `prev` (kept[k]: its id there) when that had n.
// Shared: each by its owner, then every process holds them all.
void warm_fit_clusters(const Data& d, Fit& next, const Members& mem,
                       const std::vector<std::size_t>& list, int n, const Fit& prev,
                       const std::vector<std::uint32_t>& kept) {
  const std::vector<int> owner = fit_owners(d, next, mem, list);
  const std::vector<std::size_t> order = owned_by_size(d, mem, owner, list);
  const std::size_t D = d.dims, s = static_cast<std::size_t>(prev.stride);
  parallel_for(
      order.size(),
      [&](std::size_t t, unsigned) {
        const std::size_t k = order[t], old = kept[k];
        if (prev.count[old] == n) {
          warm_fit_cluster(d, next, mem, k, n, prev.basis.data() + old * s * D);
        } else {
          RowMatD y;
          pca_cluster(d, next, mem, k, n, y);
          project_cluster(d, next, mem, k, y);
        }
      },
      d.threads);
  share_clusters(d, next, mem, owner, true, true);
}

// Calls add(c(p), p) for every point in index order, on the calling thread. Reading the data
// front to back runs at memory bandwidth, where gathering each cluster's rows (even in
// parallel) waits on memory latency; each cluster still sees its points in ascending order, as
// cluster_mean does, so the sums are the same bit for bit.
template <class Add>
void stream_clusters(const Data& d, const std::vector<std::uint32_t>& assign, Add&& add) {
  for (std::size_t p = 0; p < d.points; ++p) add(assign[p], p);
}

// Means of the clusters flagged in `changed` (all when null).
void fit_means(const Data& d, Fit& f, const Members& mem,
               const std::vector<std::size_t>* changed = nullptr) {
  const std::size_t D = d.dims;
  std::vector<char> flag(f.clusters, changed ? 0 : 1);
  if (changed)
    for (std::size_t k : *changed) flag[k] = 1;
  std::vector<double> acc(f.clusters * D, 0.0);
  stream_clusters(d, f.assign, [&](std::uint32_t k, std::size_t p) {
    if (!flag[k]) return;
    const float* x = d.row(p);
    double* a = acc.data() + static_cast<std::size_t>(k) * D;
    for (std::size_t j = 0; j < D; ++j) a[j] += x[j];
  });
  for (std::size_t k = 0; k < f.clusters; ++k) {
    if (!flag[k]) continue;
    const std::size_t m = mem.size(k);
    PRT_CHECK(m > 0);
    for (std::size_t j = 0; j < D; ++j)
      f.means[k * D + j] = static_cast<float>(acc[k * D + j] / static_cast<double>(m));
  }
}

// Squared errors with no vectors: sum_p |x_p - x_0|^2 per cluster (also the energies).
void vq_errors(const Data& d, Fit& f) {
  const std::size_t D = d.dims;
  std::fill(f.error.begin(), f.error.end(), 0.0);
  stream_clusters(d, f.assign, [&](std::uint32_t k, std::size_t p) {
    const float* x = d.row(p);
    const float* mean = f.means.data() + static_cast<std::size_t>(k) * D;
    double e = 0;
    for (std::size_t j = 0; j < D; ++j) {
      const double v = static_cast<double>(x[j]) - static_cast<double>(mean[j]);
      e += v * v;
    }
    f.error[k] += e;
  });
  for (std::size_t k = 0; k < f.clusters; ++k) {
    f.count[k] = 0;
    f.energy[k] = f.error[k];
  }
}

// ---------------------------------------------------------------------------------------------
// LBG (Linde, Buzo, Gray 1980): one cluster, split, Lloyd iterations, repeat.

// Splits cluster k: the points on the positive side of the hyperplane through its mean normal to
// its principal direction (power iteration from a seeded random start) move to cluster `child`.
// This is the nearest-centroid rule between x_0 +- t u for any t, i.e. the split and the first
// Lloyd step restricted to the cluster; the caller recomputes the means. If no point crosses
// (a direction without spread), the point farthest from the mean moves, so both are non-empty.
void split_cluster(const Data& d, Fit& f, const Members& mem, std::size_t k, std::size_t child,
                   std::uint64_t seed) {
  const std::size_t D = d.dims, m = mem.size(k);
  const std::uint32_t* idx = mem.begin(k);
  const float* mean = f.means.data() + k * D;
  Eigen::VectorXd u(static_cast<Index>(D));
  std::uint64_t state = splitmix64(seed ^ kSplitSalt) ^ splitmix64(child);
  for (std::size_t j = 0; j < D; ++j) {
    state = splitmix64(state);
    u(static_cast<Index>(j)) = static_cast<double>(state >> 11) * 0x1.0p-53 * 2.0 - 1.0;
  }
  u.normalize();
  // Float is plenty for a direction (scaled as the working copy is); a cluster of up to
  // kSplitGatherFloats floats is gathered once, a larger one in pieces on every iteration.
  const bool once = m * D <= kSplitGatherFloats;
  const std::size_t piece = once ? m : kGatherRows;
  RowMatF y;
  auto gather = [&](std::size_t r0, std::size_t rows) {
    y.resize(static_cast<Index>(rows), static_cast<Index>(D));
    for (std::size_t r = 0; r < rows; ++r) {
      const float* x = d.row(idx[r0 + r]);
      for (std::size_t j = 0; j < D; ++j)
        y(static_cast<Index>(r), static_cast<Index>(j)) = static_cast<float>(
            (static_cast<double>(x[j]) - static_cast<double>(mean[j])) * d.scale);
    }
  };
  if (once) gather(0, m);
  Eigen::VectorXf uf = u.cast<float>(), w(static_cast<Index>(D)), t;
  std::vector<double> side(m, 0.0);
  for (int it = 0; it <= kSplitPowerIterations; ++it) {
    w.setZero();
    for (std::size_t r0 = 0; r0 < m; r0 += piece) {
      const std::size_t rows = std::min(piece, m - r0);
      if (!once) gather(r0, rows);
      t.noalias() = y * uf;
      if (it == kSplitPowerIterations) {
        for (std::size_t r = 0; r < rows; ++r) side[r0 + r] = t(static_cast<Index>(r));
      } else {
        w.noalias() += y.transpose() * t;
      }
    }
    if (it == kSplitPowerIterations) break;
    const float norm = w.norm();
    if (!(norm > 0) || !std::isfinite(norm)) break;  // u has no spread: keep it, fallback below
    uf = w / norm;
  }
  std::size_t moved = 0;
  for (std::size_t r = 0; r < m; ++r)
    if (side[r] > 0) {
      f.assign[idx[r]] = static_cast<std::uint32_t>(child);
      ++moved;
    }
  if (moved == 0 || moved == m) {
    // Farthest point from the mean (ties: lowest index) alone to the child.
    std::size_t far = 0;
    double far_d = -1;
    for (std::size_t r = 0; r < m; ++r) {
      const float* x = d.row(idx[r]);
      double dist = 0;
      for (std::size_t j = 0; j < D; ++j) {
        const double v = static_cast<double>(x[j]) - mean[j];
        dist += v * v;
      }
      if (dist > far_d) {
        far_d = dist;
        far = r;
      }
    }
    for (std::size_t r = 0; r < m; ++r)
      f.assign[idx[r]] = static_cast<std::uint32_t>(r == far ? child : k);
  }
}

// The layout order after clusters were dropped and renumbered (kept[new id] = old id).
std::vector<std::uint32_t> remap_layout(const std::vector<std::uint32_t>& layout,
                                        const std::vector<std::uint32_t>& kept,
                                        std::size_t old_clusters) {
  constexpr std::uint32_t kDropped = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> renumber(old_clusters, kDropped), out;
  for (std::size_t k = 0; k < kept.size(); ++k) renumber[kept[k]] = static_cast<std::uint32_t>(k);
  for (std::uint32_t k : layout)
    if (k < old_clusters && renumber[k] != kDropped) out.push_back(renumber[k]);
  return out;
}

// Lloyd passes on f (its means and members mem): at most `iterations` steps of nearest mean
// (assign_points with n = 0, the full search), re-seeding (reseed_empty) and new means, until
// no point moves. Returns the number of steps that moved a point.
int lloyd(const Data& d, Fit& f, Members& mem, int iterations, Stats& st) {
  ScoreCache cache;  // new clusters: the first step scores them all
  int moved = 0;
  for (int it = 0; it < iterations; ++it, ++moved) {
    std::vector<std::uint32_t> next;
    std::vector<double> err;
    assign_points(d, f, mem, 0, Search::Full, cache, next, err);
    std::vector<std::uint32_t> kept;
    st.reseeded += reseed_empty(next, err, f.clusters, kept);
    if (kept.size() == f.clusters && next == f.assign) break;  // converged
    Members next_mem = group(next, kept.size());
    if (kept.size() == f.clusters) {  // same ids: only clusters whose points changed
      std::vector<std::size_t> changed;
      for (std::size_t k = 0; k < f.clusters; ++k)
        if (!same_members(next_mem, k, mem, k)) changed.push_back(k);
      f.assign = std::move(next);
      mem = std::move(next_mem);
      fit_means(d, f, mem, &changed);
      for (std::size_t k : changed) cache.changed[k] = 1;
    } else {
      f.assign = std::move(next);
      f.layout = remap_layout(f.layout, kept, f.clusters);
      f.resize_clusters(kept.size(), d.dims);
      mem = std::move(next_mem);
      fit_means(d, f, mem);
      cache.clusters = 0;  // ids moved
    }
  }
  return moved;
}

Fit lbg(const Data& d, const Options& o, Stats& st, const Progress& progress) {
  Fit f;
  f.stride = 0;
  f.assign.assign(d.points, 0);
  f.resize_clusters(1, d.dims);
  f.layout = {0};
  f.weights.clear();
  Members mem = group(f.assign, 1);
  fit_means(d, f, mem);
  vq_errors(d, f);
  if (progress)
    progress("lbg", 1, static_cast<int>(std::min<std::size_t>(o.clusters, 1u << 30)),
             f.total_error());
  for (int round = 0; round < kMaxLbgRounds && f.clusters < o.clusters; ++round) {
    std::vector<std::size_t> candidates;
    for (std::size_t k = 0; k < f.clusters; ++k)
      if (f.error[k] > 0 && mem.size(k) >= 2) candidates.push_back(k);
    if (candidates.empty()) break;  // every cluster is exact: K' = number of distinct points
    std::stable_sort(candidates.begin(), candidates.end(),
                     [&](std::size_t a, std::size_t b) { return f.error[a] > f.error[b]; });
    const std::size_t splits = std::min(candidates.size(), o.clusters - f.clusters);
    const std::size_t base = f.clusters;
    f.resize_clusters(base + splits, d.dims);
    {  // each child right after its parent in the layout order
      std::vector<std::uint32_t> child(base, 0), layout;
      for (std::size_t s = 0; s < splits; ++s)
        child[candidates[s]] = static_cast<std::uint32_t>(base + s);
      for (std::uint32_t k : f.layout) {
        layout.push_back(k);
        if (child[k] != 0) layout.push_back(child[k]);
      }
      f.layout = std::move(layout);
    }
    // Shared: each split by the parent's owner, which sends its members' new ids.
    const std::vector<std::size_t> parents(
        candidates.begin(), candidates.begin() + static_cast<std::ptrdiff_t>(splits));
    const std::vector<int> owner = owners_of(d, f.clusters, parents, [&](std::size_t k) {
      return static_cast<double>(mem.size(k));
    });
    parallel_for(
        splits,
        [&](std::size_t s, unsigned) {
          if (mine(d, owner, candidates[s]))
            split_cluster(d, f, mem, candidates[s], base + s, o.seed);
        },
        d.threads);
    std::uint64_t unused = 0;
    share_members(d, mem, owner, unused, f.assign);
    mem = group(f.assign, f.clusters);
    fit_means(d, f, mem);
    lloyd(d, f, mem, o.lloyd_iterations, st);
    vq_errors(d, f);
    if (progress)
      progress("lbg", static_cast<int>(std::min<std::size_t>(f.clusters, 1u << 30)),
               static_cast<int>(std::min<std::size_t>(o.clusters, 1u << 30)), f.total_error());
  }
  return f;
}

// LBG on a sample (Options::lbg_sample = s points per cluster): LBG's splits and Lloyd passes
// on the S = K s points floor(i P / S), i < S, then kSampledLbgFullPasses Lloyd passes over
// every point from the sample's means (the first assigns every point to its nearest mean; one
// pass when lloyd_iterations is 0). Without a sample (s = 0), or when P < 2 S, the plain LBG.
// The sample is a function of P, K and s alone, so the model is still the same for every thread
// and process count. When the sample holds too few distinct points for K clusters, the plain
// LBG is run instead. Scores are counted as computed; a full search's are counted as if the
// sample's steps had scored every point.
Fit sampled_lbg(const Data& d, const Options& o, Stats& st, const Progress& progress) {
  const std::size_t P = d.points, D = d.dims, per = o.lbg_sample;
  if (per == 0 || o.clusters > P / (2 * per)) return lbg(d, o, st, progress);
  const std::size_t S = o.clusters * per;
  std::vector<float> rows(S * D);
  for (std::size_t i = 0; i < S; ++i) std::copy_n(d.row(i * P / S), D, rows.data() + i * D);
  Data s{.x = rows.data(), .points = S, .dims = D, .threads = d.threads, .kernel = d.kernel,
         .share = d.share, .centre = d.centre, .scale = d.scale, .norms = {}, .scratch = {}};
  fill_norms(s);
  const int reseeded = st.reseeded;
  Fit f = lbg(s, o, st, progress);
  d.scored += s.scored;
  d.full_scores += s.full_scores * static_cast<double>(P) / static_cast<double>(S);
  if (f.clusters < o.clusters) {
    st.reseeded = reseeded;
    return lbg(d, o, st, progress);
  }
  // Every point in cluster 0 to start from: the first step moves points into every other
  // cluster or re-seeds it, so each gets its mean from its members; with one cluster (no step
  // moves a point) the mean is taken here.
  f.assign.assign(P, 0);
  Members mem = group(f.assign, f.clusters);
  const int passes = o.lloyd_iterations > 0 ? kSampledLbgFullPasses : 1;
  if (lloyd(d, f, mem, passes, st) == 0) fit_means(d, f, mem);
  vq_errors(d, f);
  return f;
}

// ---------------------------------------------------------------------------------------------
// Static PCA, iterative passes, adaptive n'

// Changes the stride of a fit (vectors per cluster), keeping the first min(old, new) vectors.
void restride(Fit& f, int stride, std::size_t dims) {
  if (f.stride == stride) return;
  const std::size_t os = static_cast<std::size_t>(f.stride), ns = static_cast<std::size_t>(stride);
  const std::size_t keep = std::min(os, ns), K = f.clusters, P = f.assign.size();
  std::vector<float> basis(K * ns * dims, 0.0f), weights(P * ns, 0.0f);
  std::vector<double> lambda(K * ns, 0.0);
  for (std::size_t k = 0; k < K; ++k) {
    for (std::size_t i = 0; i < keep; ++i) {
      std::copy_n(f.basis.data() + (k * os + i) * dims, dims, basis.data() + (k * ns + i) * dims);
      lambda[k * ns + i] = f.lambda[k * os + i];
    }
    f.count[k] = std::min(f.count[k], stride);
  }
  for (std::size_t p = 0; p < P; ++p)
    std::copy_n(f.weights.data() + p * os, keep, weights.data() + p * ns);
  f.basis = std::move(basis);
  f.weights = std::move(weights);
  f.lambda = std::move(lambda);
  f.stride = stride;
}

// One pass: reassign, re-seed, refit the clusters whose points changed. Returns false when no
// point moved (converged); otherwise `next` holds the refitted model, and the cache describes
// f with next's refitted clusters flagged.
bool iterate_once(const Data& d, const Fit& f, const Members& mem, int n, Search search,
                  Fit& next, Members& next_mem, int& reseeded, ScoreCache& cache) {
  std::vector<std::uint32_t> assign;
  std::vector<double> err;
  assign_points(d, f, mem, n, search, cache, assign, err);
  std::vector<std::uint32_t> kept;
  reseeded = reseed_empty(assign, err, f.clusters, kept);
  if (kept.size() == f.clusters && assign == f.assign) return false;

  next_mem = group(assign, kept.size());
  next = Fit{};
  next.stride = f.stride;
  next.assign = std::move(assign);
  next.weights = f.weights;  // points of unchanged clusters keep theirs
  next.resize_clusters(kept.size(), d.dims);
  next.layout = remap_layout(f.layout, kept, f.clusters);
  const std::size_t D = d.dims, s = static_cast<std::size_t>(f.stride);
  std::vector<std::size_t> changed;
  for (std::size_t k = 0; k < kept.size(); ++k) {
    const std::size_t old = kept[k];
    if (!same_members(next_mem, k, mem, old)) {
      changed.push_back(k);
      continue;
    }
    std::copy_n(f.means.data() + old * D, D, next.means.data() + k * D);
    std::copy_n(f.basis.data() + old * s * D, s * D, next.basis.data() + k * s * D);
    std::copy_n(f.lambda.data() + old * s, s, next.lambda.data() + k * s);
    next.count[k] = f.count[old];
    next.energy[k] = f.energy[old];
    next.error[k] = f.error[old];
  }
  if (search == Search::Candidates)
    warm_fit_clusters(d, next, next_mem, changed, n, f, kept);
  else
    fit_clusters(d, next, next_mem, changed, n);
  if (kept.size() == f.clusters) {
    for (std::size_t k : changed) cache.changed[k] = 1;
  } else {
    cache.clusters = 0;  // ids moved
  }
  return true;
}

// Greedy allocation of vectors (docs/cpca.md): the next vector of cluster k reduces the error
// by lambda_k,i and costs m_k weights plus D floats; take the best ratio first. Budget mode
// (target 0): total weights sum_k m_k n'_k <= pca * P, and never worse than uniform n' = pca.
// Target mode: no budget; stop once the error estimate (energy - sum of lambdas taken) reaches
// target * |data|^2. n'_k <= stride everywhere.
std::vector<int> allocate(const Fit& f, const Members& mem, int uniform, double target,
                          double data_norm, std::size_t dims) {
  const std::size_t K = f.clusters, s = static_cast<std::size_t>(f.stride);
  std::vector<int> counts(K, 0);
  double error = 0;
  for (std::size_t k = 0; k < K; ++k) error += f.energy[k];
  const double goal = target * data_norm;
  if (target > 0 && error <= goal) return counts;
  struct Item {
    double priority;
    std::size_t k;
    bool operator<(const Item& o) const {  // max-heap on priority, then lower k
      return priority != o.priority ? priority < o.priority : k > o.k;
    }
  };
  auto gain = [&](std::size_t k, int i) {
    return static_cast<std::size_t>(i) < s ? f.lambda[k * s + static_cast<std::size_t>(i)] : 0.0;
  };
  auto cost = [&](std::size_t k) { return static_cast<double>(mem.size(k) + dims); };
  std::priority_queue<Item> queue;
  for (std::size_t k = 0; k < K; ++k)
    if (gain(k, 0) > 0) queue.push({gain(k, 0) / cost(k), k});
  const double budget = static_cast<double>(uniform) * static_cast<double>(mem.point.size());
  double used = 0;
  while (!queue.empty()) {
    const std::size_t k = queue.top().k;
    queue.pop();
    const double m = static_cast<double>(mem.size(k));
    if (target <= 0 && used + m > budget) continue;  // k's vectors all cost m: k is done
    const int i = counts[k]++;
    used += m;
    error -= gain(k, i);
    if (target > 0 && error <= goal) break;
    if (static_cast<std::size_t>(counts[k]) < s && gain(k, counts[k]) > 0)
      queue.push({gain(k, counts[k]) / cost(k), k});
  }
  if (target <= 0) {
    const int u = std::min(uniform, f.stride);
    double uniform_error = 0;
    for (std::size_t k = 0; k < K; ++k) {
      uniform_error += f.energy[k];
      for (int i = 0; i < u; ++i) uniform_error -= gain(k, i);
    }
    if (uniform_error < error) std::fill(counts.begin(), counts.end(), u);
  }
  return counts;
}

// Iterative CPCA from a static fit with n vectors: passes until the relative decrease of the
// error falls below kIterativeStopDecrease, no point moves, or max_iterations. A pass that
// raises the error (possible only through float rounding in the assignment) is not kept.
void iterate(const Data& d, Fit& f, Members& mem, int n, const Options& o, Stats& st,
             const Progress& progress) {
  double previous = f.total_error();
  ScoreCache cache;
  for (int pass = 1; pass <= o.max_iterations && previous > 0; ++pass) {
    Fit next;
    Members next_mem;
    int reseeded = 0;
    if (!iterate_once(d, f, mem, n, o.search, next, next_mem, reseeded, cache)) break;
    const double e = next.total_error();
    if (e > previous) break;
    f = std::move(next);
    mem = std::move(next_mem);
    ++st.iterations;
    st.reseeded += reseeded;
    st.error_history.push_back(e);
    if (progress) progress("iterate", pass, o.max_iterations, e);
    const bool stalled = previous - e < kIterativeStopDecrease * previous;
    previous = e;
    if (stalled) break;
  }
}

// Adaptive n' on final clusters: pca_max vectors everywhere, the greedy allocation, then the
// weights and errors for the chosen counts.
void adapt(const Data& d, Fit& f, const Members& mem, int uniform, int pca_max, double target) {
  double data_norm = 0;
  for (std::size_t i = 0; i < d.points * d.dims; ++i)
    data_norm += static_cast<double>(d.x[i]) * d.x[i];
  restride(f, pca_max, d.dims);
  const std::vector<std::size_t> list = all_clusters(f.clusters);
  const std::vector<int> owner = fit_owners(d, f, mem, list);
  const std::vector<std::size_t> order = owned_by_size(d, mem, owner, list);
  parallel_for(
      order.size(),
      [&](std::size_t t, unsigned) {
        RowMatD y;
        pca_cluster(d, f, mem, order[t], pca_max, y);
      },
      d.threads);
  share_clusters(d, f, mem, owner, true, false);
  const std::vector<int> counts = allocate(f, mem, uniform, target, data_norm, d.dims);
  f.count = counts;
  parallel_for(
      order.size(), [&](std::size_t t, unsigned) { project_cluster(d, f, mem, order[t]); },
      d.threads);
  share_clusters(d, f, mem, owner, false, true);
}

// ---------------------------------------------------------------------------------------------
// Evaluation

void reconstruct_unchecked(const Model& model, std::size_t p, float* out) {
  const std::size_t D = model.dims, k = model.assignment[p];
  const std::size_t stride = static_cast<std::size_t>(model.max_pca);
  const int n = model.pca_count[k];
  const float* mean = model.means.data() + k * D;
  const float* w = model.weights.data() + p * stride;
  const float* basis = model.basis.data() + k * stride * D;
  constexpr std::size_t kBlock = 64;
  double acc[kBlock];
  for (std::size_t j0 = 0; j0 < D; j0 += kBlock) {
    const std::size_t len = std::min(kBlock, D - j0);
    for (std::size_t j = 0; j < len; ++j) acc[j] = mean[j0 + j];
    for (int i = 0; i < n; ++i) {
      const double wi = w[i];
      const float* b = basis + static_cast<std::size_t>(i) * D + j0;
      for (std::size_t j = 0; j < len; ++j) acc[j] += wi * static_cast<double>(b[j]);
    }
    for (std::size_t j = 0; j < len; ++j) out[j0 + j] = static_cast<float>(acc[j]);
  }
}

// The model's arrays have the sizes its header fields promise (a broken model is a bug of its
// producer: compress() or a file reader that validated its input).
void check_shape(const Model& model) {
  const std::size_t P = model.points, D = model.dims, K = model.clusters;
  PRT_CHECK(model.max_pca >= 0);
  const std::size_t s = static_cast<std::size_t>(model.max_pca);
  PRT_CHECK(model.assignment.size() == P && model.pca_count.size() == K);
  PRT_CHECK(model.means.size() == K * D && model.basis.size() == K * s * D);
  PRT_CHECK(model.weights.size() == P * s);
  for (int n : model.pca_count) PRT_CHECK(n >= 0 && n <= model.max_pca);
}

Stats evaluate_impl(const Model& model, const float* data, unsigned threads) {
  Stats st;
  const std::size_t P = model.points, D = model.dims, K = model.clusters;
  check_shape(model);
  st.cluster_error.assign(K, 0.0);
  st.cluster_size.assign(K, 0);
  if (P == 0) return st;
  PRT_CHECK(data != nullptr);
  for (std::size_t p = 0; p < P; ++p) PRT_CHECK(model.assignment[p] < K);
  std::vector<double> err(P), norm(P);
  const std::size_t chunk = 1024, chunks = (P + chunk - 1) / chunk;
  parallel_for(
      chunks,
      [&](std::size_t c, unsigned) {
        std::vector<float> x(D);
        for (std::size_t p = c * chunk; p < std::min(P, (c + 1) * chunk); ++p) {
          reconstruct_unchecked(model, p, x.data());
          const float* src = data + p * D;
          double e = 0, s = 0;
          for (std::size_t j = 0; j < D; ++j) {
            const double diff = static_cast<double>(src[j]) - x[j];
            e += diff * diff;
            s += static_cast<double>(src[j]) * src[j];
          }
          err[p] = e;
          norm[p] = s;
        }
      },
      threads);
  double pca_sum = 0;
  for (std::size_t p = 0; p < P; ++p) {
    const std::uint32_t k = model.assignment[p];
    st.cluster_error[k] += err[p];
    ++st.cluster_size[k];
    st.squared_error += err[p];
    st.data_squared_norm += norm[p];
    pca_sum += model.pca_count[k];
  }
  st.relative_error = st.data_squared_norm > 0 ? st.squared_error / st.data_squared_norm : 0.0;
  st.average_pca = pca_sum / static_cast<double>(P);
  return st;
}

Model to_model(const Fit& f, std::size_t points, std::size_t dims) {
  Model model;
  model.points = points;
  model.dims = dims;
  model.clusters = f.clusters;
  model.pca_count = f.count;
  int stride = 0;
  for (int c : f.count) stride = std::max(stride, c);
  model.max_pca = stride;
  model.means = f.means;
  model.assignment = f.assign;
  const std::size_t os = static_cast<std::size_t>(f.stride), ns = static_cast<std::size_t>(stride);
  model.basis.assign(f.clusters * ns * dims, 0.0f);
  for (std::size_t k = 0; k < f.clusters; ++k)
    for (std::size_t i = 0; i < static_cast<std::size_t>(f.count[k]); ++i)
      std::copy_n(f.basis.data() + (k * os + i) * dims, dims,
                  model.basis.data() + (k * ns + i) * dims);
  model.weights.assign(points * ns, 0.0f);
  for (std::size_t p = 0; p < points; ++p) {
    const std::size_t n = static_cast<std::size_t>(f.count[f.assign[p]]);
    std::copy_n(f.weights.data() + p * os, n, model.weights.data() + p * ns);
  }
  return model;
}

int clamp_int(std::size_t v) {
  return static_cast<int>(std::min<std::size_t>(v, std::numeric_limits<int>::max()));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public functions

const char* to_string(Method method) {
  switch (method) {
    case Method::Vq: return "vq";
    case Method::Static: return "static";
    case Method::Iterative: return "iterative";
  }
  return "unknown";
}

Method parse_method(const std::string& name) {
  if (name == "vq") return Method::Vq;
  if (name == "static") return Method::Static;
  if (name == "iterative") return Method::Iterative;
  throw InputError::value("method",
                          "unknown method '" + name + "' (expected vq, static or iterative)");
}

const char* to_string(Search search) {
  switch (search) {
    case Search::Full: return "full";
    case Search::ExactBound: return "exact-bound";
    case Search::Candidates: return "candidates";
  }
  return "unknown";
}

Search parse_search(const std::string& name) {
  if (name == "full") return Search::Full;
  if (name == "exact-bound") return Search::ExactBound;
  if (name == "candidates") return Search::Candidates;
  throw InputError::value("search", "unknown search '" + name +
                                        "' (expected full, exact-bound or candidates)");
}

void validate_options(const Options& o) {
  const std::string range = "must be in [0, " + std::to_string(kMaxPca) + "]";
  if (o.clusters == 0) throw InputError::value("clusters", "must be at least 1");
  if (o.clusters > std::numeric_limits<std::uint32_t>::max())
    throw InputError::value("clusters", "must fit a 32-bit cluster id");
  if (o.pca < 0 || o.pca > kMaxPca)
    throw InputError::value("pca", range + ", got " + std::to_string(o.pca));
  if (o.pca_max < 0 || o.pca_max > kMaxPca)
    throw InputError::value("pca_max", range + ", got " + std::to_string(o.pca_max));
  if (o.method != Method::Vq && o.method != Method::Static && o.method != Method::Iterative)
    throw InputError::value("method", "unknown method");
  if (o.search != Search::Full && o.search != Search::ExactBound &&
      o.search != Search::Candidates)
    throw InputError::value("search", "unknown search");
  if (o.adaptive && o.method == Method::Vq)
    throw InputError::value("adaptive",
                            "needs method static or iterative (vq keeps no PCA vectors)");
  if (o.adaptive && o.pca_max > 0 && o.pca_max < o.pca)
    throw InputError::value("pca_max", "must be at least pca (" + std::to_string(o.pca) + ")");
  if (!std::isfinite(o.target_error) || o.target_error < 0 || o.target_error >= 1)
    throw InputError::value("target_error",
                            "must be in [0, 1), got " + std::to_string(o.target_error));
  if (o.target_error > 0 && !o.adaptive) throw InputError::value("target_error", "needs adaptive");
  if (o.max_iterations < 0)
    throw InputError::value("max_iterations",
                            "must be >= 0, got " + std::to_string(o.max_iterations));
  if (o.lloyd_iterations < 0)
    throw InputError::value("lloyd_iterations",
                            "must be >= 0, got " + std::to_string(o.lloyd_iterations));
  if (o.lbg_sample > kMaxLbgSample)
    throw InputError::value("lbg_sample", "must be at most " + std::to_string(kMaxLbgSample) +
                                              ", got " + std::to_string(o.lbg_sample));
}

Model compress(const float* data, std::size_t points, std::size_t dims, const Options& options,
               Stats* stats, const Progress& progress, CpcaShare* share) {
  const auto start = std::chrono::steady_clock::now();
  validate_options(options);
  if (points > 0 && dims == 0) throw InputError("data", "points have no components (D = 0)");
  if (points > std::numeric_limits<std::uint32_t>::max())
    throw InputError("data", "more points than 32-bit cluster ids can index");
  PRT_CHECK(points == 0 || data != nullptr);
  for (std::size_t i = 0; i < points * dims; ++i)
    if (!std::isfinite(data[i]))
      throw InputError("data", "value " + std::to_string(i % dims) + " of point " +
                                   std::to_string(i / dims) + " is not finite");

  Stats st;
  if (points == 0) {
    Model empty;
    empty.dims = dims;
    if (stats) {
      st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      *stats = st;
    }
    return empty;
  }

  Data d;
  d.x = data;
  d.points = points;
  d.dims = dims;
  d.threads = resolve_threads(options.threads);
  d.share = share;
  PRT_CHECK(!share || (share->processes() >= 1 && share->rank() >= 0 &&
                       share->rank() < share->processes()));
  {
    std::vector<double> acc(dims, 0.0);
    for (std::size_t p = 0; p < points; ++p)
      for (std::size_t j = 0; j < dims; ++j) acc[j] += data[p * dims + j];
    d.centre.resize(dims);
    for (std::size_t j = 0; j < dims; ++j)
      d.centre[j] = static_cast<float>(acc[j] / static_cast<double>(points));
  }
  {
    double spread = 0;
    for (std::size_t p = 0; p < points; ++p)
      for (std::size_t j = 0; j < dims; ++j)
        spread = std::max(spread, std::abs(static_cast<double>(data[p * dims + j]) - d.centre[j]));
    int exponent = 0;
    if (spread > 0) std::frexp(spread, &exponent);  // spread = f 2^exponent, f in [0.5, 1)
    d.scale = std::ldexp(1.0, 1 - exponent);
  }
  d.kernel = simd_kernel();
  fill_norms(d);
  const int uniform = options.method == Method::Vq ? 0 : std::min(options.pca, clamp_int(dims));
  const int pca_max = std::min(options.pca_max > 0 ? options.pca_max : std::max(2 * options.pca, 1),
                               clamp_int(dims));

  using Clock = std::chrono::steady_clock;
  const auto seconds_since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  const auto lbg_start = Clock::now();
  Fit f = sampled_lbg(d, options, st, progress);
  st.lbg_seconds = seconds_since(lbg_start);
  st.error_history.push_back(f.total_error());
  Members mem = group(f.assign, f.clusters);

  if (options.method != Method::Vq) {
    restride(f, uniform, dims);
    f.weights.assign(points * static_cast<std::size_t>(uniform), 0.0f);
    fit_clusters(d, f, mem, all_clusters(f.clusters), uniform);
    st.error_history.push_back(f.total_error());
    if (progress) progress("pca", 1, 1, f.total_error());

    if (options.method == Method::Iterative) {
      const auto iterate_start = Clock::now();
      iterate(d, f, mem, uniform, options, st, progress);
      st.iterate_seconds = seconds_since(iterate_start);
    }
    if (options.adaptive) {
      adapt(d, f, mem, uniform, pca_max, options.target_error);
      st.error_history.push_back(f.total_error());
      if (progress) progress("adapt", 1, 1, f.total_error());
    }
  }

  // The assignment's buffers and the fit are done with: released as the model is made, so that
  // the peak holds one of the fit and the model.
  d.norms = {};
  d.scratch = {};
  Model model = to_model(f, points, dims);
  f = {};
  if (stats) {
    Stats final_stats = evaluate_impl(model, data, d.threads);
    final_stats.iterations = st.iterations;
    final_stats.reseeded = st.reseeded;
    final_stats.error_history = std::move(st.error_history);
    final_stats.scored_fraction = d.full_scores > 0 ? d.scored / d.full_scores : 1.0;
    final_stats.lbg_seconds = st.lbg_seconds;
    final_stats.iterate_seconds = st.iterate_seconds;
    final_stats.seconds = seconds_since(start);
    *stats = std::move(final_stats);
  }
  return model;
}

void reconstruct(const Model& model, std::size_t p, float* out) {
  PRT_CHECK(p < model.points);
  check_shape(model);
  PRT_CHECK(model.assignment[p] < model.clusters);
  reconstruct_unchecked(model, p, out);
}

Stats evaluate(const Model& model, const float* data) {
  return evaluate_impl(model, data, resolve_threads(0));
}

void refit_clusters(const float* data, Model& model, const std::vector<std::size_t>& clusters,
                    unsigned threads) {
  check_shape(model);
  const std::size_t P = model.points, D = model.dims, K = model.clusters;
  PRT_CHECK(P == 0 || data != nullptr);
  Data d;
  d.x = data;
  d.points = P;
  d.dims = D;
  d.threads = resolve_threads(threads);
  Fit f;
  f.stride = model.max_pca;
  f.resize_clusters(K, D);
  f.assign = model.assignment;
  f.means = model.means;
  f.basis = model.basis;
  f.count = model.pca_count;
  f.weights = model.weights;
  const Members mem = group(f.assign, K);
  for (std::size_t k : clusters) {
    PRT_CHECK(k < K);
    PRT_CHECK(mem.size(k) > 0);
  }
  const std::vector<std::size_t> order = by_size(mem, clusters);
  parallel_for(
      order.size(),
      [&](std::size_t t, unsigned) {
        const std::size_t k = order[t];
        RowMatD y;
        pca_cluster(d, f, mem, k, model.pca_count[k], y);
        project_cluster(d, f, mem, k, y);
      },
      d.threads);
  model.means = std::move(f.means);
  model.basis = std::move(f.basis);
  model.weights = std::move(f.weights);
}

double storage_floats(const Model& model) {
  double total = static_cast<double>(model.clusters) * static_cast<double>(model.dims) +
                 static_cast<double>(model.points);
  for (int n : model.pca_count) total += static_cast<double>(n) * static_cast<double>(model.dims);
  for (std::uint32_t k : model.assignment) total += model.pca_count[k];
  return total;
}

}  // namespace prt::cpca
