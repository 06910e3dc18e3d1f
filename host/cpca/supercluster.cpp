#include "host/cpca/supercluster.h"

#include <algorithm>
#include <map>
#include <numeric>
#include <queue>
#include <string>
#include <tuple>

#include "host/core/error.h"

namespace prt::cpca {

namespace {

constexpr int kRefinePasses = 16;  // the refinement's passes are few: each must lower the count

void check_triangles(const std::vector<std::uint32_t>& a, const std::uint32_t* t, std::size_t count,
                     const char* who) {
  for (std::size_t i = 0; i < 3 * count; ++i)
    if (t[i] >= a.size())
      throw InternalError(std::string(who) + ": triangle " + std::to_string(i / 3) +
                          " has vertex " + std::to_string(t[i]) + " of " +
                          std::to_string(a.size()));
}

// The distinct groups of a triangle (1 to 3 of them, in g[0..n)).
int groups_of(const std::uint32_t* v, const std::vector<std::uint32_t>& group_of_vertex,
              std::uint32_t g[3]) {
  int n = 0;
  for (int c = 0; c < 3; ++c) {
    const std::uint32_t x = group_of_vertex[v[c]];
    if (std::find(g, g + n, x) == g + n) g[n++] = x;
  }
  return n;
}

}  // namespace

std::vector<std::uint32_t> group_superclusters(const std::vector<std::uint32_t>& assignment,
                                               std::size_t K, const std::uint32_t* t,
                                               std::size_t count, std::size_t max_per_draw) {
  if (max_per_draw == 0) throw InputError::value("max_clusters_per_draw", "must be at least 1");
  for (std::uint32_t k : assignment)
    if (k >= K)
      throw InternalError("group_superclusters: cluster id " + std::to_string(k) + " of " +
                          std::to_string(K));
  check_triangles(assignment, t, count, "group_superclusters");

  // Union-find over clusters; a group is named by its root.
  std::vector<std::uint32_t> parent(K), members(K, 1);
  std::iota(parent.begin(), parent.end(), 0u);
  const auto root = [&](std::uint32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  // The triangles that straddle groups, listed per group (by cluster root).
  std::vector<std::vector<std::uint32_t>> straddling(K);
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t g[3];
    const int n = groups_of(t + 3 * i, assignment, g);
    if (n > 1)
      for (int c = 0; c < n; ++c) straddling[g[c]].push_back(static_cast<std::uint32_t>(i));
  }
  std::vector<std::uint32_t> version(K, 0);
  // (gain, -a, -b) max-heap entries with the versions of a and b when the gain was computed.
  using Entry = std::tuple<std::size_t, std::int64_t, std::int64_t, std::uint32_t, std::uint32_t>;
  std::priority_queue<Entry> queue;
  const auto cluster_group = [&](std::uint32_t vertex) { return root(assignment[vertex]); };
  const auto push_gains = [&](std::uint32_t a) {
    std::map<std::uint32_t, std::size_t> gain;
    for (std::uint32_t tri : straddling[a]) {
      std::uint32_t g[3];
      int n = 0;
      for (int c = 0; c < 3; ++c) {
        const std::uint32_t x = cluster_group(t[3 * std::size_t{tri} + c]);
        if (std::find(g, g + n, x) == g + n) g[n++] = x;
      }
      for (int c = 0; c < n; ++c)
        if (g[c] != a) ++gain[g[c]];
    }
    for (const auto& [b, n] : gain) {
      if (members[a] + members[b] > max_per_draw) continue;
      const std::uint32_t lo = std::min(a, b), hi = std::max(a, b);
      queue.emplace(n, -std::int64_t{lo}, -std::int64_t{hi}, version[lo], version[hi]);
    }
  };
  for (std::uint32_t k = 0; k < K; ++k)
    if (!straddling[k].empty()) push_gains(k);
  while (!queue.empty()) {
    const auto [gain, na, nb, va, vb] = queue.top();
    queue.pop();
    const auto a = static_cast<std::uint32_t>(-na), b = static_cast<std::uint32_t>(-nb);
    if (parent[a] != a || parent[b] != b || version[a] != va || version[b] != vb) continue;
    if (members[a] + members[b] > max_per_draw) continue;
    // Merge b into a (a < b keeps the lower id as the root).
    parent[b] = a;
    members[a] += members[b];
    ++version[a];
    std::vector<std::uint32_t> merged;
    merged.reserve(straddling[a].size() + straddling[b].size());
    std::merge(straddling[a].begin(), straddling[a].end(), straddling[b].begin(),
               straddling[b].end(), std::back_inserter(merged));
    merged.erase(std::unique(merged.begin(), merged.end()), merged.end());
    std::vector<std::uint32_t> kept;
    for (std::uint32_t tri : merged) {
      const std::uint32_t* v = t + 3 * std::size_t{tri};
      const std::uint32_t g0 = cluster_group(v[0]);
      if (cluster_group(v[1]) != g0 || cluster_group(v[2]) != g0) kept.push_back(tri);
    }
    straddling[a] = std::move(kept);
    std::vector<std::uint32_t>().swap(straddling[b]);
    push_gains(a);
  }

  // Pack the remaining groups, largest first, into bins of at most max_per_draw clusters.
  std::vector<std::uint32_t> roots;
  for (std::uint32_t k = 0; k < K; ++k)
    if (parent[k] == k) roots.push_back(k);
  std::stable_sort(roots.begin(), roots.end(),
                   [&](std::uint32_t x, std::uint32_t y) { return members[x] > members[y]; });
  std::vector<std::size_t> bin_size;
  std::vector<std::uint32_t> bin_of_root(K, 0);
  for (std::uint32_t r : roots) {
    std::size_t b = 0;
    while (b < bin_size.size() && bin_size[b] + members[r] > max_per_draw) ++b;
    if (b == bin_size.size()) bin_size.push_back(0);
    bin_size[b] += members[r];
    bin_of_root[r] = static_cast<std::uint32_t>(b);
  }
  std::vector<std::uint32_t> bin(K);
  for (std::uint32_t k = 0; k < K; ++k) bin[k] = bin_of_root[root(k)];

  // Refinement (header, step 4).
  std::vector<std::vector<std::uint32_t>> touching(K);  // triangles with a vertex in cluster k
  for (std::size_t i = 0; i < count; ++i) {
    const std::uint32_t a = assignment[t[3 * i]], b = assignment[t[3 * i + 1]],
                        c = assignment[t[3 * i + 2]];
    touching[a].push_back(static_cast<std::uint32_t>(i));
    if (b != a) touching[b].push_back(static_cast<std::uint32_t>(i));
    if (c != a && c != b) touching[c].push_back(static_cast<std::uint32_t>(i));
  }
  // Distinct superclusters of a triangle with clusters x and y (optional) placed in bins bx, by.
  const auto drawn = [&](std::uint32_t tri, std::uint32_t x, std::uint32_t bx, std::uint32_t y,
                         std::uint32_t by) {
    std::uint32_t g[3];
    int n = 0;
    for (int c = 0; c < 3; ++c) {
      const std::uint32_t k = assignment[t[3 * std::size_t{tri} + c]];
      const std::uint32_t b = k == x ? bx : k == y ? by : bin[k];
      if (std::find(g, g + n, b) == g + n) g[n++] = b;
    }
    return n;
  };
  constexpr std::uint32_t kNone = UINT32_MAX;
  // Clusters in each bin, kept current.
  std::vector<std::vector<std::uint32_t>> in_bin(bin_size.size());
  for (std::uint32_t k = 0; k < K; ++k) in_bin[bin[k]].push_back(k);
  const auto place = [&](std::uint32_t k, std::uint32_t to) {
    auto& from = in_bin[bin[k]];
    from.erase(std::find(from.begin(), from.end(), k));
    in_bin[to].push_back(k);
    --bin_size[bin[k]];
    ++bin_size[to];
    bin[k] = to;
  };
  std::vector<char> mark(count, 0);
  for (int pass = 0; pass < kRefinePasses; ++pass) {
    bool moved_any = false;
    for (std::uint32_t k = 0; k < K; ++k) {
      const std::uint32_t from = bin[k];
      std::vector<std::uint32_t> candidates;
      for (std::uint32_t tri : touching[k])
        for (int c = 0; c < 3; ++c) {
          const std::uint32_t x = bin[assignment[t[3 * std::size_t{tri} + c]]];
          if (x != from && std::find(candidates.begin(), candidates.end(), x) == candidates.end())
            candidates.push_back(x);
        }
      std::sort(candidates.begin(), candidates.end());
      // The best move of k into a bin with room, or swap of k with a cluster j of a full bin.
      long best = 0;
      std::uint32_t best_bin = from, best_partner = kNone;
      for (std::uint32_t to : candidates) {
        if (bin_size[to] < max_per_draw) {
          long delta = 0;
          for (std::uint32_t tri : touching[k])
            delta += drawn(tri, k, to, kNone, 0) - drawn(tri, k, from, kNone, 0);
          if (delta < best) {
            best = delta;
            best_bin = to;
            best_partner = kNone;
          }
          continue;
        }
        for (std::uint32_t j : in_bin[to]) {
          // Triangles touching k or j, each counted once.
          long delta = 0;
          for (const auto* list : {&touching[k], &touching[j]})
            for (std::uint32_t tri : *list) {
              if (mark[tri]) continue;
              mark[tri] = 1;
              delta += drawn(tri, k, to, j, from) - drawn(tri, k, from, j, to);
            }
          for (const auto* list : {&touching[k], &touching[j]})
            for (std::uint32_t tri : *list) mark[tri] = 0;
          if (delta < best) {
            best = delta;
            best_bin = to;
            best_partner = j;
          }
        }
      }
      if (best_bin == from) continue;
      place(k, best_bin);
      if (best_partner != kNone) place(best_partner, from);
      moved_any = true;
    }
    if (!moved_any) break;
  }

  // Number bins by their lowest cluster id (a bin emptied by the refinement disappears).
  std::vector<std::uint32_t> rename(bin_size.size(), UINT32_MAX), of_cluster(K);
  static_assert(kRefinePasses > 0);
  std::uint32_t next = 0;
  for (std::uint32_t k = 0; k < K; ++k) {
    if (rename[bin[k]] == UINT32_MAX) rename[bin[k]] = next++;
    of_cluster[k] = rename[bin[k]];
  }
  return of_cluster;
}

SuperclusterStats supercluster_stats(const std::vector<std::uint32_t>& assignment,
                                     const std::vector<std::uint32_t>& of_cluster,
                                     const std::uint32_t* t, std::size_t count) {
  check_triangles(assignment, t, count, "supercluster_stats");
  SuperclusterStats s;
  std::vector<std::uint32_t> group(assignment.size());
  for (std::size_t p = 0; p < assignment.size(); ++p) {
    if (assignment[p] >= of_cluster.size())
      throw InternalError("supercluster_stats: cluster id " + std::to_string(assignment[p]) +
                          " of " + std::to_string(of_cluster.size()));
    group[p] = of_cluster[assignment[p]];
  }
  for (std::uint32_t g : of_cluster)
    s.superclusters = std::max<std::size_t>(s.superclusters, g + 1);
  std::vector<std::size_t> sizes(s.superclusters, 0);
  for (std::uint32_t g : of_cluster) ++sizes[g];
  for (std::size_t n : sizes) s.largest = std::max(s.largest, n);
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t g[3];
    s.triangles_drawn += static_cast<std::size_t>(groups_of(t + 3 * i, group, g));
  }
  s.overdraw = count ? static_cast<double>(s.triangles_drawn) / static_cast<double>(count) : 1.0;
  return s;
}

std::vector<std::vector<std::uint32_t>> supercluster_triangles(
    const std::vector<std::uint32_t>& assignment, const std::vector<std::uint32_t>& of_cluster,
    const std::uint32_t* t, std::size_t count) {
  const SuperclusterStats s = supercluster_stats(assignment, of_cluster, t, count);
  std::vector<std::uint32_t> group(assignment.size());
  for (std::size_t p = 0; p < assignment.size(); ++p) group[p] = of_cluster[assignment[p]];
  std::vector<std::vector<std::uint32_t>> lists(s.superclusters);
  for (std::size_t i = 0; i < count; ++i) {
    std::uint32_t g[3];
    const int n = groups_of(t + 3 * i, group, g);
    for (int c = 0; c < n; ++c) lists[g[c]].push_back(static_cast<std::uint32_t>(i));
  }
  return lists;
}

}  // namespace prt::cpca
