#include "host/pipeline/compress_auto.h"

#include <algorithm>
#include <cstdio>

#include "host/io/cpca_file.h"
#include "host/core/error.h"
#include "render/cpu/renderer_limits.h"

namespace prt::pipeline {

AutoCompression plan_auto_compression(const BakeFile& bake, double target_error,
                                      const cpca::Progress& progress, double share) {
  if (!(target_error > 0 && target_error < 1))
    throw InputError::value("target_error", "must be in (0, 1) (a relative RMS radiance error)");
  const std::size_t points = bake.header.vertices;
  if (points == 0) throw InputError("bake", "the bake has no vertices to compress");
  const std::size_t dims = cpca_point_dims(bake.header);
  AutoCompression out;
  if (!(share >= 0 && share < 1))
    throw InputError::value("target_error", "the compression's share must be in [0, 1)");
  const double s = share > 0 ? share : target_error / 2;
  out.target = s * s;

  // The ladder, largest first (at most points / kAutoMinPointsPerCluster clusters; 1 for tiny
  // meshes). With n' capped, fewer clusters never reach a lower error, so the search walks down
  // while the candidates meet the target and their storage falls, and stops at the first miss
  // or rise: the small cluster counts, the slowest to compress, are only tried when they can
  // win. When the largest ladder count misses, the most clusters allowed are tried instead.
  const std::size_t most = std::max<std::size_t>(1, points / kAutoMinPointsPerCluster);
  std::vector<std::size_t> ladder;
  for (std::size_t m : kAutoClusterCandidates)
    if (m <= most) ladder.push_back(m);
  if (ladder.empty()) ladder.push_back(1);
  std::reverse(ladder.begin(), ladder.end());

  int best = -1;
  auto run = [&](std::size_t m) {
    cpca::Options co;
    co.clusters = m;
    co.method = cpca::Method::Iterative;
    co.adaptive = true;
    co.target_error = out.target;
    // At most what the renderer can draw (four vec4 weight attributes) and what the data has.
    co.pca_max =
        static_cast<int>(std::min<std::size_t>(std::min(cpca::kMaxPca, gl::kMaxRendererPca), dims));
    co.pca = std::min(8, co.pca_max);
    cpca::Stats stats;
    cpca::Model model = compress_bake(bake, co, &stats, progress);
    AutoCompressionCandidate c;
    c.clusters = m;
    c.average_pca = stats.average_pca;
    c.relative_error = stats.relative_error;
    c.storage_floats = cpca::storage_floats(model);
    c.seconds = stats.seconds;
    // The adaptive allocation stops at the target to float rounding (host/cpca/cpca.h).
    c.meets = stats.relative_error <= out.target * (1 + 1e-6);
    // Better than the kept one: meets where it misses; or both meet, with less storage; or
    // both miss, with less error.
    const AutoCompressionCandidate* kept =
        best < 0 ? nullptr : &out.tried[static_cast<std::size_t>(best)];
    const bool better =
        !kept || (c.meets && !kept->meets) ||
        (c.meets == kept->meets && (c.meets ? c.storage_floats < kept->storage_floats
                                            : c.relative_error < kept->relative_error));
    out.tried.push_back(c);
    if (better) {
      best = static_cast<int>(out.tried.size()) - 1;
      out.options = co;
      out.model = std::move(model);
      out.stats = stats;
    }
    return c;
  };
  const AutoCompressionCandidate first = run(ladder.front());
  if (!first.meets) {
    if (ladder.front() < most) run(most);
  } else {
    double storage = first.storage_floats;
    for (std::size_t i = 1; i < ladder.size(); ++i) {
      const AutoCompressionCandidate c = run(ladder[i]);
      if (!c.meets || c.storage_floats >= storage) break;
      storage = c.storage_floats;
    }
  }

  const AutoCompressionCandidate& kept = out.tried[static_cast<std::size_t>(best)];
  const double uncompressed = static_cast<double>(points) * static_cast<double>(dims);
  std::string table;
  for (const auto& c : out.tried) {
    char row[200];
    std::snprintf(row, sizeof row, "%s%zu clusters: mean n' %.2f, error %.3g%s, %.3g floats",
                  table.empty() ? "" : "; ", c.clusters, c.average_pca, c.relative_error,
                  c.meets ? "" : " (misses)", c.storage_floats);
    table += row;
  }
  char reason[400];
  std::snprintf(reason, sizeof reason,
                "%s the relative squared transfer error target (E/2)^2 = %.3g with the least "
                "storage, %.3g floats (%.1fx smaller than the %.3g uncompressed); tried: ",
                kept.meets ? "meets" : "no candidate meets; the least error misses", out.target,
                kept.storage_floats, uncompressed / std::max(1.0, kept.storage_floats),
                uncompressed);
  out.choices.push_back({"--clusters", std::to_string(out.model.clusters), reason + table});
  char pca[300];
  std::snprintf(pca, sizeof pca,
                "adaptive per cluster, mean %.2f, at most %d: vectors are added to the clusters "
                "that gain most until the error is %.3g (target %.3g)",
                kept.average_pca, out.model.max_pca, kept.relative_error, out.target);
  char value[64];
  std::snprintf(value, sizeof value, "adaptive, mean %.2f", kept.average_pca);
  out.choices.push_back({"--pca", value, pca});
  return out;
}

}  // namespace prt::pipeline
