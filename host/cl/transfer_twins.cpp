// The CPU twins of project_visibility, gather_hits and glossy_gather (host/cl/transfer_kernels.h;
// the device side is kernels/transfer.cl): the same float operations in the same order.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/cl/transfer_detail.h"
#include "host/cl/transfer_kernels.h"
#include "host/core/sh.h"
#include "kernels/prt_shared.h"

#include "host/cl/twin_rounding.h"

namespace prt {

using namespace transfer_detail;

namespace {

// The scalar image of transfer.cl sh_eval4, one lane: out[a] for a < order^2.
void sh_eval_lane(const float* sh_ab, int order, float x, float y, float z, float* out) {
  const int ny = order * order;
#define PRT_TWIN_NMM(m, prev) (sh_ab[PRT_SH_INDEX(m, m)])
#define PRT_TWIN_FA(l, m) (sh_ab[PRT_SH_INDEX(l, m)])
#define PRT_TWIN_FB(l, m) (sh_ab[ny + PRT_SH_INDEX(l, m)])
#define PRT_TWIN_STORE(i, v) (out[(i)] = (v))
  PRT_SH_RECURRENCE(float, 0.0f, 1.0f, order, x, y, z, PRT_TWIN_NMM, PRT_TWIN_FA, PRT_TWIN_FB,
                    PRT_TWIN_STORE);
#undef PRT_TWIN_NMM
#undef PRT_TWIN_FA
#undef PRT_TWIN_FB
#undef PRT_TWIN_STORE
}

}  // namespace

// ---- CPU twins ----

// Columns the twins process as one block of constant size, so that GCC's default -O2
// vectoriser (cost model "very cheap": no remainder loops) vectorises them: two SSE registers at
// the x86-64 baseline, wider on wider targets.
constexpr int kTwinLanes = 8;

namespace {

// The twins' sums over samples in the accumulator type Acc (float or double; kernels/transfer.cl
// acc_t): each float term converted to Acc (exact) and added; the result rounded to float once.
// With Acc = float every conversion is the identity, the float twin as before.

// gather_hits' final scale: in float, scale * total; in double, the double sum times the scale
// in double, rounded once (as the kernel).
float scaled(float scale, float total) { return scale * total; }
float scaled(float scale, double total) {
  return static_cast<float>(static_cast<double>(scale) * total);
}

template <class Acc>
void project_visibility_impl(const ProjectionTables& tables, const std::uint8_t* visible,
                             std::size_t vertices, float* out) {
  const int samples = tables.samples;
  const int cols = tables.cols;
  const bool has_z = tables.rows > 0;
  const int rows = std::max(tables.rows, 1);
  // y padded to whole blocks of kTwinLanes so the inner loop has a constant trip count (the
  // compiler vectorises it; the sums stay per element, in increasing k, as in the kernel).
  const int cp = static_cast<int>(round_up(static_cast<std::size_t>(cols), kTwinLanes));
  const std::vector<float> y = padded(tables.y, samples, cols, cp);
  const std::size_t per_vertex = static_cast<std::size_t>(rows) * cols;

  std::vector<int> ks;                // visible samples of the vertex, increasing
  std::vector<float> weights;         // their visibility as a float
  std::vector<float> factors;         // (vis * z[k][i]) of row i, per visible sample
  std::vector<std::size_t> segments;  // first visible sample of each block, then n
  ks.reserve(static_cast<std::size_t>(samples));
  for (std::size_t v = 0; v < vertices; ++v) {
    const std::uint8_t* vis = visible + v * static_cast<std::size_t>(samples);
    ks.clear();
    weights.clear();
    // Skipping an invisible sample is bit-identical to the kernel's adding (0 * z) * y: see
    // transfer.cl, project_visibility.
    for (int k = 0; k < samples; ++k) {
      if (vis[k] != 0) {
        ks.push_back(k);
        weights.push_back(static_cast<float>(vis[k]));
      }
    }
    const std::size_t n = ks.size();
    // Blocked sums (kernels/transfer.cl): where each block of kSumBlock samples starts among the
    // visible ones (blocks without a visible sample add +0 in the kernel, which changes nothing).
    segments.clear();
    for (std::size_t t = 0; t < n; ++t)
      if (t == 0 || ks[t] / kSumBlock != ks[t - 1] / kSumBlock) segments.push_back(t);
    segments.push_back(n);
    factors.resize(n);
    float* o = out + v * per_vertex;
    for (int i = 0; i < rows; ++i) {
      for (std::size_t t = 0; t < n; ++t) {
        factors[t] = has_z ? weights[t] * tables.z[static_cast<std::size_t>(ks[t]) * tables.rows +
                                                   static_cast<std::size_t>(i)]
                           : weights[t];
      }
      for (int jb = 0; jb < cp; jb += kTwinLanes) {
        Acc total[kTwinLanes] = {};
        for (std::size_t b = 0; b + 1 < segments.size(); ++b) {
          Acc acc[kTwinLanes] = {};
          for (std::size_t t = segments[b]; t < segments[b + 1]; ++t) {
            const float vz = factors[t];
            const float* __restrict yk = y.data() + static_cast<std::size_t>(ks[t]) * cp + jb;
            for (int q = 0; q < kTwinLanes; ++q) acc[q] = acc[q] + static_cast<Acc>(vz * yk[q]);
          }
          for (int q = 0; q < kTwinLanes; ++q) total[q] = total[q] + acc[q];
        }
        const int width = std::min(kTwinLanes, cols - jb);
        float* dst = o + static_cast<std::size_t>(i) * cols + jb;
        for (int q = 0; q < width; ++q) dst[q] = static_cast<float>(total[q]);
      }
    }
  }
}

}  // namespace

void project_visibility_twin(const ProjectionTables& tables, const std::uint8_t* visible,
                             std::size_t vertices, float* out, Accumulation acc) {
  check_tables(tables);
  if (vertices == 0) return;
  if (acc == Accumulation::Double)
    project_visibility_impl<double>(tables, visible, vertices, out);
  else
    project_visibility_impl<float>(tables, visible, vertices, out);
}

namespace {

template <class Acc>
void gather_hits_impl(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, const float* prev, int width, float scale,
                      float* out) {
  const std::size_t w = static_cast<std::size_t>(width);
  std::vector<Acc> acc(w), total(w);
  for (std::size_t v = 0; v < vertices; ++v) {
    std::fill(total.begin(), total.end(), Acc(0));
    Acc* __restrict a = acc.data();
    const RayHit* h = hits + v * static_cast<std::size_t>(samples);
    // Blocked sums, as in the kernel (kernels/transfer.cl).
    for (int kb = 0; kb < samples; kb += kSumBlock) {
      const int ke = std::min(samples, kb + kSumBlock);
      std::fill(acc.begin(), acc.end(), Acc(0));
      for (int k = kb; k < ke; ++k) {
        const RayHit hit = h[k];
        if (hit.prim == RayHit::kNoHit) continue;
        const float b0 = (1.0f - hit.u) - hit.v;
        const std::uint32_t* t = triangles + 3 * static_cast<std::size_t>(hit.prim);
        const float* __restrict p0 = prev + t[0] * w;
        const float* __restrict p1 = prev + t[1] * w;
        const float* __restrict p2 = prev + t[2] * w;
        // Blocks of a constant kTwinLanes columns (which the compiler vectorises), then the
        // rest; every column is the same scalar expression.
        std::size_t c = 0;
        for (; c + kTwinLanes <= w; c += kTwinLanes) {
          for (std::size_t q = c; q < c + kTwinLanes; ++q)
            a[q] = a[q] + static_cast<Acc>((b0 * p0[q] + hit.u * p1[q]) + hit.v * p2[q]);
        }
        for (; c < w; ++c)
          a[c] = a[c] + static_cast<Acc>((b0 * p0[c] + hit.u * p1[c]) + hit.v * p2[c]);
      }
      for (std::size_t c = 0; c < w; ++c) total[c] = total[c] + a[c];
    }
    float* o = out + v * w;
    for (std::size_t c = 0; c < w; ++c) o[c] = scaled(scale, total[c]);
  }
}

}  // namespace

void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, const float* prev, int width, float scale,
                      float* out, Accumulation acc) {
  check_gather_args(samples, width);
  if (acc == Accumulation::Double)
    gather_hits_impl<double>(hits, vertices, samples, triangles, prev, width, scale, out);
  else
    gather_hits_impl<float>(hits, vertices, samples, triangles, prev, width, scale, out);
}

