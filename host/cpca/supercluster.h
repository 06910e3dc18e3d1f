// Superclusters (Sloan et al. 2003, section 5; docs/render.md, Superclusters): groups of clusters
// drawn in one call. Supercluster s draws every triangle with a vertex in one of its clusters;
// a triangle is drawn once per distinct supercluster among its vertices' clusters. Pure math.
//
// Triangles: T x 3 vertex indices, row-major; assignment: a cluster id (< K) per vertex.
//
// group_superclusters (greedy, deterministic):
//  1. Every cluster starts as its own group. The gain of merging groups A and B is the number of
//     triangles with a vertex in A and a vertex in B: exactly the drop in triangles drawn.
//  2. Repeatedly merge the pair of largest gain (ties: the lowest pair of group ids) whose
//     cluster counts sum to at most max_per_draw.
//  3. Pack the groups left (largest first, first fit) into as few superclusters of at most
//     max_per_draw clusters as that gives; merging never raises the triangles drawn.
//  4. Refine: per cluster (in id order), the best of moving it into a neighbouring supercluster
//     with room or swapping it with a cluster of a full one, when that lowers the triangles
//     drawn (the largest drop; ties: the lowest supercluster, then the lowest cluster); passes
//     until none changes anything.
//  5. Number superclusters by their lowest cluster id.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace prt::cpca {

struct SuperclusterStats {
  std::size_t superclusters = 0;
  std::size_t largest = 0;          // clusters in the largest supercluster
  std::size_t triangles_drawn = 0;  // sum over superclusters of their triangles
  double overdraw = 1;              // triangles_drawn / T (1 without triangles)
};

// A supercluster id per cluster (K entries, ids 0 .. S-1, every id used). InputError::value
// ("max_clusters_per_draw", ...) for max_per_draw 0. InternalError for an assignment entry >= K
// or a triangle index >= assignment.size().
std::vector<std::uint32_t> group_superclusters(const std::vector<std::uint32_t>& assignment,
                                               std::size_t clusters, const std::uint32_t* triangles,
                                               std::size_t triangle_count,
                                               std::size_t max_per_draw);

// The figures of a grouping (of_cluster: K supercluster ids). InternalError for bad ids.
SuperclusterStats supercluster_stats(const std::vector<std::uint32_t>& assignment,
                                     const std::vector<std::uint32_t>& of_cluster,
                                     const std::uint32_t* triangles, std::size_t triangle_count);

// Per supercluster, the triangles it draws in file order: those with a vertex whose cluster
// belongs to it.
std::vector<std::vector<std::uint32_t>> supercluster_triangles(
    const std::vector<std::uint32_t>& assignment, const std::vector<std::uint32_t>& of_cluster,
    const std::uint32_t* triangles, std::size_t triangle_count);

}  // namespace prt::cpca
