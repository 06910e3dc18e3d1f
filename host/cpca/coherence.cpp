#include "host/cpca/coherence.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "host/core/error.h"
#include "host/core/parallel.h"

namespace prt::cpca {

namespace {

int distinct(std::uint32_t a, std::uint32_t b, std::uint32_t c) {
  return 1 + (b != a) + (c != a && c != b);
}

// err_k(p) as the header defines it; the float weights go to w (model.max_pca floats, zero past
// n'_k) when w is not null.
double point_error(const Model& m, const float* data, std::size_t p, std::size_t k, float* w) {
  const std::size_t D = m.dims, stride = static_cast<std::size_t>(m.max_pca);
  const float* x = data + p * D;
  const float* mean = m.means.data() + k * D;
  std::vector<double> r(D);
  for (std::size_t j = 0; j < D; ++j) r[j] = double{x[j]} - double{mean[j]};
  const auto n = static_cast<std::size_t>(m.pca_count[k]);
  std::vector<float> weights(stride, 0.0f);
  for (std::size_t i = 0; i < n; ++i) {
    const float* b = m.basis.data() + (k * stride + i) * D;
    double dot = 0;
    for (std::size_t j = 0; j < D; ++j) dot += double{b[j]} * r[j];
    weights[i] = static_cast<float>(dot);
  }
  for (std::size_t i = 0; i < n; ++i) {
    const float* b = m.basis.data() + (k * stride + i) * D;
    const double wi = weights[i];
    for (std::size_t j = 0; j < D; ++j) r[j] -= wi * b[j];
  }
  double e = 0;
  for (double v : r) e += v * v;
  if (w) std::copy(weights.begin(), weights.end(), w);
  return e;
}

struct Move {
  std::uint32_t vertex = 0, to = 0;
  int gain = 0;
  double cost = 0;
};

// Triangles around each vertex (CSR).
struct Incidence {
  std::vector<std::size_t> start;
  std::vector<std::uint32_t> tri;
};

Incidence incidence(const std::uint32_t* t, std::size_t count, std::size_t points) {
  Incidence inc;
  inc.start.assign(points + 1, 0);
  for (std::size_t i = 0; i < 3 * count; ++i) ++inc.start[t[i] + 1];
  for (std::size_t p = 0; p < points; ++p) inc.start[p + 1] += inc.start[p];
  inc.tri.resize(3 * count);
  std::vector<std::size_t> fill(inc.start.begin(), inc.start.end() - 1);
  for (std::size_t i = 0; i < 3 * count; ++i)
    inc.tri[fill[t[i]]++] = static_cast<std::uint32_t>(i / 3);
  return inc;
}

// The drop in p's triangles' distinct-cluster counts if p moved to cluster b.
int move_gain(const std::vector<std::uint32_t>& a, const std::uint32_t* t, const Incidence& inc,
              std::size_t p, std::uint32_t b) {
  int gain = 0;
  for (std::size_t i = inc.start[p]; i < inc.start[p + 1]; ++i) {
    const std::uint32_t* v = t + 3 * std::size_t{inc.tri[i]};
    const auto id = [&](std::uint32_t q, bool moved) { return q == p && moved ? b : a[q]; };
    gain += distinct(id(v[0], false), id(v[1], false), id(v[2], false)) -
            distinct(id(v[0], true), id(v[1], true), id(v[2], true));
  }
  return gain;
}

}  // namespace

double overdraw(const std::vector<std::uint32_t>& a, const std::uint32_t* t, std::size_t count) {
  if (count == 0) return 1.0;
  std::size_t sum = 0;
  for (std::size_t i = 0; i < count; ++i) {
    for (int c = 0; c < 3; ++c)
      if (t[3 * i + c] >= a.size())
        throw InternalError("overdraw: triangle " + std::to_string(i) + " has vertex " +
                            std::to_string(t[3 * i + c]) + " of " + std::to_string(a.size()));
    sum += static_cast<std::size_t>(distinct(a[t[3 * i]], a[t[3 * i + 1]], a[t[3 * i + 2]]));
  }
  return static_cast<double>(sum) / static_cast<double>(count);
}

CoherenceStats make_coherent(const float* data, Model& model, const std::uint32_t* t,
                             std::size_t count, double bound, unsigned threads) {
  if (!std::isfinite(bound) || bound < 0)
    throw InputError::value("coherence",
                            "must be a finite number >= 0 (the allowed relative "
                            "rise of the squared error), got " +
                                std::to_string(bound));
  const std::size_t P = model.points, K = model.clusters;
  CoherenceStats s;
  s.bound = bound;
  s.overdraw_before = s.overdraw_after = overdraw(model.assignment, t, count);
  const double e0 = evaluate(model, data).squared_error;
  s.error_before = s.error_after = e0;
  if (bound == 0 || count == 0 || K < 2 || e0 <= 0) return s;
  const double limit = (1 + bound) * e0;
  const unsigned workers = resolve_threads(threads);
  const Incidence inc = incidence(t, count, P);
  const std::vector<std::uint32_t> original = model.assignment;
  std::vector<std::uint32_t> size(K, 0);
  for (std::uint32_t k : model.assignment) ++size[k];
  std::vector<double> err(P);
  parallel_for(
      P,
      [&](std::size_t p, unsigned) {
        err[p] = point_error(model, data, p, model.assignment[p], nullptr);
      },
      workers);
  double total = e0;
  const std::size_t stride = static_cast<std::size_t>(model.max_pca);

  for (int round = 0; round < kCoherenceRounds; ++round) {
    // 1. Each vertex's best move against the round's starting assignment and fits.
    std::vector<Move> best(P);
    parallel_for(
        P,
        [&](std::size_t p, unsigned) {
          const std::uint32_t a = model.assignment[p];
          std::vector<std::uint32_t> seen;
          for (std::size_t i = inc.start[p]; i < inc.start[p + 1]; ++i)
            for (int c = 0; c < 3; ++c) {
              const std::uint32_t b = model.assignment[t[3 * std::size_t{inc.tri[i]} + c]];
              if (b != a && std::find(seen.begin(), seen.end(), b) == seen.end()) seen.push_back(b);
            }
          std::sort(seen.begin(), seen.end());
          Move m;
          for (std::uint32_t b : seen) {
            const int gain = move_gain(model.assignment, t, inc, p, b);
            if (gain <= 0 || gain < m.gain) continue;
            const double cost = point_error(model, data, p, b, nullptr) - err[p];
            if (gain > m.gain || cost < m.cost) m = {static_cast<std::uint32_t>(p), b, gain, cost};
          }
          best[p] = m;
        },
        workers);
    std::vector<Move> moves;
    for (const Move& m : best)
      if (m.gain > 0) moves.push_back(m);
    std::stable_sort(moves.begin(), moves.end(), [](const Move& x, const Move& y) {
      return x.cost / x.gain < y.cost / y.gain;
    });

    // 2. Apply within the budget.
    const Model saved = model;
    const std::vector<double> saved_err = err;
    const std::vector<std::uint32_t> saved_size = size;
    double spent = total - e0;
    std::vector<char> touched(K, 0);
    std::size_t applied = 0;
    for (const Move& m : moves) {
      const std::uint32_t a = model.assignment[m.vertex];
      if (size[a] <= 1 || spent + m.cost > bound * e0) continue;
      if (move_gain(model.assignment, t, inc, m.vertex, m.to) <= 0) continue;
      float* w = model.weights.data() + std::size_t{m.vertex} * stride;
      err[m.vertex] = point_error(saved, data, m.vertex, m.to, w);
      model.assignment[m.vertex] = m.to;
      --size[a];
      ++size[m.to];
      spent += m.cost;
      touched[a] = touched[m.to] = 1;
      ++applied;
    }
    if (applied == 0) break;

    // 3. Refit the touched clusters; keep a previous fit where the refit is worse.
    std::vector<std::size_t> list;
    for (std::size_t k = 0; k < K; ++k)
      if (touched[k]) list.push_back(k);
    const Model before_refit = model;
    refit_clusters(data, model, list, workers);
    std::vector<double> refit_err(P, 0.0);
    parallel_for(
        P,
        [&](std::size_t p, unsigned) {
          if (touched[model.assignment[p]])
            refit_err[p] = point_error(model, data, p, model.assignment[p], nullptr);
        },
        workers);
    std::vector<double> old_sum(K, 0.0), new_sum(K, 0.0);
    for (std::size_t p = 0; p < P; ++p)
      if (touched[model.assignment[p]]) {
        old_sum[model.assignment[p]] += err[p];
        new_sum[model.assignment[p]] += refit_err[p];
      }
    const std::size_t D = model.dims;
    for (std::size_t k : list) {
      if (new_sum[k] <= old_sum[k]) continue;
      std::copy_n(before_refit.means.data() + k * D, D, model.means.data() + k * D);
      std::copy_n(before_refit.basis.data() + k * stride * D, stride * D,
                  model.basis.data() + k * stride * D);
      touched[k] = 2;  // kept its previous fit
    }
    for (std::size_t p = 0; p < P; ++p) {
      const std::uint32_t k = model.assignment[p];
      if (touched[k] == 1) {
        err[p] = refit_err[p];
      } else if (touched[k] == 2) {
        std::copy_n(before_refit.weights.data() + p * stride, stride,
                    model.weights.data() + p * stride);
      }
    }
    const double exact = evaluate(model, data).squared_error;
    if (exact > limit) {
      model = saved;
      err = saved_err;
      size = saved_size;
      break;
    }
    total = exact;
    ++s.rounds;
  }
  s.error_after = total;
  s.relative_rise = e0 > 0 ? total / e0 - 1 : 0.0;
  s.overdraw_after = overdraw(model.assignment, t, count);
  for (std::size_t p = 0; p < P; ++p) s.moved += model.assignment[p] != original[p];
  return s;
}

}  // namespace prt::cpca