void gather_hits_twin(const RayHit* hits, std::size_t vertices, int samples,
                      const std::uint32_t* triangles, std::size_t triangle_count, const float* prev,
                      std::size_t vertex_count, int width, float scale, float* out,
                      Accumulation acc) {
  check_gather_args(samples, width);
  check_triangles(triangles, triangle_count, vertex_count);
  check_hits(hits, vertices, samples, triangle_count);
  gather_hits_twin(hits, vertices, samples, triangles, prev, width, scale, out, acc);
}

std::vector<float> glossy_sh_factors(int order) {
  if (order < 1 || order > PRT_MAX_SH_ORDER)
    throw std::invalid_argument("glossy_sh_factors: order " + std::to_string(order) +
                                " outside 1.." + std::to_string(PRT_MAX_SH_ORDER));
  // The normalised recurrences of kernels/sh_eval.cl, factor by factor in double:
  //   N_0^0 = 1/sqrt(4 pi), N_m^m = sqrt((2m+1)/(2m)) N_{m-1}^{m-1},
  //   N_{m+1}^m = sqrt(2m+3) z N_m^m, N_l^m = a z N_{l-1}^m - b N_{l-2}^m.
  const int ny = order * order;
  std::vector<float> f(2 * static_cast<std::size_t>(ny), 0.0f);
  double nmm = 0.5 / std::sqrt(std::numbers::pi);
  for (int m = 0; m < order; ++m) {
    if (m > 0) nmm *= std::sqrt((2.0 * m + 1.0) / (2.0 * m));
    f[static_cast<std::size_t>(PRT_SH_INDEX(m, m))] = static_cast<float>(nmm);
    for (int l = m + 1; l < order; ++l) {
      const std::size_t i = static_cast<std::size_t>(PRT_SH_INDEX(l, m));
      if (l == m + 1) {
        f[i] = static_cast<float>(std::sqrt(2.0 * m + 3.0));
        continue;
      }
      const double ll = l, mm = m;
      f[i] = static_cast<float>(std::sqrt((4 * ll * ll - 1) / (ll * ll - mm * mm)));
      f[static_cast<std::size_t>(ny) + i] = static_cast<float>(std::sqrt(
          (2 * ll + 1) * ((ll - 1) * (ll - 1) - mm * mm) / ((2 * ll - 3) * (ll * ll - mm * mm))));
    }
  }
  return f;
}

namespace {

template <class Acc>
void glossy_gather_impl(const GlossySource& s, const ProjectionTables& t, const RayHit* hits,
                        std::size_t first, std::size_t vertices, float* out) {
  const std::size_t S = static_cast<std::size_t>(t.samples);
  const std::size_t N = static_cast<std::size_t>(t.cols);
  const std::size_t R = static_cast<std::size_t>(t.rows);
  const std::size_t E = static_cast<std::size_t>(s.source_rows);
  const std::size_t C = static_cast<std::size_t>(s.channels);
  const int order = s.view_order;
  const std::size_t Y = static_cast<std::size_t>(order) * static_cast<std::size_t>(order);
  const std::vector<float> sh_ab = glossy_sh_factors(order);
  const std::size_t vstride = C * E * N;
  std::vector<float> ys(3 * Y), u(3 * E), g(3 * N), r(N);
  std::vector<Acc> acc(C * R * N), total(C * R * N);
  for (std::size_t v = 0; v < vertices; ++v) {
    std::fill(total.begin(), total.end(), Acc(0));
    const float* f = s.frames + 9 * (first + v);
    const RayHit* h = hits + v * S;
    // Blocked sums, as in the kernel (kernels/transfer.cl).
    for (std::size_t kb = 0; kb < S; kb += static_cast<std::size_t>(kSumBlock)) {
      const std::size_t ke = std::min(S, kb + static_cast<std::size_t>(kSumBlock));
      std::fill(acc.begin(), acc.end(), Acc(0));
      for (std::size_t k = kb; k < ke; ++k) {
        const RayHit hit = h[k];
        if (hit.prim == RayHit::kNoHit) continue;
        const float* sk = s.directions + 3 * k;
        const float e0 = -((f[0] * sk[0] + f[1] * sk[1]) + f[2] * sk[2]);
        const float e1 = -((f[3] * sk[0] + f[4] * sk[1]) + f[5] * sk[2]);
        const float e2 = -((f[6] * sk[0] + f[7] * sk[1]) + f[8] * sk[2]);
        const std::uint32_t* tri = s.triangles + 3 * static_cast<std::size_t>(hit.prim);
        bool counts[3];
        for (int i = 0; i < 3; ++i) {
          const float* fq = s.frames + 9 * static_cast<std::size_t>(tri[i]);
          const float vx = (fq[0] * e0 + fq[3] * e1) + fq[6] * e2;
          const float vy = (fq[1] * e0 + fq[4] * e1) + fq[7] * e2;
          const float vz = (fq[2] * e0 + fq[5] * e1) + fq[8] * e2;
          counts[i] = vz > 0.0f;
          if (counts[i]) sh_eval_lane(sh_ab.data(), order, vx, vy, vz, ys.data() + i * Y);
        }
        if (!(counts[0] || counts[1] || counts[2])) continue;
        const float w[3] = {counts[0] ? (1.0f - hit.u) - hit.v : 0.0f, counts[1] ? hit.u : 0.0f,
                            counts[2] ? hit.v : 0.0f};
        // u_i: y_i itself, or G^T y_i.
        const float* weights[3] = {ys.data(), ys.data() + Y, ys.data() + 2 * Y};
        if (s.view_operator) {
          for (int i = 0; i < 3; ++i) {
            if (!counts[i]) continue;
            float* ui = u.data() + static_cast<std::size_t>(i) * E;
            for (std::size_t j = 0; j < E; ++j) {
              float x = 0.0f;
              for (std::size_t a = 0; a < Y; ++a)
                x = x + weights[i][a] * s.view_operator[a * E + j];
              ui[j] = x;
            }
            weights[i] = ui;
          }
        }
        const float* zk = t.z.data() + k * R;
        for (std::size_t c = 0; c < C; ++c) {
          for (int i = 0; i < 3; ++i) {
            float* __restrict gi = g.data() + static_cast<std::size_t>(i) * N;
            std::fill(gi, gi + N, 0.0f);
            if (!counts[i]) continue;
            const float* __restrict src = s.source + tri[i] * vstride + c * E * N;
            for (std::size_t a = 0; a < E; ++a) {
              const float wa = weights[i][a];
              const float* __restrict row = src + a * N;
              for (std::size_t j = 0; j < N; ++j) gi[j] = gi[j] + wa * row[j];
            }
          }
          for (std::size_t j = 0; j < N; ++j)
            r[j] = (w[0] * g[j] + w[1] * g[N + j]) + w[2] * g[2 * N + j];
          Acc* ac = acc.data() + c * R * N;
          for (std::size_t o = 0; o < R; ++o) {
            const float zo = zk[o];
            Acc* __restrict row = ac + o * N;
            for (std::size_t j = 0; j < N; ++j) row[j] = row[j] + static_cast<Acc>(zo * r[j]);
          }
        }
      }
      for (std::size_t i = 0; i < acc.size(); ++i) total[i] = total[i] + acc[i];
    }
    float* o = out + v * C * R * N;
    for (std::size_t i = 0; i < total.size(); ++i) o[i] = static_cast<float>(total[i]);
  }
}

}  // namespace

void glossy_gather_twin(const GlossySource& s, const ProjectionTables& t, const RayHit* hits,
                        std::size_t first, std::size_t vertices, float* out, Accumulation acc) {
  check_tables(t);
  check_glossy_source(s, t);
  check_glossy_batch(s, first, vertices);
  check_hits(hits, vertices, t.samples, s.triangle_count);
  if (acc == Accumulation::Double)
    glossy_gather_impl<double>(s, t, hits, first, vertices, out);
  else
    glossy_gather_impl<float>(s, t, hits, first, vertices, out);
}

}  // namespace prt
